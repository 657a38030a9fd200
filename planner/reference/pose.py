"""End-effector reference: the trajectory from the start pose to the goal pose.

With the ``poly`` timing, positions follow one polynomial per coordinate and
orientation one polynomial per chart coordinate (see :mod:`planner.model.task_space`); for a
fixed rotation axis, as in the planar case, this is the plain angle polynomial of the
paper. With another timing law (:mod:`planner.reference.timing`) every coordinate moves along the
same straight line z0 + (zf - z0) s(t).

Rates. On a rest-to-rest reference the chart coordinates move along a straight line
from rho0, so the rotation turns about the fixed axis log3(R_f R0^T): the chart rate
and its derivative are then exactly the angular velocity and acceleration of R_d in
the base frame, which is what :meth:`PoseReference.rates` hands to a controller with
feed-forward. (With non-zero boundary rates of a polynomial the axis moves and the
chart rate is the angular velocity only to first order.)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from planner.core.exceptions import ConfigError
from planner.model.task_space import TaskSpace, line_ends
from planner.reference.polynomial import PolynomialTrajectory

if TYPE_CHECKING:
    from planner.reference.timing import SmoothedTopp, StraightLine


@dataclass(frozen=True)
class PoseReference:
    """Target pose z_d(t) over t in [0, T] (held at the goal afterwards).

    Attributes:
        task: the task space (chart and controlled components).
        poly: polynomial over all six chart coordinates (``poly`` timing), else None.
        line: the straight line with another timing law, else None.
    """

    task: TaskSpace
    poly: PolynomialTrajectory | None
    line: StraightLine | None = None
    # the timing law's samples at the chart's ticks, per (dt, n): chart() and rates()
    # of one run share one evaluation of the law (_law_rows)
    _rows: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @classmethod
    def along_line(
        cls, task: TaskSpace, start: pin.SE3, goal: pin.SE3, timing: SmoothedTopp,
        ends: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> PoseReference:
        """Reference from ``start`` to ``goal`` along the straight line with ``timing``
        (``ends``: their :func:`~planner.model.task_space.line_ends`, if known)."""
        from planner.reference.timing import StraightLine

        z0, zf = ends if ends is not None else line_ends(task, start, goal)
        return cls(task, None, StraightLine(z0, zf, timing))

    @property
    def motion(self) -> PolynomialTrajectory | StraightLine:
        """The trajectory of the six chart coordinates (polynomial or straight line)."""
        return self.poly if self.line is None else self.line

    @classmethod
    def create(
        cls,
        task: TaskSpace,
        start: pin.SE3,
        goal: pin.SE3,
        order: int,
        duration: float,
        v0: Sequence[float] | None = None,
        vf: Sequence[float] | None = None,
        a0: Sequence[float] | None = None,
        af: Sequence[float] | None = None,
        ends: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> PoseReference:
        """Reference from ``start`` to ``goal`` in ``duration`` [s].

        Boundary rates ``v0, vf`` and second derivatives ``a0, af`` are given per
        controlled component; uncontrolled coordinates start and end at rest. ``ends``:
        the chart coordinates of start and goal (:func:`line_ends`), if known.
        """
        z0, zf = ends if ends is not None else line_ends(task, start, goal)
        full = []
        for name, vec in (("v0", v0), ("vf", vf), ("a0", a0), ("af", af)):
            if vec is None:
                full.append(None)
                continue
            vec = np.asarray(vec, dtype=float).reshape(-1)
            if vec.size != task.dim:
                raise ConfigError(f"{name} needs {task.dim} values ({', '.join(task.components)})")
            out = np.zeros(6)
            out[task.indices] = vec
            full.append(out)
        poly = PolynomialTrajectory.from_boundary(order, duration, z0, zf, *full)
        return cls(task, poly)

    @property
    def duration(self) -> float:
        """Motion time T in [s]."""
        return self.motion.duration

    def coefficients(self) -> np.ndarray | None:
        """Coefficients of the controlled components, shape (order + 1, m); None for a
        timing law that is not a polynomial."""
        if self.poly is None:
            return None
        return self.poly.coefficients[:, self.task.indices]

    def format(self, digits: int = 4) -> list[str]:
        """The controlled components' polynomials in powers of t, as the paper prints them
        (for another timing law: each component as z0 + (zf - z0) s(t))."""
        if self.poly is None and hasattr(self.line, "format"):  # a sequence, a joint move
            return self.line.format(self.task, digits)
        if self.poly is None:
            line = self.line
            out = []
            for c, i in zip(self.task.components, self.task.indices, strict=True):
                d = line.zf[i] - line.z0[i]
                sign = "-" if d < 0 else "+"
                out.append(f"{c} = {line.z0[i]:.{digits}f} {sign} {abs(d):.{digits}f} s(t)")
            return out
        sub = PolynomialTrajectory(self.coefficients(), self.poly.duration)
        return sub.format(self.task.components, digits)

    def rates(self, dt: float, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Reference rates of the controlled coordinates at t = 0, dt, ..., (n - 1) dt:
        (n, m) velocities [m/s, rad/s] and (n, m) accelerations [m/s^2, rad/s^2] in the
        base frame (zero from the first tick at or after T on)."""
        t = np.arange(n) * dt
        k = min(int(np.searchsorted(t, self.duration)), n)
        idx = self.task.indices
        vel = np.zeros((n, idx.size))
        acc = np.zeros((n, idx.size))
        rows = self._law_rows(dt, n)
        if k and rows is not None and k <= len(rows[0]):
            d = self.line.zf - self.line.z0
            vel[:k] = (d * rows[1][:k, None])[:, idx]
            acc[:k] = (d * rows[2][:k, None])[:, idx]
        elif k:
            vel[:k] = self.motion.evaluate(t[:k], 1)[:, idx]
            acc[:k] = self.motion.evaluate(t[:k], 2)[:, idx]
        return vel, acc

    def path_parameter(self, t: np.ndarray, derivative: int = 0) -> np.ndarray:
        """The timing s(t) of the straight line z0 + (zf - z0) s(t) [-], or its first or
        second derivative [1/s, 1/s^2], at times ``t`` [s] (clamped to [0, T]): the
        timing law of a line, or the rest-to-rest cubic or quintic from 0 to 1 of a
        polynomial reference (the same line when its boundary rates are zero; the
        joint-space laws refuse others).

        Raises:
            ConfigError: a polynomial reference with non-zero boundary rates.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if self.line is not None:
            return self.line.timing.evaluate(t, derivative)
        unit = PolynomialTrajectory.from_boundary(self.poly.order, self.duration, [0.0], [1.0])
        return unit.evaluate(t, derivative)[:, 0]

    def chart(self, dt: float, n: int) -> np.ndarray:
        """All six chart coordinates (k, 6) at t = 0, dt, ..., (k - 1) dt, up to the first
        tick at or after T (k <= n): from there on the reference holds that last row (the
        same numbers evaluate() gives for clamped times)."""
        rows = self._law_rows(dt, n)
        if rows is not None:  # z0 + (zf - z0) sigma, as StraightLine.evaluate
            line = self.line
            return line.z0 + (line.zf - line.z0) * rows[0][:, None]
        t, k = self._chart_ticks(dt, n)
        return self.motion.evaluate(t[:k])

    def _chart_ticks(self, dt: float, n: int) -> tuple[np.ndarray, int]:
        """The times [s] of :meth:`chart` and how many of them it samples."""
        t = np.arange(min(int(np.ceil(self.duration / dt)) + 2, n)) * dt
        return t, min(int(np.searchsorted(t, self.duration)) + 1, n)

    def _law_rows(self, dt: float, n: int):
        """(sigma, sigma_dot, sigma_ddot) at the ticks of :meth:`chart` when the motion
        is a straight line whose timing law evaluates all three at once (``topp``), each
        the same numbers as its own evaluation; computed once per (dt, n); else None."""
        from planner.reference.timing import SmoothedTopp, StraightLine

        if not (isinstance(self.line, StraightLine)
                and isinstance(self.line.timing, SmoothedTopp)):
            return None
        key = (dt, n)
        if key not in self._rows:
            t, k = self._chart_ticks(dt, n)
            self._rows.clear()  # one run's grid at a time
            self._rows[key] = self.line.timing.evaluate_all(t[:k])
        return self._rows[key]

    def sample(self, dt: float, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Target positions (n, 3), rotations (n, 3, 3) and controlled coordinates (n, m)
        at t = 0, dt, ..., (n - 1) dt."""
        head = self.chart(dt, n)
        z = held(head, n)
        R = held(exp3_batch(head[:, 3:] - self.task.rho0) @ self.task.R0, n)
        return z[:, :3].copy(), R, z[:, self.task.indices]


