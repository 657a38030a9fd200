"""Timing laws s(t) along the straight task-space path, and their shape parameters.

Every timing law moves the reference along the same straight line in task coordinates,
``z_d(t) = z0 + (zf - z0) s(t)``, s from 0 at t = 0 to 1 at t = T_f, held at 1 after.

- ``poly``: s is the rest-to-rest cubic or quintic of the paper (``task.order``); the
  reference is then :class:`planner.reference.polynomial.PolynomialTrajectory`, as always. No
  shape parameter.
- ``topp``: the time-optimal timing of the path (TOPP-RA under the joint torque and
  velocity limits, perfect tracking), smoothed by a moving average of width W and
  stretched to T_f (:class:`SmoothedTopp`). One shape parameter, the smoothing
  fraction ``w = W / T0`` (T0 the TOPP-RA duration), which the GA optimises with T_f.

The TOPP-RA profile (:class:`ToppProfile`) is piecewise constant in path acceleration
(toppra's ``ParametrizeConstAccel``): on knot interval i, t in [t_i, t_i+1],
``s = s_i + v_i (t - t_i) + a_i (t - t_i)^2 / 2``. The moving average of width W,

    s_W(t) = (1 / W) integral_{t - W/2}^{t + W/2} s(t') dt'

(s = 0 before 0 and 1 after T0), is in closed form from the integral S(t) of s; its
derivatives are differences of s and of s_dot over the window, so s_W is rest to rest
(s_W_dot = s_W_ddot = 0 at both ends), monotone (s_W_dot is an average of s_dot >= 0),
has a continuous acceleration (an average of a bounded one) and a bounded jerk
(|jerk| <= 2 max |a| / W). It lasts T0 + W; the law used for T_f is
``sigma(t) = s_W(t (T0 + W) / T_f - W / 2)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.core.exceptions import ConfigError, option

TIMINGS = ("poly", "topp")
# TOPP-RA grid points of the shape (the bound itself: planner.baselines.bounds). Its T0 is
# 0.93 % above the grid limit on planar3, but finer grids gave later arrivals under the
# closed loop (planar3 topp/osc: 0.979 s at 501 points, 0.985 / 0.986 / 0.984 s at 1001
# / 2001 / 4001; UR5 0.409 / 0.410 s at 501 / 2001; docs/performance.md), so the shape
# keeps it and :func:`grid_limit` reports how far its T0 is from the limit.
TOPP_GRID = 501
PATH_POINTS = 201  # IK points of the joint path behind the shape (cubic spline between)
SMOOTHING_BOUNDS = (0.005, 0.3)  # GA interval of the topp smoothing fraction w [-]


def shape_bounds(timing: str) -> tuple[tuple[float, float], ...]:
    """GA interval of each shape parameter of ``timing`` (empty for ``poly``)."""
    check_timing(timing)
    return () if timing == "poly" else (SMOOTHING_BOUNDS,)


def shape_names(timing: str) -> tuple[str, ...]:
    """Names of the shape parameters of ``timing``, in decision-vector order."""
    check_timing(timing)
    return () if timing == "poly" else ("smoothing",)


def check_timing(timing: str) -> None:
    """Raise ConfigError for an unknown timing law."""
    if timing not in TIMINGS:
        raise ConfigError(f"timing {timing!r}: choose one of {', '.join(TIMINGS)}")


@dataclass(frozen=True)
class ToppProfile:
    """The TOPP-RA timing of the path: knots of piecewise-constant path acceleration.

    Attributes:
        t: knot times in [s], (K,), t[0] = 0, t[-1] = T0.
        s: path parameter at the knots [-], (K,), from 0 to 1.
        v: path speed s_dot at the knots in [1/s], (K,), 0 at both ends.
        a: path acceleration on each interval in [1/s^2], (K - 1,).
        S: integral of s from 0 to each knot in [s], (K,).
        n_grid: TOPP-RA grid points it was computed on.
    """

    t: np.ndarray
    s: np.ndarray
    v: np.ndarray
    a: np.ndarray
    S: np.ndarray
    n_grid: int

    @classmethod
    def from_speeds(cls, grid: np.ndarray, speed: np.ndarray) -> ToppProfile:
        """The profile with path speed ``speed`` [1/s] at the points ``grid`` of s and a
        constant path acceleration in between."""
        grid = np.asarray(grid, dtype=float)
        v = np.maximum(np.asarray(speed, dtype=float), 0.0)
        ds = np.diff(grid)
        dt = 2.0 * ds / (v[:-1] + v[1:])
        if not np.all(np.isfinite(dt)):
            raise ConfigError("the TOPP-RA profile stops inside the path; no topp timing")
        a = (v[1:] ** 2 - v[:-1] ** 2) / (2.0 * ds)
        t = np.concatenate([[0.0], np.cumsum(dt)])
        S = np.concatenate(
            [[0.0], np.cumsum(grid[:-1] * dt + 0.5 * v[:-1] * dt**2 + a * dt**3 / 6.0)]
        )
        return cls(t, grid, v, a, S, len(grid))

    @property
    def duration(self) -> float:
        """T0 in [s]."""
        return float(self.t[-1])

    def integral(self, t: np.ndarray, k: int) -> np.ndarray:
        """S(t) for k = -1, s(t) for k = 0, s_dot(t) for k = 1, with s = 0 before 0 and
        s = 1 after T0 (so S grows by t - T0 after T0)."""
        return self._integral(self._locate(t), t, k)

    def integrals(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(S(t), s(t), s_dot(t)) as :meth:`integral` gives each (the same numbers), with
        the knot intervals of ``t`` looked up once."""
        at = self._locate(t)
        return self._integral(at, t, -1), self._integral(at, t, 0), self._integral(at, t, 1)

    def _locate(self, t: np.ndarray):
        """The knot interval of every time ``t`` [s] and the values there."""
        i = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.a) - 1)
        x = np.clip(t, 0.0, self.duration) - self.t[i]
        return x, self.a[i], self.v[i], self.s[i], i

    def _integral(self, at, t: np.ndarray, k: int) -> np.ndarray:
        T0 = self.duration
        x, a, v, s, i = at
        before, after = t < 0.0, t > T0
        if k == -1:
            out = self.S[i] + s * x + 0.5 * v * x**2 + a * x**3 / 6.0
            out = np.where(after, self.S[-1] + (t - T0), out)
            return np.where(before, 0.0, out)
        if k == 0:
            out = s + v * x + 0.5 * a * x**2
            return np.where(before, 0.0, np.where(after, 1.0, out))
        out = v + a * x
        return np.where(before | after, 0.0, out)

    def to_dict(self) -> dict:
        """Knots as plain lists (times [s], s [-], s_dot [1/s])."""
        return {"n_grid": self.n_grid, "t": self.t.tolist(), "s": self.s.tolist(),
                "s_dot": self.v.tolist()}


