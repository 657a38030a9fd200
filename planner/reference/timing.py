"""Timing laws s(t) along the straight task-space path, and their shape parameters.

Every timing law moves the reference along the same straight line in task coordinates,
``z_d(t) = z0 + (zf - z0) s(t)``, s from 0 at t = 0 to 1 at t = T_f, held at 1 after.

- ``poly``: s is the rest-to-rest cubic or quintic of the paper (``task.order``); the
  reference is then :class:`planner.reference.polynomial.PolynomialTrajectory`, as always. No
  shape parameter.
- ``topp``: the time-optimal timing of the path (TOPP-RA under the joint torque and
  velocity limits, perfect tracking), smoothed by a triangular moving average of width
  W and stretched to T_f (:class:`SmoothedTopp`). One shape parameter, the smoothing
  fraction ``w = W / T0`` (T0 the TOPP-RA duration), searched with T_f.

The TOPP-RA profile (:class:`ToppProfile`) is piecewise constant in path acceleration
(toppra's ``ParametrizeConstAccel``): on knot interval i, t in [t_i, t_i+1],
``s = s_i + v_i (t - t_i) + a_i (t - t_i)^2 / 2``. The triangular moving average of
width W (two box averages of width h = W / 2 in a row),

    s_W(t) = integral K(t' - t) s(t') dt',  K(x) = (h - |x|) / h^2 on |x| <= h,

(s = 0 before 0 and 1 after T0), is in closed form from the second integral SS(t) of s,
``s_W(t) = (SS(t + h) - 2 SS(t) + SS(t - h)) / h^2``; its k-th derivative is the same
second difference of the (k - 2)-th integral (S, s, s_dot). So s_W is rest to rest
(s_W_dot = s_W_ddot = jerk = 0 at both ends), monotone (s_W_dot is an average of
s_dot >= 0), has a continuous acceleration and a continuous jerk (second differences of
the continuous s and s_dot) with |jerk| <= 4 max |a| / W. It lasts T0 + W; the law used
for T_f is ``sigma(t) = s_W(t (T0 + W) / T_f - W / 2)``. Against the box average of
width W the plan of every task file arrives 0.3-0.8 % earlier (docs/performance.md): a
torque reversal is then an S-curve, not a ramp with corners, and the closed loop needs
less torque beyond perfect tracking at its ends.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from planner.core.exceptions import ConfigError, option
from planner.spec.defaults import DEFAULTS

TIMINGS = ("poly", "topp")
# TOPP-RA grid points of the shape (the bound itself: planner.baselines.bounds). Its T0 is
# 0.93 % above the grid limit on planar3 (within 0.04 % on the other task files), but no
# converged grid arrives as early under the closed loop (planar3 topp/osc 0.971 s; 0.982 /
# 0.988 s from 4001 / 8001 points): the 501-point profile leaves joint 1 1-2 % of torque
# headroom at its reversal, where the closed loop needs it (docs/performance.md). So the
# shape keeps it by default (--topp-grid chooses another) and :func:`grid_limit` reports
# how far its T0 is from the limit.
TOPP_GRID = DEFAULTS["task.topp_grid"]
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


MIN_TOPP_GRID = 11  # points of the coarsest TOPP-RA grid accepted (--topp-grid)


def check_timing(timing: str, topp_grid: int = TOPP_GRID) -> None:
    """Raise ConfigError for an unknown timing law or a TOPP-RA grid of too few points."""
    if timing not in TIMINGS:
        raise ConfigError(f"timing {timing!r}: choose one of {', '.join(TIMINGS)}")
    whole = isinstance(topp_grid, int) and not isinstance(topp_grid, bool)
    if not (whole and topp_grid >= MIN_TOPP_GRID):
        raise ConfigError(
            f"{option('topp_grid')} {topp_grid!r}: give at least {MIN_TOPP_GRID} points "
            f"(default {TOPP_GRID}; finer grids cost more TOPP-RA time)")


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
        SS: integral of S from 0 to each knot in [s^2], (K,).
    """

    t: np.ndarray
    s: np.ndarray
    v: np.ndarray
    a: np.ndarray
    S: np.ndarray
    n_grid: int
    SS: np.ndarray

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
        SS = np.concatenate([[0.0], np.cumsum(
            S[:-1] * dt + 0.5 * grid[:-1] * dt**2 + v[:-1] * dt**3 / 6.0 + a * dt**4 / 24.0)])
        return cls(t, grid, v, a, S, len(grid), SS)

    @property
    def duration(self) -> float:
        """T0 in [s]."""
        return float(self.t[-1])

    @cached_property
    def _pieces(self) -> tuple[np.ndarray, np.ndarray]:
        """Knot times (K,) and, per piece, the values (SS, S, s, s_dot, s_ddot) at its
        start, (5, K + 1): piece 0 is before t = 0 (all zero), piece j the knot interval
        j - 1, piece K after T0 (s = 1 at rest, so S and SS keep growing)."""
        rest = np.array([[self.SS[-1]], [self.S[-1]], [1.0], [0.0], [0.0]])
        inner = np.stack([self.SS[:-1], self.S[:-1], self.s[:-1], self.v[:-1], self.a])
        values = np.hstack([np.zeros((5, 1)), inner, rest])
        return np.concatenate([[0.0], self.t]), values

    def integral(self, t: np.ndarray, k: int) -> np.ndarray:
        """SS(t) for k = -2, S(t) for k = -1, s(t) for k = 0, s_dot(t) for k = 1, with
        s = 0 before 0 and s = 1 after T0 (so S grows by t - T0 after T0)."""
        return self.integrals(t, (k,))[0]

    def integrals(self, t: np.ndarray, orders: tuple[int, ...]) -> list[np.ndarray]:
        """:meth:`integral` of each order in ``orders`` at times ``t`` (the same numbers),
        with the knot pieces of ``t`` looked up once."""
        start, values = self._pieces
        j = np.searchsorted(self.t, t, side="right")
        x = t - start[j]
        columns = values[:, j]
        out = []
        for k in orders:
            rows = columns[k + 2:]  # the Taylor terms of this order and up
            value = rows[-1]
            for m in range(len(rows) - 2, -1, -1):
                value = rows[m] + x * value / (m + 1)
            out.append(value)
        return out

    def to_dict(self) -> dict:
        """Knots as plain lists (times [s], s [-], s_dot [1/s])."""
        return {"n_grid": self.n_grid, "t": self.t.tolist(), "s": self.s.tolist(),
                "s_dot": self.v.tolist()}


