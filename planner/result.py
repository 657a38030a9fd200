"""Plan results and their JSON form (the contract is ``docs/result-json.md``)."""

from __future__ import annotations

import datetime as _dt
import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import __version__, _kernel
from .config import Plan
from .constraints import Feasibility, Margin
from .optimizer import SearchResult
from .simulator import Rollout

SCHEMA = "cl-planner/plan-result"
SCHEMA_VERSION = 1


@dataclass
class PlanResult:
    """The best motion time found and its simulated motion.

    Attributes:
        plan: the resolved inputs.
        search: the GA outcome.
        rollout: the recorded closed-loop motion at ``search.best_duration``.
        feasibility: its limit and arrival checks.
        wall_time: seconds spent planning.
    """

    plan: Plan
    search: SearchResult
    rollout: Rollout
    feasibility: Feasibility
    wall_time: float

    @property
    def duration(self) -> float:
        """Best motion time T_f in [s]."""
        return self.search.best_duration

    def is_feasible(self) -> bool:
        """Re-check: every margin of the recorded motion is non-negative."""
        return self.feasibility.feasible

    @property
    def active(self) -> Margin:
        """The tightest constraint of the best motion."""
        return self.feasibility.active

    def polynomials(self, digits: int = 4) -> list[str]:
        """The reference polynomials in powers of t."""
        return self.plan.problem.reference(self.duration).format(digits)

    # ------------------------------------------------------------------ text
    def summary(self) -> str:
        """A short human-readable report."""
        p = self.plan.problem
        lines = []
        status = "feasible" if self.is_feasible() else "INFEASIBLE"
        order = {3: "cubic", 5: "quintic"}[p.order]
        lines.append(
            f"robot {p.robot.name} ({p.robot.nv} DOF), frame '{p.robot.frame_name}', "
            f"components {', '.join(p.task.components)}, {order} reference"
        )
        lines.append(
            f"T_f = {self.duration:.6f} s  ({status}; {self.search.polish_steps} polish "
            f"steps after GA best {self.search.ga_best_duration:.6f} s)"
        )
        a = self.active
        lines.append(
            f"active constraint: {a.joint} {a.quantity}, margin {100 * a.margin:.3g} % "
            f"at t = {a.time:.3f} s"
        )
        lines.append("reference (t in s):")
        lines += ["  " + s for s in self.polynomials()]
        lines.append("margins (fraction of the limit still free; peak / limit, time):")
        for m in self.feasibility.margins:
            lines.append(
                f"  {m.joint:<16} {m.quantity:<20} {100 * m.margin:8.2f} %   "
                f"{m.peak: .4g} / {m.limit:.4g}  at {m.time:.3f} s"
            )
        lines.append(
            f"final error: {1e3 * self.rollout.final_position_error:.3f} mm, "
            f"{self.rollout.final_orientation_error:.2e} rad; "
            f"{p.n_simulations} simulations, {self.wall_time:.2f} s wall, "
            f"{_kernel.backend_name(p.controller)} rollouts"
        )
        return "\n".join(lines)

    # ------------------------------------------------------------------ JSON
    def to_dict(self) -> dict[str, Any]:
        """The full result as plain data (schema ``cl-planner/plan-result`` v1)."""
        p = self.plan.problem
        robot, task = p.robot, p.task
        coeffs = p.reference(self.duration).coefficients()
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
                "components": list(task.components),
                "units": list(task.units),
                "order": p.order,
                "q0": self.plan.q0_dofs.tolist(),
                "goal": {
                    "components": _vec(task.coordinates(p.goal)[task.indices]),
                    "position": _vec(p.goal.translation),
                    "rotation": np.asarray(p.goal.rotation).tolist(),
                    "q": self.plan.goal_q_dofs.tolist(),
                },
                "start": {
                    "components": _vec(task.coordinates(p.start)[task.indices]),
                    "position": _vec(p.start.translation),
                    "rotation": np.asarray(p.start.rotation).tolist(),
                },
                "boundary": {
                    k: (None if getattr(p, k) is None else _vec(getattr(p, k)))
                    for k in ("v0", "vf", "a0", "af")
                },
                "controller": {
                    "law": "tau = J^T (Kp (z_d - z) - Kd z_dot) + G(q)",
                    **p.gains.to_dict(),
                    "rate_hz": p.settings.rate,
                },
                "simulation": {
                    "integrator": "semi-implicit Euler, torque held between controller ticks",
                    "substeps": p.settings.substeps,
                    "settle_s": p.settings.settle,
                    "gravity": _vec(robot.model.gravity.linear),
                },
                "arrival": {
                    "position_m": p.arrival.position,
                    "orientation_rad": p.arrival.orientation,
                    "velocity": p.arrival.velocity,
                },
                "search": {k.split(".", 1)[1]: spec[k] for k in spec if k.startswith("search.")},
                "limits": robot.limits.to_dict(),
            },
            "result": {
                "feasible": self.is_feasible(),
                "t_f": self.duration,
                "ga_t_f": _num(self.search.ga_best_duration),
                "polish_steps": self.search.polish_steps,
                "active": self.active.to_dict(),
                "margins": [m.to_dict() for m in self.feasibility.margins],
                "final_error": {
                    "position_m": _num(ro.final_position_error),
                    "orientation_rad": _num(ro.final_orientation_error),
                },
                "coefficients": {
                    "powers": list(range(coeffs.shape[0])),
                    **{c: coeffs[:, i].tolist() for i, c in enumerate(task.components)},
                },
                "polynomials": self.polynomials(),
                "simulations": p.n_simulations,
                "wall_time_s": self.wall_time,
            },
            "history": [
                {
                    "generation": h.generation,
                    "evaluations": h.evaluations,
                    "best_t_f": _num(h.best_duration),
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


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _vec(a) -> list[float]:
    return [float(x) for x in np.asarray(a).reshape(-1)]
