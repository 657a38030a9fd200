"""Arrival and overshoot as ISO 9283 measures them, beside the planner's own rule.

The planner's arrival rule (:mod:`planner.evaluation.tracking`) judges the motion against
the *commanded* goal with fixed tolerances (5 mm, 0.01 rad, every joint at 0.05 rad/s).
ISO 9283:1998 measures against the *attained* pose, with a limit band:

- §7.4 **position stabilisation time**: from the instant the end effector *first enters*
  the band around the attained position to the instant after which it *never leaves* it
  (:func:`stabilisation`);
- §7.5 **position overshoot**: the largest distance from the attained position after the
  first entry into the band; zero if it never leaves the band again.

Both are measured here in task space, over the controlled components: the position
distance ``|p(t) - p_att|`` [m] and the orientation distance ``|log3(R(t) R_att^T)|``
[rad] (the same reading for the orientation). The attained pose is the pose at the last
simulated tick (the arm is at rest there when it arrived).

Band defaults, scaled to the task (:func:`task_band`), d_p and d_r the position and
rotation travel of the straight path, L the arm's reach (:func:`arm_reach`):

- position  b_p = 0.1 % of max(d_p, L)  [m] (1 mm per metre of the move or of the arm,
  whichever is larger);
- orientation b_r = max(0.1 % of d_r, b_p / L)  [rad] (b_p / L is the angle that moves
  a point at full reach by b_p);
- rest: the end effector's speed, linear ``|v| <= b_p / 0.1 s`` [m/s] and angular
  ``|w| <= b_r / 0.1 s`` [rad/s] (a drift that would cross the band in 0.1 s).

:func:`settling` reports the ISO figures and, with the same band around the *goal* and
the end-effector rest speeds, the planner's arrival rule on that band ("scaled arrival");
``tests/evaluation/test_settling.py`` shows the rule and the standard agree on a hand-built series.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from planner.core.exceptions import ConfigError, option
from planner.evaluation.constraints import ArrivalTolerance

REST_TIME = 0.1  # [s] the rest speed is the band crossed in this time
BAND_SHARE = 1e-3  # band per unit of travel or reach


@dataclass(frozen=True)
class Band:
    """A limit band of the end effector (ISO 9283) and its rest speeds.

    Attributes:
        position: [m]. orientation: [rad].
        speed: largest linear end-effector speed at rest [m/s].
        angular_speed: largest angular end-effector speed at rest [rad/s].
        rule: how the band was chosen (text for the summary).
    """

    position: float
    orientation: float
    speed: float
    angular_speed: float
    rule: str = ""

    def to_dict(self) -> dict:
        return {"position_m": self.position, "orientation_rad": self.orientation,
                "speed_m_s": self.speed, "angular_speed_rad_s": self.angular_speed,
                "rule": self.rule}


def stabilisation(t: np.ndarray, dist: np.ndarray, band: float
                  ) -> tuple[float | None, float | None, float]:
    """ISO 9283 §7.4 and §7.5 on one distance series.

    Args:
        t: sample times [s], (N,).
        dist: distance to the attained position (or orientation) per sample, (N,).
        band: the limit band, same unit as ``dist``.

    Returns:
        (first entry [s], settled [s], overshoot): the first sample inside the band, the
        first sample from which every later one is inside (its difference is the
        stabilisation time), and the largest distance after the first entry, 0 if the
        series never leaves the band again. None, None, NaN if the last sample is outside.
    """
    inside = np.asarray(dist) <= band
    if inside.size == 0 or not inside[-1]:
        return None, None, float("nan")
    first = int(np.argmax(inside))
    out = np.flatnonzero(~inside)
    settled = 0 if out.size == 0 else int(out[-1]) + 1
    over = float(np.max(dist[first:])) if settled > first else 0.0
    return float(t[first]), float(t[settled]), over


def arm_reach(robot, q: np.ndarray) -> float:
    """The arm's reach [m]: the length of the chain of joint origins from the first joint
    to the end-effector frame at ``q`` (Pinocchio configuration), an upper bound on how
    far the frame can get from the first joint."""
    model = robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    frame = model.frames[robot.frame_id]
    chain = []
    j = frame.parentJoint
    while j > 0:
        chain.append(data.oMi[j].translation.copy())
        j = model.parents[j]
    points = [*reversed(chain), data.oMf[robot.frame_id].translation]
    return float(sum(np.linalg.norm(b - a) for a, b in zip(points, points[1:], strict=False)))


def task_band(problem) -> Band:
    """The default band of ``problem`` (module docstring)."""
    robot, task = problem.robot, problem.task
    e = task.error(problem.start, problem.goal)
    mask = task.position_mask
    d_p = float(np.linalg.norm(e[mask]))
    d_r = float(np.linalg.norm(e[~mask]))
    reach = max(arm_reach(robot, problem.q0), 1e-6)
    b_p = BAND_SHARE * max(d_p, reach)
    b_r = max(BAND_SHARE * d_r, b_p / reach)
    rule = (f"0.1 % of max(travel {d_p:.3g} m, reach {reach:.3g} m) = {1e3 * b_p:.3g} mm, "
            f"{1e3 * b_r:.3g} mrad; at rest below {1e3 * b_p / REST_TIME:.3g} mm/s, "
            f"{1e3 * b_r / REST_TIME:.3g} mrad/s")
    return Band(b_p, b_r, b_p / REST_TIME, b_r / REST_TIME, rule)


def lever_bounds(robot) -> tuple[np.ndarray, np.ndarray]:
    """Per DOF, configuration-independent bounds on the end-effector frame's speed per unit
    joint speed: (linear [m/rad or 1], angular [1 or 0]).

    A revolute DOF moves the frame at most by its distance to the axis, at most the length
    of the chain of joint placements from it to the frame plus the largest extension of
    every prismatic DOF in between (triangle inequality); a prismatic DOF moves it at 1 m/s
    per m/s and does not turn it; a DOF not on the frame's chain does not move it. So
    ``|v_ee| <= sum_i lin_i |qd_i|`` and ``|w_ee| <= sum_i ang_i |qd_i|`` at every q.
    """
    model = robot.model
    lin, ang = np.zeros(robot.nv), np.zeros(robot.nv)
    frame = model.frames[robot.frame_id]
    length = float(np.linalg.norm(frame.placement.translation))
    j = frame.parentJoint
    while j > 0:
        joint = model.joints[j]
        if joint.shortname().startswith("JointModelP"):  # prismatic
            lin[joint.idx_v] = 1.0
            lo, hi = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
            length += max(abs(lo), abs(hi))  # inf without limits: no bound upstream
        else:
            lin[joint.idx_v], ang[joint.idx_v] = length, 1.0
        length += float(np.linalg.norm(model.jointPlacements[j].translation))
        j = model.parents[j]
    return lin, ang


def scaled_tolerance(problem) -> tuple[float, float, float, str]:
    """The ``scaled`` arrival tolerances of ``problem``: (position [m], orientation [rad],
    joint speed [rad/s or m/s], rule text).

    Position and orientation are the task band (:func:`task_band`); the joint speed is the
    largest one at which :func:`lever_bounds` keeps the end effector below the band's rest
    speeds (the angular one only when an orientation is controlled) at any configuration:
    a sufficient bound, reported; the rest test is the end effector's speed itself
    (:mod:`planner.evaluation.rest`).
    """
    band = task_band(problem)
    lin, ang = lever_bounds(problem.robot)
    limits = [band.speed / lin.sum()]
    if np.any(~problem.task.position_mask) and ang.sum() > 0:
        limits.append(band.angular_speed / ang.sum())
    speed = float(min(limits))
    if not (np.isfinite(speed) and speed > 0.0):
        raise ConfigError(
            f"{option('arrival_band')} scaled needs a bound on the end effector's speed, "
            "but a prismatic joint without position limits leaves it unbounded; give the "
            f"joint limits or use {option('arrival_band')} fixed")
    rule = (f"scaled to the task: {band.rule} (the end effector's speed |J(q) qd|; every "
            f"joint below {speed:.3g} rad/s or m/s keeps it below those at any configuration)")
    return band.position, band.orientation, speed, rule


def scaled_arrival(problem) -> ArrivalTolerance:
    """The :class:`~planner.evaluation.constraints.ArrivalTolerance` of ``--arrival-band
    scaled`` for ``problem`` (robot, task, q0, start, goal): the band of
    :func:`scaled_tolerance`, at rest by the end effector's speed
    (:mod:`planner.evaluation.rest`), with the lever bounds as its pre-test."""
    position, orientation, velocity, rule = scaled_tolerance(problem)
    band = task_band(problem)
    lin, ang = lever_bounds(problem.robot)
    has_rot = bool(np.any(~problem.task.position_mask))
    return ArrivalTolerance(position, orientation, velocity, band="scaled", rule=rule,
                            speed=band.speed,
                            angular_speed=band.angular_speed if has_rot else 0.0,
                            lever=tuple(float(x) for x in lin),
                            lever_angular=tuple(float(x) for x in ang))


@dataclass(frozen=True)
class Stabilisation:
    """ISO 9283 §7.4 and §7.5 on one distance series (position [m] or orientation [rad]).

    Attributes:
        first_entry: [s] first tick within the band of the attained value, None if the
            last tick is outside.
        settled: [s] the tick from which it never leaves the band again.
        overshoot: largest distance from the attained value after the first entry, 0 if
            the series never leaves the band again (NaN: not settled).
    """

    first_entry: float | None
    settled: float | None
    overshoot: float

    @property
    def time(self) -> float | None:
        """The position stabilisation time [s]: settled - first entry."""
        return None if self.first_entry is None else self.settled - self.first_entry

    def to_dict(self, unit: str) -> dict:
        return {"first_entry_s": _num(self.first_entry), "settled_s": _num(self.settled),
                "stabilisation_time_s": _num(self.time), f"overshoot_{unit}": _num(self.overshoot)}


@dataclass(frozen=True)
class Settling:
    """ISO 9283 figures and the scaled arrival of one motion.

    Attributes:
        band: the band and rest speeds used.
        position: ISO 9283 on the position distance to the attained position [m].
        orientation: the same on the orientation distance [rad] (None: no orientation
            is controlled).
        attained_error_m, attained_error_rad: attained pose against the goal.
        scaled_arrival: [s] the planner's arrival rule with this band around the goal
            and the end effector's rest speeds (no joint-speed test); None if not
            arrived by the end of the horizon.
        peak_speed: largest linear end-effector speed [m/s] (for the scale).
    """

    band: Band
    position: Stabilisation
    orientation: Stabilisation | None
    attained_error_m: float
    attained_error_rad: float
    scaled_arrival: float | None
    peak_speed: float

    def to_dict(self) -> dict:
        return {
            "standard": "ISO 9283:1998 7.4 and 7.5, in task space, against the attained pose",
            "band": self.band.to_dict(),
            "position": self.position.to_dict("m"),
            "orientation": None if self.orientation is None else self.orientation.to_dict("rad"),
            "attained_error": {"position_m": _num(self.attained_error_m),
                               "orientation_rad": _num(self.attained_error_rad)},
            "scaled_arrival_s": _num(self.scaled_arrival),
            "peak_speed_m_s": _num(self.peak_speed),
        }


def _num(x):
    return None if x is None or not np.isfinite(x) else float(x)


def _rotation_distance(R: np.ndarray, ref: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """|log3(R_k ref^T)| over the controlled rotation rows (0..2), per k; R (N, 3, 3)."""
    rel = R @ np.asarray(ref).T
    if rows.size == 3:  # the whole angle, from the trace and the skew part (stable)
        skew = np.stack([rel[:, 2, 1] - rel[:, 1, 2], rel[:, 0, 2] - rel[:, 2, 0],
                         rel[:, 1, 0] - rel[:, 0, 1]], axis=1)
        return np.arctan2(0.5 * np.linalg.norm(skew, axis=1),
                          0.5 * (np.trace(rel, axis1=1, axis2=2) - 1.0))
    return np.linalg.norm(log3_batch(rel)[:, rows], axis=1)


NEAR_HALF_TURN = np.pi - 1e-3  # [rad] beyond it the skew part loses the axis: pin.log3


def log3_batch(rel: np.ndarray) -> np.ndarray:
    """``pinocchio.log3`` of each rotation of (N, 3, 3), as (N, 3) rotation vectors [rad]:
    the angle from the trace and the skew part, the axis from the skew part (series of
    theta / (2 sin theta) for small angles), ``pinocchio.log3`` itself near a half turn."""
    skew = np.stack([rel[:, 2, 1] - rel[:, 1, 2], rel[:, 0, 2] - rel[:, 2, 0],
                     rel[:, 1, 0] - rel[:, 0, 1]], axis=1)
    s = 0.5 * np.linalg.norm(skew, axis=1)
    theta = np.arctan2(s, 0.5 * (np.trace(rel, axis1=1, axis2=2) - 1.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        factor = np.where(s > 1e-8, theta / (2.0 * s), 0.5 + theta * theta / 12.0)
    out = skew * factor[:, None]
    far = np.flatnonzero(theta > NEAR_HALF_TURN)
    for k in far:
        out[k] = pin.log3(rel[k])
    return out


def end_effector_series(problem, q_dofs: np.ndarray, dt: float):
    """Per tick: positions (N, 3), rotations (N, 3, 3), and the linear and angular
    end-effector speed over the controlled components ([m/s], [rad/s]) as the mean over
    the tick that ends there (``|p_k - p_k-1| / dt``, ``|log3(R_k R_k-1^T)| / dt``; 0 at
    the first tick)."""
    robot, task = problem.robot, problem.task
    # without continuous joints a configuration is its joint values (no per-tick rebuild)
    qs = q_dofs if robot.nq == robot.nv else [robot.q_from_dofs(q) for q in q_dofs]
    poses = [robot.frame_pose(q) for q in qs]
    rows = task.indices
    pm, rm = rows[rows < 3], rows[rows >= 3] - 3
    p = np.array([x.translation for x in poses])
    R = np.array([x.rotation for x in poses])
    lin = np.zeros(len(poses))
    ang = np.zeros(len(poses))
    lin[1:] = np.linalg.norm(np.diff(p[:, pm], axis=0), axis=1) / dt
    if rm.size and len(poses) > 1:
        rel = R[1:] @ np.transpose(R[:-1], (0, 2, 1))
        ang[1:] = _rotation_distance(rel, np.eye(3), rm) / dt
    return p, R, lin, ang


def settling(problem, rollout, band: Band | None = None) -> Settling:
    """ISO 9283 figures and the scaled arrival of a recorded rollout of ``problem``."""
    band = band or task_band(problem)
    task = problem.task
    t = rollout.t
    p, R, lin, ang = end_effector_series(problem, rollout.q, problem.settings.dt)
    rows = task.indices
    pm, rm = rows[rows < 3], rows[rows >= 3] - 3
    has_rot = bool(rm.size)
    goal = problem.goal
    pos_att = np.linalg.norm(p[:, pm] - p[-1, pm], axis=1)
    pos_goal = np.linalg.norm(p[:, pm] - goal.translation[pm], axis=1)
    pos = Stabilisation(*stabilisation(t, pos_att, band.position))
    rot, rot_goal = None, np.zeros(len(t))
    if has_rot:
        rot = Stabilisation(*stabilisation(t, _rotation_distance(R, R[-1], rm),
                                           band.orientation))
        rot_goal = _rotation_distance(R, goal.rotation, rm)
    ok = (pos_goal <= band.position) & (lin <= band.speed)
    if has_rot:
        ok &= (rot_goal <= band.orientation) & (ang <= band.angular_speed)
    bad = np.flatnonzero(~ok)
    scaled = None if not ok[-1] else float(t[0 if bad.size == 0 else int(bad[-1]) + 1])
    return Settling(band, pos, rot, float(pos_goal[-1]), float(rot_goal[-1]), scaled,
                    float(lin.max()))


def iso_line(st) -> str:
    """The summary line of the ISO 9283 figures (:class:`~planner.evaluation.settling.Settling`)."""

    def part(name, s, scale, unit):
        if s is None:
            return ""
        if s.first_entry is None:
            return f"; {name}: not settled in the band"
        return (f"; {name} stabilisation {s.time:.3f} s ({s.first_entry:.3f} to "
                f"{s.settled:.3f} s), overshoot {scale * s.overshoot:.3g} {unit}")

    b = st.band
    scaled = ("did not arrive within the horizon" if st.scaled_arrival is None
              else f"{st.scaled_arrival:.3f} s")
    return (f"ISO 9283 band {b.rule}, around the attained pose\n"
            f"ISO 9283 figures:{part('position', st.position, 1e3, 'mm')[1:]}"
            f"{part('orientation', st.orientation, 1e3, 'mrad')}"
            f"; arrival with this band and end-effector rest: {scaled}")
