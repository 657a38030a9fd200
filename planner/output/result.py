"""Plan results and their JSON form (the contract is ``docs/result-json.md``)."""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from planner import __version__
from planner.core.exceptions import option, render
from planner.evaluation.constraints import DIVERGED, Feasibility, Margin
from planner.evaluation.settling import iso_line
from planner.evaluation.tracking import OVERSHOOT_DEFINITION, Tracking, track
from planner.output.cell import CellReport
from planner.reference.polynomial import ORDER_NAMES
from planner.reference.timing import with_grid_limit
from planner.search.ga import GASettings, SearchResult
from planner.search.plan import Plan
from planner.search.shaped import uses_nested_search
from planner.sim.types import Rollout

SCHEMA = "cl-planner/plan-result"
SCHEMA_VERSION = 3  # 3: order null for topp, settle_s the grown horizon (docs/result-json.md)


@dataclass
class PlanResult(CellReport):
    """The best motion time found and its simulated closed-loop motion.

    Build it with :meth:`create`. The arrays hold one row per controller tick,
    t_k = k / rate, from 0 to T_f + settle (fewer after a divergence).

    Attributes:
        t_f: the chosen motion time T_f in [s] (the reference's duration): the one with
            the earliest arrival (objective ``arrival``) or the shortest feasible one
            (objective ``reference``).
        feasible: every limit and arrival constraint holds on the simulated motion.
        active: the tightest constraint.
        margins: every constraint's margin, peak, limit and time.
        backend: the simulation backend that ran, ``python`` or ``compiled``.
        wall_time_s: time spent planning in [s].
        t: tick times in [s], (N,).
        q: joint positions in [rad] or [m], (N, nv) (continuous joints unwrapped).
        v: joint velocities in [rad/s] or [m/s], (N, nv).
        tau: controller torques in [N·m] or [N], (N, nv); tau[k] is held on [t_k, t_k+1).
        z: measured controlled coordinates [m, rad], (N, m).
        z_d: reference controlled coordinates [m, rad], (N, m).
        joint_names: joint of each column of q, v and tau.
        components: controlled component of each column of z and z_d.
        notes: remarks on how the inputs were completed (defaults, IK, ...).
        plan: the resolved inputs.
        search: the GA outcome.
        rollout: the recorded rollout behind the arrays.
        feasibility: its constraint checks.
        tracking: arrival time and overshoot of the recorded motion.
        margin_error: how far the integration may be off in every margin, as a fraction
            of its limit (:meth:`~planner.evaluation.evaluator.Evaluator.margin_error`);
            margins are printed to that precision.
        simulations: the candidates the search simulated (each once; the recording and
            the integration-error check are not counted).
    """

    t_f: float
    feasible: bool
    active: Margin
    margins: tuple[Margin, ...] = field(repr=False)
    backend: str
    wall_time_s: float
    t: np.ndarray = field(repr=False)
    q: np.ndarray = field(repr=False)
    v: np.ndarray = field(repr=False)
    tau: np.ndarray = field(repr=False)
    z: np.ndarray = field(repr=False)
    z_d: np.ndarray = field(repr=False)
    joint_names: tuple[str, ...] = field(repr=False)
    components: tuple[str, ...] = field(repr=False)
    notes: list[str] = field(repr=False)
    plan: Plan = field(repr=False)
    search: SearchResult = field(repr=False)
    rollout: Rollout = field(repr=False)
    feasibility: Feasibility = field(repr=False)
    tracking: Tracking = field(repr=False)
    raw_warnings: list[str] = field(default_factory=list, repr=False)
    margin_error: float = field(default=float("nan"), repr=False)
    cross_check: Any = field(default=None, repr=False)  # a planner.output.crosscheck.CrossCheck
    robustness: Any = field(default=None, repr=False)  # RobustResult of a robust plan
    simulations: int = 0
    horizon: Any = field(default=None, repr=False)  # a planner.evaluation.horizon.Horizon
    _settling: Any = field(default=None, repr=False)

    @property
    def settling(self):
        """ISO 9283 stabilisation time and overshoot of the recorded motion, with the
        task-scaled band (:mod:`planner.evaluation.settling`); None after a divergence.
        Computed on first use (forward kinematics at every tick, about 10 ms on planar3)."""
        if self._settling is None and not self.rollout.diverged and self.rollout.n_samples:
            from planner.evaluation.settling import settling

            self._settling = settling(self.plan.problem, self.rollout)
        return self._settling

    @property
    def warnings(self) -> list[str]:
        """Doubts about the answer (a T_f at an end of the search interval, ...)."""
        return [render(w) for w in self.raw_warnings]

    @property
    def arrival_time(self) -> float | None:
        """Seconds from the start until the end effector is within the arrival tolerances
        with every joint at rest, and stays so to the end of the horizon (None: it never
        settles within the simulated horizon)."""
        return self.tracking.arrival_time

    @classmethod
    def create(
        cls,
        plan: Plan,
        search: SearchResult,
        rollout: Rollout,
        feasibility: Feasibility,
        wall_time: float,
        *,
        simulations: int = 0,
        margin_error: float = float("nan"),
        backend: str | None = None,
    ) -> PlanResult:
        """The result of a search: its best T_f and the recorded rollout of it (runs no
        simulation: the caller's evaluator measured ``margin_error``).

        Args:
            plan: the plan searched.
            search: the search's outcome.
            rollout: the recorded rollout of its best candidate.
            feasibility: the checks of ``rollout``.
            wall_time: the search's wall time [s].
            simulations: the candidates the search simulated.
            margin_error: the integration error of the margins (NaN: not estimated).
            backend: the backend's name (default: the problem's).
        """
        problem = plan.problem
        return cls(
            t_f=float(search.best_duration),
            feasible=feasibility.feasible,
            active=feasibility.active if feasibility.margins else _diverged(rollout),
            margins=feasibility.margins,
            backend=backend or problem.backend_name,
            wall_time_s=float(wall_time),
            t=rollout.t,
            q=rollout.q,
            v=rollout.v,
            tau=rollout.tau,
            z=rollout.z,
            z_d=rollout.z_d,
            joint_names=tuple(problem.robot.dof_names),
            components=tuple(problem.task.components),
            notes=[render(n) for n in plan.notes],
            plan=plan,
            search=search,
            rollout=rollout,
            feasibility=feasibility,
            tracking=track(problem, rollout)
            if not rollout.diverged and rollout.n_samples
            else Tracking(None, {}, float("nan")),
            raw_warnings=edge_warnings(plan.search, float(search.best_duration))
            + arrival_warnings(plan, feasibility)
            + estimate_warnings(plan)
            + slack_warnings(plan, feasibility)
            + goal_warnings(plan, rollout),
            margin_error=float(margin_error),
            simulations=int(simulations),
        )

    def is_feasible(self) -> bool:
        """Re-check: every margin of the recorded motion is non-negative."""
        return self.feasibility.feasible

    def sample(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint positions, velocities and torques at time(s) ``t`` in [s].

        q and v are interpolated linearly between ticks; tau is the torque held at that
        time (zero-order hold, as the simulated controller applies it). Times are clamped
        to the simulated interval.

        Returns:
            (q, v, tau), each (nv,) for a scalar ``t``, else (len(t), nv).
        """
        ts = np.atleast_1d(np.asarray(t, dtype=float))
        tt = np.clip(ts, self.t[0], self.t[-1])
        q = np.stack([np.interp(tt, self.t, self.q[:, j]) for j in range(self.q.shape[1])], 1)
        v = np.stack([np.interp(tt, self.t, self.v[:, j]) for j in range(self.v.shape[1])], 1)
        k = np.clip(np.searchsorted(self.t, tt, side="right") - 1, 0, len(self.t) - 1)
        tau = self.tau[k]
        if np.ndim(t) == 0:
            return q[0], v[0], tau[0]
        return q, v, tau

    @property
    def shape(self) -> tuple[float, ...]:
        """The timing law's shape parameters of the plan (empty for ``poly``)."""
        return tuple(self.search.best_shape)

    def reference(self):
        """The planned reference (:class:`~planner.reference.pose.PoseReference`)."""
        return self.plan.problem.reference(self.t_f, self.shape)

    def timing(self) -> dict[str, Any]:
        """The timing law: family, shape parameters by name, and for ``topp`` the
        TOPP-RA profile it smooths."""
        from planner.reference.timing import shape_names

        p = self.plan.problem
        if p.waypoints:
            return self.sequence_timing()
        out: dict[str, Any] = {
            "family": p.timing,
            "parameters": dict(zip(shape_names(p.timing), self.shape, strict=True)),
        }
        if p.timing == "poly":
            out["order"] = p.order
        else:
            out["toppra_duration_s"] = p.profile.duration
            out["profile"] = p.profile.to_dict()
        return out

    # ------------------------------------------------------------------ text
    def summary(self, cli: bool = False, search: str | None = None) -> str:
        """A short human-readable report.

        Args:
            cli: name options as ``plan`` flags instead of keywords.
            search: what the T_f line says about the search that chose T_f (default: the
                objective and the polish of :func:`planner.solve`).
        """
        p = self.plan.problem
        lines = []
        status = "feasible" if self.is_feasible() else "INFEASIBLE"
        if p.timing == "poly":
            timing = f"{ORDER_NAMES[p.order]} reference"
        else:
            params = self.timing_parameters()
            grid = p.segment_profiles[0].n_grid if p.waypoints else p.profile.n_grid
            timing = (f"{p.timing} timing ({params}; TOPP-RA {p.toppra_duration:.4f} s on "
                      f"{grid} points)")
        joint = "path joint (straight in joint space), " if p.path == "joint" else ""
        lines.append(f"robot {p.robot.name} ({p.robot.nv} DOF), frame '{p.robot.frame_name}', "
                     f"components {', '.join(p.task.components)}, {joint}{timing}, "
                     f"{p.controller.law} controller")
        objective = p.objective if search is None else None
        if search is None:
            by = "the nested search's" if uses_nested_search(p.shape_bounds) else "GA"
            search = (f"objective {objective}; {self.search.polish_steps} polish simulations "
                      f"after {by} best T_f {self.search.ga_best_duration:.6f} s")
        lines.append(f"T_f = {self.t_f:.6f} s  ({status}; {search})")
        a = self.active
        d = margin_decimals(self.margin_error)
        lines.append(f"active constraint: {a.joint} {a.quantity}, margin "
                     f"{100 * a.margin:.{d}f} % at t = {a.time:.3f} s")
        tr = self.tracking
        if tr.arrival_time is None:
            arrival = (
                f"did not arrive within the horizon (T_f + {p.settings.settle:g} s "
                f"= {self.t[-1]:.3f} s)"
            )
        else:
            minimised = "minimised; " if objective == "arrival" else ""
            arrival = (
                f"{tr.arrival_time:.3f} s ({minimised}T_f {tr.arrival_time - self.t_f:+.3f} s)"
            )
        over = ", ".join(
            f"{c} {100 * v:.2f} %" for c, v in tr.overshoot.items() if math.isfinite(v)
        )
        if math.isfinite(tr.path_overshoot):
            over += f"; along the path {100 * tr.path_overshoot:.2f} %"
        over = "n/a for a sequence" if p.waypoints else over  # start to last goal: moot
        lines.append(f"arrival: {arrival}; overshoot*: {over or 'n/a'}")
        st = self.settling
        if st is not None:
            lines.append(iso_line(st))
        hz = self.horizon
        if hz is not None and hz.grown:
            lines.append(render(
                f"horizon: grown from {option('settle')} = {hz.given:g} s to "
                f"{hz.settle:g} s after T_f (at {hz.settle / 2:g} s, T_f = "
                f"{hz.censored:.4f} s kept every limit but could not arrive within it: the "
                "horizon bound the answer)", cli))
        source = "automatic" if self.plan.tuning is not None else "given"
        lines.append(f"gains ({source}): {p.gains.text(p.controller.formula)}")
        lines += [f"warning: {render(w, cli)}" for w in self.raw_warnings]
        lines += self.segment_lines()
        lines.append("reference (t in s):")
        lines += ["  " + s for s in self.polynomials()]
        lines.append(
            "margins (fraction of the limit still free, integration error "
            f"{_percent(self.margin_error)}; peak / limit, time):"
        )
        for m in self.feasibility.margins:
            lines.append(
                f"  {m.joint:<16} {m.quantity:<20} {100 * m.margin:{6 + d}.{d}f} %   "
                f"{m.peak: .4g} / {m.limit:.4g}  at {m.time:.3f} s"
            )
        lines.append(
            f"final error: {1e3 * self.rollout.final_position_error:.3f} mm, "
            f"{self.rollout.final_orientation_error:.2e} rad; "
            f"{self.simulations} simulations, {self.wall_time_s:.2f} s wall, "
            f"{self.backend} rollouts"
        )
        if self.cross_check is not None:
            lines.append(self.cross_check.summary())
        lines.append(f"* {OVERSHOOT_DEFINITION}")
        return "\n".join(lines)

    # ------------------------------------------------------------------ JSON
    def to_dict(self) -> dict[str, Any]:
        """The full result as plain data (schema ``cl-planner/plan-result``, version
        :data:`SCHEMA_VERSION`)."""
        p = self.plan.problem
        robot, task = p.robot, p.task
        coeffs = self.reference().coefficients()
        ro = self.rollout
        spec = self.plan.spec
        return {
            "schema": SCHEMA,
            "version": SCHEMA_VERSION,
            "planner_version": __version__,
            "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "inputs": {
                "urdf": str(robot.urdf_path),
                "robot": robot.name,
                "frame": robot.frame_name,
                "base_frame": robot.base_frame,
                "locked_joints": dict(robot.locked),
                "estimated_inertia": {
                    "links": list(robot.estimated_inertia),
                    "density": robot.inertia_density,
                },
                "components": list(task.components),
                "units": list(task.units),
                "order": p.order if p.timing == "poly" else None,
                "timing": with_grid_limit(self.timing(), p),
                "path": p.path,
                "q0": self.plan.q0_dofs.tolist(),
                "goal": {
                    "components": _vec(task.coordinates(p.goal)[task.indices]),
                    "position": _vec(p.goal.translation),
                    "rotation": np.asarray(p.goal.rotation).tolist(),
                    "q": self.plan.goal_q_dofs.tolist(),
                    "q_from": "goal_q" if self.plan.spec.get("task.goal_q") is not None else "ik",
                },
                "start": {
                    "components": _vec(task.coordinates(p.start)[task.indices]),
                    "position": _vec(p.start.translation),
                    "rotation": np.asarray(p.start.rotation).tolist(),
                },
                "boundary": {k: (None if getattr(p, k) is None else _vec(getattr(p, k)))
                             for k in ("v0", "vf", "a0", "af")},
                "controller": {
                    "name": p.controller.law,
                    "chosen": self.plan.law_choice,
                    "law": p.controller.formula,
                    **p.gains.to_dict(),
                    "rate_hz": p.settings.rate,
                    "gains_source": "auto" if self.plan.tuning is not None else "given",
                    "auto_gains": None
                    if self.plan.tuning is None
                    else self.plan.tuning.to_dict(),
                },
                "simulation": {
                    "integrator": p.settings.integrator,  # torque held between ticks
                    "substeps": p.settings.substeps,
                    "step_s": p.settings.h,
                    "settle_s": p.settings.settle,
                    "gravity": _vec(robot.model.gravity.linear),
                },
                "arrival": {"position_m": p.arrival.position, "velocity": p.arrival.velocity,
                            "orientation_rad": p.arrival.orientation,
                            "band": p.arrival.band, "rule": p.arrival.rule or None,
                            "rest": p.arrival.rest_dict()},
                "search": {k.split(".", 1)[1]: spec[k] for k in spec if k.startswith("search.")},
                "limits": robot.limits.to_dict(),
                **self.scene_inputs(),
            },
            "result": {
                "feasible": self.is_feasible(),
                "objective": p.objective,
                "t_f": self.t_f,
                "ga_t_f": _num(self.search.ga_best_duration),
                "polish_steps": self.search.polish_steps,
                "margin_error": _num(self.margin_error),
                **self.tracking.to_dict(),
                "overshoot_definition": OVERSHOOT_DEFINITION,
                "iso9283": None if self.settling is None else self.settling.to_dict(),
                "horizon": None if self.horizon is None else self.horizon.to_dict(),
                "warnings": list(self.warnings),
                "active": self.active.to_dict(),
                "margins": [m.to_dict() for m in self.feasibility.margins],
                "final_error": {
                    "position_m": _num(ro.final_position_error),
                    "orientation_rad": _num(ro.final_orientation_error),
                },
                "coefficients": None if coeffs is None else {
                    "powers": list(range(coeffs.shape[0])),
                    **{c: coeffs[:, i].tolist() for i, c in enumerate(task.components)},
                },
                "polynomials": self.polynomials(),
                "simulations": self.simulations,
                "wall_time_s": self.wall_time_s,
                "backend": self.backend,
                "cross_check": None if self.cross_check is None else self.cross_check.to_dict(),
            },
            **({} if self.robustness is None else {"robust": self.robustness.robust_dict()}),
            "history": [
                {
                    "generation": h.generation,
                    "evaluations": h.evaluations,
                    "best_t_f": _num(h.best_duration),
                    "best_objective": _num(h.best_value),
                    "feasible_share": h.feasible_share,
                }
                for h in self.search.history
            ],
            "series": {
                "t": ro.t.tolist(),
                "q": ro.q.tolist(),
                "v": ro.v.tolist(),
                "tau": ro.tau.tolist(),
                "z": None if ro.z is None else ro.z.tolist(),
                "z_d": None if ro.z_d is None else ro.z_d.tolist(),
            },
        }

    def to_json(self) -> str:
        """JSON text of :meth:`to_dict`."""
        return json.dumps(self.to_dict(), indent=1, allow_nan=False)

    def write_json(self, path: str | os.PathLike) -> None:
        """Write :meth:`to_json` to ``path`` atomically (a failure leaves any earlier file
        untouched)."""
        from planner.core.io import atomic_write_text

        atomic_write_text(path, self.to_json())

    def write_trajectory(self, path: str | os.PathLike) -> None:
        """Write the joint trajectory (t, q, q̇, q̈, τ per tick) atomically: CSV for a
        ``.csv`` name, ROS JointTrajectory JSON for ``.json``
        (:mod:`planner.output.trajectory`)."""
        from planner.output.trajectory import export_trajectory

        export_trajectory(self, path)


