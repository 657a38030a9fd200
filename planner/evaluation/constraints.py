"""Feasibility of a simulated motion: joint limits over the whole run (eq. 6) and arrival.

Every constraint is normalised so that ``g <= 0`` means satisfied and ``g`` is about the
relative size of the violation, which lets the GA rank infeasible individuals:

- position: ``(q - q_max) / (q_max - q_min)`` and ``(q_min - q) / (q_max - q_min)``, worst side;
- velocity: ``max |q_dot| / q_dot_max - 1``;
- effort:   ``max |tau| / tau_max - 1``;
- arrival:  final position error / tolerance - 1, final orientation error / tolerance - 1,
  and final max |q_dot| / rest tolerance - 1 (``--arrival-band scaled``: the final
  end-effector speed over its rest speed - 1, the worse of linear and angular,
  :mod:`planner.evaluation.rest`);
- clearance (with a scene only): ``1 - d_min / clearance``, d_min the smallest distance
  between two bodies along the run (:mod:`planner.scene.collision`).

The margin reported to users is ``-g``: the fraction of the limit still free.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.core.exceptions import ConfigError, option
from planner.evaluation.rest import RestTest
from planner.model.robot import JointLimits
from planner.sim.types import Rollout
from planner.spec.defaults import DEFAULTS

DIVERGED = 1.0e3
QUANTITIES = ("position", "velocity", "effort")
ARRIVAL = ("arrival_position", "arrival_orientation", "arrival_rest")
CLEARANCE = "clearance"


@dataclass(frozen=True)
class ArrivalTolerance:
    """What "arrived" means at the end of the settle time.

    Attributes:
        position: end-effector position error in [m].
        orientation: end-effector orientation error in [rad].
        velocity: largest joint speed in [rad/s] or [m/s]; under ``scaled`` the largest
            one that keeps the end effector below its rest speeds at every configuration
            (reported; the rest test itself is the end effector's speed).
        band: ``"fixed"`` (the values as given) or ``"scaled"`` (derived from the task,
            :func:`planner.evaluation.settling.scaled_arrival`).
        rule: how scaled values were derived (text), empty when fixed.
        speed: ``scaled`` only: the end effector's rest speed, linear [m/s]
            (:mod:`planner.evaluation.rest`); 0 when fixed.
        angular_speed: ``scaled`` only: its angular rest speed [rad/s], 0 when no
            orientation is controlled (not tested) or fixed.
        lever, lever_angular: ``scaled`` only: per DOF, the lever bounds of
            :func:`planner.evaluation.settling.lever_bounds` (the cheap sufficient
            pre-test of the rest), linear [m/rad or 1] and angular [1 or 0].
    """

    position: float = DEFAULTS["arrival.position"]
    orientation: float = DEFAULTS["arrival.orientation"]
    velocity: float = DEFAULTS["arrival.velocity"]
    band: str = "fixed"
    rule: str = ""
    speed: float = 0.0
    angular_speed: float = 0.0
    lever: tuple[float, ...] = ()
    lever_angular: tuple[float, ...] = ()

    def rest_dict(self) -> dict | None:
        """The end effector's rest speeds of ``scaled`` (JSON), None when fixed."""
        if self.band != "scaled":
            return None
        return {"speed_m_s": self.speed, "angular_speed_rad_s": self.angular_speed or None}

    def __post_init__(self) -> None:
        for name in ("position", "orientation", "velocity"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ConfigError(f"arrival tolerance {name} = {value!r} must be positive")


@dataclass(frozen=True)
class Margin:
    """One constraint of one joint (or of the arrival).

    Attributes:
        joint: joint name, or "end_effector" for arrival constraints.
        quantity: "position", "velocity", "effort" or one of :data:`ARRIVAL`.
        peak: worst value reached (signed joint value for position).
        limit: the bound it is compared to.
        time: when the worst value occurs, in [s].
        g: normalised violation, <= 0 when satisfied.
        bodies: the two bodies of a clearance margin (empty otherwise).
        detail: what a clearance margin adds to a message (the first contact).
    """

    joint: str
    quantity: str
    peak: float
    limit: float
    time: float
    g: float
    bodies: tuple[str, ...] = ()
    detail: str = ""

    @property
    def margin(self) -> float:
        """Fraction of the limit still free (negative when violated)."""
        return -self.g

    @property
    def ok(self) -> bool:
        """True when the constraint holds."""
        return self.g <= 0.0

    def to_dict(self) -> dict:
        """Plain-data form."""
        out = {
            "joint": self.joint,
            "quantity": self.quantity,
            "peak": _finite(self.peak),
            "limit": _finite(self.limit),
            "time": _finite(self.time),
            "margin": _finite(self.margin),
        }
        if self.bodies:
            out["bodies"] = list(self.bodies)
        return out


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


@dataclass(frozen=True)
class Feasibility:
    """All constraints of one rollout.

    Attributes:
        margins: one :class:`Margin` per checked constraint.
        g: the constraint vector handed to the optimiser (fixed length for a robot).
        diverged: the simulation blew up.
    """

    margins: tuple[Margin, ...]
    g: np.ndarray
    diverged: bool

    @property
    def feasible(self) -> bool:
        """Every constraint holds and the simulation stayed finite."""
        return not self.diverged and bool(np.all(self.g <= 0.0))

    @property
    def active(self) -> Margin:
        """The tightest constraint (smallest margin)."""
        return min(self.margins, key=lambda m: m.margin)

    @property
    def violated(self) -> list[Margin]:
        """Constraints that do not hold, worst first."""
        return sorted((m for m in self.margins if not m.ok), key=lambda m: m.margin)

    def describe_violation(self) -> str:
        """Short text naming the worst broken constraint, and every joint that left its
        position limit besides it (a wrist spinning past its limit while the worst is the
        arrival is named as such)."""
        if self.diverged:
            return "the simulation (it diverged: lower the gains or raise the controller rate)"
        bad = self.violated
        if not bad:
            return "nothing"
        m = bad[0]
        if m.quantity in ARRIVAL:
            text = (
                f"{m.quantity}: the end effector did not arrive within the horizon T_f + "
                f"{option('settle')} ({m.peak:.4g} against {m.limit:.4g} at t = "
                f"{m.time:.3f} s)"
            )
        elif m.quantity == CLEARANCE:
            a, b = m.bodies
            text = (f"clearance: {m.detail}" if m.detail else
                    f"clearance: '{a}' and '{b}' come {m.peak * 1e3:.1f} mm close, the "
                    f"clearance is {m.limit * 1e3:g} mm (at t = {m.time:.3f} s)")
        else:
            text = (f"joint '{m.joint}' {m.quantity} ({m.peak:.4g} against {m.limit:.4g} at "
                    f"t = {m.time:.3f} s)")
        left = [b for b in bad[1:] if b.quantity == "position"]
        if left:
            text += "; " + "; ".join(
                f"joint '{b.joint}' left its position limit ({b.peak:.4g} against "
                f"{b.limit:.4g} at t = {b.time:.3f} s)" for b in left
            )
        return text


@dataclass(frozen=True)
class ConstraintLayout:
    """Where each constraint sits in the vector g handed to the optimiser.

    ``[position (nv) | velocity (nv) | effort (nv) | arrival (3) | clearance (0 or 1)]``:
    one row per DOF and limited quantity, in :data:`QUANTITIES` order, then the
    :data:`ARRIVAL` rows, then the clearance row when there is a scene.

    Attributes:
        n_dof: degrees of freedom nv.
        clearance: the vector ends with the clearance row.
    """

    n_dof: int
    clearance: bool = False

    def quantity(self, name: str) -> slice:
        """Rows of one of :data:`QUANTITIES`, one per DOF."""
        k = QUANTITIES.index(name)
        return slice(k * self.n_dof, (k + 1) * self.n_dof)

    @property
    def limits(self) -> slice:
        """Rows of all joint-limit constraints."""
        return slice(0, len(QUANTITIES) * self.n_dof)

    @property
    def arrival(self) -> slice:
        """Rows of the arrival constraints, in :data:`ARRIVAL` order."""
        start = self.limits.stop
        return slice(start, start + len(ARRIVAL))

    @property
    def size(self) -> int:
        """Length of g."""
        return len(QUANTITIES) * self.n_dof + len(ARRIVAL) + int(self.clearance)


def n_constraints(n_dof: int, clearance: bool = False) -> int:
    """Length of the constraint vector for ``n_dof`` degrees of freedom (and a scene)."""
    return ConstraintLayout(n_dof, clearance).size


def evaluate(
    rollout: Rollout,
    limits: JointLimits,
    arrival: ArrivalTolerance,
    has_orientation: bool,
    robot=None,
) -> Feasibility:
    """Check a rollout against the joint limits and the arrival tolerance (``robot``, the
    :class:`~planner.model.robot.RobotModel`, is needed for the end effector's rest
    under ``arrival.band = "scaled"``)."""
    nv = len(limits.names)
    layout = ConstraintLayout(nv)
    g = np.full(layout.size, -1.0)
    pos, vel, eff = (layout.quantity(name).start for name in QUANTITIES)
    arr = layout.arrival.start
    if rollout.diverged or rollout.n_samples == 0:
        g[:] = DIVERGED
        return Feasibility((), g, True)
    t = rollout.t
    margins: list[Margin] = []
    span = limits.upper - limits.lower
    q, v, tau = rollout.q, rollout.v, rollout.tau
    cols = np.arange(nv)
    k_hi, k_lo = np.argmax(q, axis=0), np.argmin(q, axis=0)
    k_v = np.argmax(np.abs(v), axis=0)
    k_t = np.argmax(np.abs(tau), axis=0)
    hi, lo = q[k_hi, cols], q[k_lo, cols]
    with np.errstate(invalid="ignore"):  # inf / inf of a joint without position limits
        g_hi = (hi - limits.upper) / span
        g_lo = (limits.lower - lo) / span
    peak_v = np.abs(v[k_v, cols])
    g[vel:vel + nv] = peak_v / limits.velocity - 1.0
    peak_t = np.abs(tau[k_t, cols])
    g[eff:eff + nv] = peak_t / limits.effort - 1.0
    has_pos = limits.has_position_limit
    g[pos:pos + nv] = np.where(has_pos, np.where(g_lo > g_hi, g_lo, g_hi), -1.0)
    # the margins in plain floats, joint by joint: position (if limited), velocity, effort
    t_hi, t_lo, t_v, t_t = (t[k].tolist() for k in (k_hi, k_lo, k_v, k_t))
    rows = zip(limits.names, has_pos.tolist(), hi.tolist(), lo.tolist(), g_hi.tolist(),
               g_lo.tolist(), limits.upper.tolist(), limits.lower.tolist(), t_hi, t_lo,
               peak_v.tolist(), limits.velocity.tolist(), t_v, g[vel:vel + nv].tolist(),
               peak_t.tolist(), limits.effort.tolist(), t_t, g[eff:eff + nv].tolist(),
               strict=True)
    for name, limited, h, lw, gh, gl, up, down, th, tlo, pv, lv, tv, gv, pt, lt, tt, gt in rows:
        if limited:
            if gh >= gl:
                margins.append(Margin(name, "position", h, up, th, gh))
            else:
                margins.append(Margin(name, "position", lw, down, tlo, gl))
        margins.append(Margin(name, "velocity", pv, lv, tv, gv))
        margins.append(Margin(name, "effort", pt, lt, tt, gt))
    t_end = float(t[-1])
    g[arr] = rollout.final_position_error / arrival.position - 1.0
    margins.append(
        Margin(
            "end_effector",
            ARRIVAL[0],
            rollout.final_position_error,
            arrival.position,
            t_end,
            g[arr],
        )
    )
    if has_orientation:
        g[arr + 1] = rollout.final_orientation_error / arrival.orientation - 1.0
        margins.append(
            Margin(
                "end_effector",
                ARRIVAL[1],
                rollout.final_orientation_error,
                arrival.orientation,
                t_end,
                g[arr + 1],
            )
        )
    if arrival.band == "scaled":
        rest, limit = RestTest(robot, arrival, has_orientation).ratio(q[-1], v[-1])
    else:
        rest, limit = float(np.max(np.abs(v[-1]))), arrival.velocity
    g[arr + 2] = rest / limit - 1.0
    margins.append(Margin("end_effector", ARRIVAL[2], rest, limit, t_end, g[arr + 2]))
    g = np.where(np.isfinite(g), g, DIVERGED)
    return Feasibility(tuple(margins), g, False)