@dataclass(frozen=True)
class SmoothedTopp:
    """The ``topp`` timing law sigma(t) on [0, T_f] (module docstring).

    Attributes:
        profile: the TOPP-RA profile of the path.
        smoothing: w = W / T0, the moving-average width over the TOPP-RA duration [-].
        duration: T_f in [s].
    """

    profile: ToppProfile
    smoothing: float
    duration: float

    def __post_init__(self) -> None:
        w, T = self.smoothing, self.duration
        if not (math.isfinite(w) and w > 0):
            raise ConfigError(f"topp smoothing {w!r} must be a positive fraction")
        if not (math.isfinite(T) and T > 0):
            raise ConfigError(f"motion time must be a positive number of seconds, got {T!r}")

    def evaluate(self, t: np.ndarray, derivative: int = 0) -> np.ndarray:
        """sigma, sigma_dot [1/s] or sigma_ddot [1/s^2] at times ``t`` [s] (clamped to
        [0, T_f])."""
        p = self.profile
        W = self.smoothing * p.duration
        scale = (p.duration + W) / self.duration
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        x = t * scale - 0.5 * W
        hi, lo = x + 0.5 * W, x - 0.5 * W
        out = (p.integral(hi, derivative - 1) - p.integral(lo, derivative - 1)) / W
        out = out * scale**derivative
        if derivative == 0:
            out = np.where(t >= self.duration, 1.0, out)
        elif derivative in (1, 2):
            out = np.where(t >= self.duration, 0.0, out)
        return out

    def evaluate_all(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(sigma, sigma_dot, sigma_ddot) at times ``t`` [s]: :meth:`evaluate` of each
        derivative (the same numbers), with the profile looked up once per window end
        instead of three times."""
        p = self.profile
        W = self.smoothing * p.duration
        scale = (p.duration + W) / self.duration
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        x = t * scale - 0.5 * W
        hi, lo = p.integrals(x + 0.5 * W), p.integrals(x - 0.5 * W)
        end = t >= self.duration
        out = []
        for derivative in (0, 1, 2):
            d = (hi[derivative] - lo[derivative]) / W
            d = d * scale**derivative
            out.append(np.where(end, 1.0 if derivative == 0 else 0.0, d))
        return out[0], out[1], out[2]

    def parameters(self) -> dict:
        """The shape parameters by name."""
        return {"smoothing": self.smoothing}


@dataclass(frozen=True)
class StraightLine:
    """z(t) = z0 + (zf - z0) sigma(t) over the six chart coordinates, with the interface
    of :class:`planner.reference.polynomial.PolynomialTrajectory` that references use.

    Attributes:
        z0: start coordinates (6,).
        zf: goal coordinates (6,).
        timing: the timing law sigma.
    """

    z0: np.ndarray
    zf: np.ndarray
    timing: SmoothedTopp

    @property
    def duration(self) -> float:
        """T_f in [s]."""
        return self.timing.duration

    def evaluate(self, t: float | np.ndarray, derivative: int = 0) -> np.ndarray:
        """Coordinates (or their derivatives) at times ``t`` [s]: (6,) or (len(t), 6)."""
        ts = np.atleast_1d(np.asarray(t, dtype=float))
        s = self.timing.evaluate(ts, derivative)[:, None]
        d = self.zf - self.z0
        out = (self.z0 + d * s) if derivative == 0 else d * s
        return out[0] if np.ndim(t) == 0 else out


def topp_profile(problem, n_grid: int = TOPP_GRID) -> ToppProfile:
    """TOPP-RA profile of the problem's straight path (:func:`.topp.toppra_speeds`).

    Raises:
        ConfigError: no admissible timing of the path (the message says why).
    """
    from planner.core.exceptions import InputError
    from planner.reference import topp

    try:
        grid, speed = topp.toppra_speeds(problem, topp.joint_path(problem, PATH_POINTS), n_grid)
    except InputError as exc:
        raise ConfigError(
            f"{option('timing')} topp needs the TOPP-RA timing of the path: {exc}"
        ) from None
    return ToppProfile.from_speeds(grid, speed)


@dataclass(frozen=True)
class GridLimit:
    """The TOPP-RA duration of the path at the grid limit, estimated from three grids.

    Attributes:
        value: the estimate [s] (second-order Richardson extrapolation).
        error: its error estimate [s]: the change from the first-order extrapolation on
            the two finer grids.
        grids: the grid points used, (n, 2n - 1, 4n - 3).
        durations: T0 on each of them [s].
    """

    value: float
    error: float
    grids: tuple[int, int, int]
    durations: tuple[float, float, float]

    def to_dict(self) -> dict:
        """Plain data (times in [s])."""
        return {"value_s": self.value, "error_s": self.error, "grids": list(self.grids),
                "durations_s": list(self.durations)}


def grid_limit(problem, n_grid: int = TOPP_GRID) -> GridLimit:
    """The grid limit of the TOPP-RA duration of the problem's straight path (the path of
    :func:`topp_profile`): the duration B(N) converges like L + a / N + b / N^2, so on
    grids of n, 2n - 1 and 4n - 3 points (intervals doubling) R1 = 2 B(2N) - B(N) per
    pair and L = (4 R1(fine) - R1(coarse)) / 3. Costs two TOPP-RA runs on the finer grids
    (about 0.15 s on planar3), so only reports that show it call it.

    Raises:
        ConfigError: no admissible timing of the path.
    """
    from planner.core.exceptions import InputError
    from planner.reference import topp

    grids = (n_grid, 2 * n_grid - 1, 4 * n_grid - 3)
    try:
        path = topp.joint_path(problem, PATH_POINTS)
        b = tuple(ToppProfile.from_speeds(*topp.toppra_speeds(problem, path, n)).duration
                  for n in grids)
    except InputError as exc:
        raise ConfigError(f"the TOPP-RA grid limit: {exc}") from None
    coarse, fine = 2.0 * b[1] - b[0], 2.0 * b[2] - b[1]
    value = (4.0 * fine - coarse) / 3.0
    return GridLimit(value, abs(value - fine), grids, b)


def with_grid_limit(timing: dict, problem) -> dict:
    """A result's ``timing`` record with, for ``topp``, the grid limit of T0
    (``toppra_grid_limit``, :func:`grid_limit`): computed for the JSON only."""
    if timing.get("family") != "topp":
        return timing
    limit = grid_limit(problem, timing["profile"]["n_grid"])
    return {**timing, "toppra_grid_limit": limit.to_dict()}