def edge_warnings(search: GASettings, t_f: float) -> list[str]:
    """Warnings for a T_f within a polish step (or 0.1 %) of the search interval's ends:
    the true minimum may lie outside it. Messages name options with
    :func:`~planner.core.exceptions.option`."""
    step = max(search.polish_resolution, 1e-3 * t_f)
    out = []
    if t_f - search.t_min <= step:
        out.append(
            f"T_f is at the lower end of the search interval ({option('t_min')} = "
            f"{search.t_min:g} s): the limits may allow a shorter motion; lower "
            f"{option('t_min')} and check the limits are real"
        )
    if search.t_max - t_f <= step:
        out.append(
            f"T_f is at the upper end of the search interval ({option('t_max')} = "
            f"{search.t_max:g} s): only the slowest motions passed; raise {option('t_max')}"
        )
    return out


def arrival_warnings(plan: Plan, feasibility: Feasibility) -> list[str]:
    """A warning when the tightest constraint of a feasible motion is an arrival one: T_f
    then measures the controller's settling, not what the robot's limits allow."""
    if not (feasibility.feasible and feasibility.margins):
        return []
    active = feasibility.active
    if not active.quantity.startswith("arrival"):
        return []
    settle = plan.problem.settings.settle
    head = (
        f"T_f is bound by {active.quantity} (settling within {option('settle')} = "
        f"{settle:g} s after T_f), not by a joint limit"
    )
    weak = plan.tuning.weakness(plan.problem.robot.frame_name) if plan.tuning else None
    if weak:
        return [f"{head}; {weak}"]
    return [
        f"{head}: stiffer gains ({option('kp')}/{option('kd')}) or a longer "
        f"{option('settle')} let the robot's limits bind"
    ]