def held(rows: np.ndarray, n: int) -> np.ndarray:
    """``rows`` (k, ...) extended to ``n`` rows by holding the last one (k <= n)."""
    out = np.empty((n, *rows.shape[1:]))
    out[: len(rows)] = rows
    out[len(rows):] = rows[-1]
    return out


def exp3_batch(w: np.ndarray) -> np.ndarray:
    """``pinocchio.exp3`` of every row of ``w`` (N, 3) in [rad], as (N, 3, 3), vectorised
    with the same Rodrigues formula and small-angle series (agrees to rounding)."""
    w = np.asarray(w, dtype=float)
    t2 = (w * w).sum(axis=1)
    t = np.sqrt(t2)
    small = t < 1e-4
    safe_t = np.where(small, 1.0, t)
    ct, st = np.cos(t), np.sin(t)
    a = np.where(small, 1.0 - t2 / 6.0, st / safe_t)
    b = np.where(small, 0.5 - t2 / 24.0, (1.0 - ct) / np.where(small, 1.0, t2))
    R = b[:, None, None] * (w[:, :, None] * w[:, None, :])
    aw = a[:, None] * w
    R[:, 0, 1] -= aw[:, 2]
    R[:, 1, 0] += aw[:, 2]
    R[:, 0, 2] += aw[:, 1]
    R[:, 2, 0] -= aw[:, 1]
    R[:, 1, 2] -= aw[:, 0]
    R[:, 2, 1] += aw[:, 0]
    R[:, [0, 1, 2], [0, 1, 2]] += ct[:, None]
    return R
