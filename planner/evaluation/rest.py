"""The rest test of the arrival rule, per tick of a recorded motion.

- ``--arrival-band fixed`` (default): every joint speed at or below the rest tolerance,
  ``max_i |qd_i| <= arrival.velocity`` [rad/s or m/s].
- ``--arrival-band scaled``: the end effector's own speed, as ISO 9283's band defines
  rest (:mod:`planner.evaluation.settling`): ``|v| <= arrival.speed`` [m/s] and, when an
  orientation is controlled, ``|w| <= arrival.angular_speed`` [rad/s], with
  ``(v, w) = J(q) qd`` the twist of the end-effector frame (Pinocchio's
  ``LOCAL_WORLD_ALIGNED`` Jacobian; the norms do not depend on the axes).

The scaled test is exact, and J is computed only where a cheap test cannot decide: the
lever bounds of :func:`planner.evaluation.settling.lever_bounds` give ``|v| <= sum_i
lin_i |qd_i|`` and ``|w| <= sum_i ang_i |qd_i|`` at every configuration, so a tick whose
lever sums are below the rest speeds (by a relative 1e-9, for rounding) is at rest
without J. The pre-test never accepts a tick the exact test rejects; it rejects ticks
the exact test accepts (a folded arm moves its end effector slower than the bound).

:meth:`RestTest.first_arrived` walks back from the last tick so that J is needed only
for the ticks of the final arrived run that fail the pre-test, and the tick before it.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from planner.sim.types import joint_speed

PRETEST_MARGIN = 1e-9  # relative: the pre-test's sums are rounded, the bound is tight


class RestTest:
    """The rest test of one problem's arrival rule (module docstring).

    Args:
        robot: the :class:`~planner.model.robot.RobotModel` (its frame is the end effector).
        arrival: the :class:`~planner.evaluation.constraints.ArrivalTolerance`.
        has_orientation: an orientation component is controlled (the angular test).
    """

    def __init__(self, robot, arrival, has_orientation: bool) -> None:
        self.robot = robot
        self.tol = arrival
        self.scaled = arrival.band == "scaled"
        self.angular = self.scaled and has_orientation
        if self.scaled:
            self.lever = np.asarray(arrival.lever, dtype=float)
            self.lever_angular = np.asarray(arrival.lever_angular, dtype=float)
        self._data = None

    @classmethod
    def of(cls, problem) -> RestTest:
        """The rest test of a planning problem."""
        return cls(problem.robot, problem.arrival, bool(np.any(~problem.task.position_mask)))

    def pretest(self, v: np.ndarray) -> np.ndarray:
        """Per tick of joint speeds ``v`` (N, nv): at rest for sure. The exact test when
        fixed; the lever-bound pre-test when scaled."""
        if not self.scaled:
            return joint_speed(v) <= self.tol.velocity
        a = np.abs(v)
        keep = 1.0 - PRETEST_MARGIN
        ok = a @ self.lever <= self.tol.speed * keep
        if self.angular:
            ok &= a @ self.lever_angular <= self.tol.angular_speed * keep
        return ok

    def speeds(self, q_dofs: np.ndarray, v: np.ndarray) -> tuple[float, float]:
        """The end effector's linear [m/s] and angular [rad/s] speed |J(q) qd| at one
        tick (DOF values ``q_dofs``, joint speeds ``v``)."""
        robot = self.robot
        if self._data is None:
            self._data = robot.model.createData()
        q = q_dofs if robot.nq == robot.nv else robot.q_from_dofs(q_dofs)
        J = pin.computeFrameJacobian(robot.model, self._data, np.asarray(q, dtype=float),
                                     robot.frame_id, pin.LOCAL_WORLD_ALIGNED)
        twist = np.asarray(J) @ np.asarray(v, dtype=float)
        return float(np.linalg.norm(twist[:3])), float(np.linalg.norm(twist[3:]))

    def ratio(self, q_dofs: np.ndarray, v: np.ndarray) -> tuple[float, float]:
        """(peak, limit) of the rest constraint at one tick: the largest joint speed
        and the rest tolerance when fixed; when scaled the end effector's linear speed
        and its rest speed, or the angular pair if that one is the worse."""
        if not self.scaled:
            return float(np.max(np.abs(v))), self.tol.velocity
        lin, ang = self.speeds(q_dofs, v)
        if self.angular and ang / self.tol.angular_speed > lin / self.tol.speed:
            return ang, self.tol.angular_speed
        return lin, self.tol.speed

    def exact(self, q_dofs: np.ndarray, v: np.ndarray) -> bool:
        """At rest at one tick (the exact test)."""
        if not self.scaled:
            return bool(np.max(np.abs(v)) <= self.tol.velocity)
        lin, ang = self.speeds(q_dofs, v)
        return lin <= self.tol.speed and (not self.angular or ang <= self.tol.angular_speed)

    def at(self, q_dofs: np.ndarray, v: np.ndarray) -> bool:
        """At rest at one tick: the pre-test, then (scaled) J only if it fails."""
        return bool(self.pretest(np.atleast_2d(v))[0]) or (self.scaled and self.exact(q_dofs, v))

    def mask(self, q: np.ndarray, v: np.ndarray, start: int = 0) -> np.ndarray:
        """Per tick of (N, nv) DOF values and speeds: at rest (exact), judged from tick
        ``start`` on (False before it)."""
        out = np.zeros(len(v), dtype=bool)
        out[start:] = self.pretest(v[start:])
        if self.scaled:
            for k in np.flatnonzero(~out[start:]) + start:
                out[k] = self.exact(q[k], v[k])
        return out

    def first_arrived(self, pose_ok: np.ndarray, q: np.ndarray, v: np.ndarray) -> int | None:
        """The first index from which every tick is within the pose tolerances
        (``pose_ok``, per tick) and at rest, to the last; None if the last is not."""
        n = len(pose_ok)
        if not self.scaled:
            ok = pose_ok & self.pretest(v)
            if n == 0 or not ok[-1]:
                return None
            bad = np.flatnonzero(~ok)
            return 0 if bad.size == 0 else int(bad[-1]) + 1
        if n == 0 or not pose_ok[-1]:
            return None
        bad = np.flatnonzero(~pose_ok)
        start = 0 if bad.size == 0 else int(bad[-1]) + 1
        for k in np.flatnonzero(~self.pretest(v[start:]))[::-1] + start:
            if not self.exact(q[k], v[k]):  # walking back: the first failure ends the run
                return None if k == n - 1 else int(k) + 1
        return start