SLACK = 0.01  # [-] an active joint limit with more of it free does not bind


def estimate_warnings(plan: Plan) -> list[str]:
    """A warning when link masses and inertias were estimated from the geometry."""
    robot = plan.problem.robot
    if not robot.estimated_inertia:
        return []
    links = ", ".join(robot.estimated_inertia)
    return [
        f"the mass and inertia of {len(robot.estimated_inertia)} links ({links}) are "
        f"estimated from their geometry as solids of {robot.inertia_density:g} kg/m^3 "
        f"({option('inertia_from_geometry')}): every torque and T_f rests on that guess; "
        "give the links real <inertial> values before running the plan on a robot"
    ]


def slack_warnings(plan: Plan, feasibility: Feasibility) -> list[str]:
    """A warning when the tightest joint limit of a feasible motion still has more than
    :data:`SLACK` of it free: no limit binds, so what ends the search is named instead."""
    if not (feasibility.feasible and feasibility.margins):
        return []
    active = feasibility.active
    if active.quantity.startswith("arrival") or active.margin <= SLACK:
        return []
    head = (
        f"no joint limit binds: the tightest, {active.joint} {active.quantity}, has "
        f"{100 * active.margin:.1f} % of it free"
    )
    if plan.problem.objective == "arrival":
        return [
            f"{head}; the arrival time is least at this T_f (a faster reference settles "
            f"later), so the controller's tracking sets the time: stiffer gains "
            f"({option('kp')}/{option('kd')}, or {option('controller')} osc) or "
            f"{option('objective')} reference give a limit-bound T_f"
        ]
    return [f"{head}; lower {option('t_min')} or check the search settled "
            f"({option('generations')})"]