@dataclass(frozen=True)
class SmoothedTopp:
    """The ``topp`` timing law sigma(t) on [0, T_f] (module docstring).

    Attributes:
        profile: the TOPP-RA profile of the path.
        smoothing: w = W / T0, the full width of the triangular moving average over the
            TOPP-RA duration [-].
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
        """sigma, sigma_dot [1/s], sigma_ddot [1/s^2] or the jerk [1/s^3] for
        ``derivative`` 0 to 3 at times ``t`` [s] (clamped to [0, T_f])."""
        return self._evaluate(t, (derivative,))[0]

    def evaluate_all(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(sigma, sigma_dot, sigma_ddot) at times ``t`` [s]: :meth:`evaluate` of each
        derivative (the same numbers), with the profile looked up once per window point."""
        sigma, rate, acceleration = self._evaluate(t, (0, 1, 2))
        return sigma, rate, acceleration

    def _evaluate(self, t, derivatives: tuple[int, ...]) -> list[np.ndarray]:
        p = self.profile
        W = self.smoothing * p.duration
        h = 0.5 * W
        scale = (p.duration + W) / self.duration
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        x = t * scale - h
        windows = p.integrals(np.stack([x - h, x, x + h]), tuple(d - 2 for d in derivatives))
        end = t >= self.duration
        out = []
        for derivative, (lo, mid, hi) in zip(derivatives, windows, strict=True):
            value = ((hi - mid) - (mid - lo)) / (h * h) * scale**derivative
            out.append(np.where(end, 1.0 if derivative == 0 else 0.0, value))
        return out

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