def goal_warnings(plan: Plan, rollout: Rollout) -> list[str]:
    """A warning when the goal was given as a configuration and the motion ends away from
    that configuration's pose in components the controller does not control."""
    problem = plan.problem
    if plan.spec.get("task.goal_q") is None or rollout.diverged or not rollout.n_samples:
        return []
    robot, task, tol = problem.robot, problem.task, problem.arrival
    goal = robot.frame_pose(robot.q_from_dofs(plan.goal_q_dofs))
    final = robot.frame_pose(robot.q_from_dofs(rollout.q[-1]))
    controlled = set(task.components)
    missed = []
    for axis, name in enumerate(("x", "y", "z")):
        off = abs(float(final.translation[axis] - goal.translation[axis]))
        if name not in controlled and off > tol.position:
            missed.append(f"{name} by {1e3 * off:.1f} mm")
    free_rotation = [c for c in ("rx", "ry", "rz") if c not in controlled]
    if free_rotation:
        angle = float(np.linalg.norm(pin.log3(goal.rotation.T @ final.rotation)))
        if angle > tol.orientation:
            missed.append(f"the orientation by {angle:.3f} rad ({', '.join(free_rotation)} "
                          "not controlled)")
    if not missed:
        return []
    return [
        f"the motion misses the pose of {option('goal_q')} in what it does not control: "
        f"{'; '.join(missed)}; add the components to {option('components')} to reach it"
    ]


MAX_DECIMALS = 3  # of a margin in [%]


def margin_decimals(error: float) -> int:
    """Decimals of a margin in [%] that an integration error ``error`` (fraction)
    supports: the last digit printed is no finer than the error, at most
    :data:`MAX_DECIMALS`."""
    if not math.isfinite(error):  # not estimated (a diverged run)
        return 2
    if error <= 0:
        return MAX_DECIMALS
    return int(min(MAX_DECIMALS, max(0, math.floor(-math.log10(100 * error)))))


def _percent(error: float) -> str:
    return "unknown" if not math.isfinite(error) else f"{100 * error:.1g} %"


def _diverged(rollout: Rollout) -> Margin:
    t = float(rollout.t[-1]) if rollout.n_samples else 0.0
    return Margin("simulation", "diverged", float("inf"), float("inf"), t, DIVERGED)


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _vec(a) -> list[float]:
    return [float(x) for x in np.asarray(a).reshape(-1)]
