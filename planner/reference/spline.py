"""A not-a-knot cubic spline through joint values along the path, in NumPy.

The joint path of :mod:`planner.reference.topp` needs q(s), q'(s) and q''(s) between its
IK points. SciPy's ``CubicSpline`` gives them, but importing ``scipy.interpolate`` costs
about a quarter of a second of start-up, a fifth of a ``--timing topp`` plan; this
module computes the same spline (the same end conditions, equal to rounding: tests
compare it with SciPy's) without it.

On knots x_0 < ... < x_{n-1} with values y_i (one column per joint), the spline is a
cubic on each interval with continuous first and second derivatives at the knots and,
at the ends, a continuous third derivative at x_1 and x_{n-2} ("not-a-knot"). Its
slopes m_i at the knots solve a tridiagonal system (h_i = x_{i+1} - x_i, d_i the secant
slope (y_{i+1} - y_i) / h_i):

    h_i m_{i-1} + 2 (h_{i-1} + h_i) m_i + h_{i-1} m_{i+1} = 3 (h_i d_{i-1} + h_{i-1} d_i)

for the inner knots, and the not-a-knot rows at both ends. On interval i, with
u = x - x_i, the cubic is y_i + m_i u + c2 u^2 + c3 u^3 with
c3 = (m_i + m_{i+1} - 2 d_i) / h_i^2 and c2 = (d_i - m_i) / h_i - c3 h_i.
"""

from __future__ import annotations

import numpy as np


def _tridiagonal(sub: np.ndarray, diag: np.ndarray, sup: np.ndarray,
                 rhs: np.ndarray) -> np.ndarray:
    """Solve the tridiagonal system (Thomas algorithm, no pivoting) for every column of
    ``rhs`` (n, k); ``sub[i]`` multiplies x_{i-1} in row i, ``sup[i]`` x_{i+1}."""
    n = len(diag)
    c = np.empty(n)
    d = np.empty_like(rhs)
    c[0] = sup[0] / diag[0]
    d[0] = rhs[0] / diag[0]
    for i in range(1, n):
        denom = diag[i] - sub[i] * c[i - 1]
        c[i] = sup[i] / denom if i < n - 1 else 0.0
        d[i] = (rhs[i] - sub[i] * d[i - 1]) / denom
    for i in range(n - 2, -1, -1):
        d[i] -= c[i] * d[i + 1]
    return d


class CubicPath:
    """The not-a-knot cubic spline through ``values`` (n, dof) at ``knots`` (n,), n >= 4,
    with the interface toppra's solvers use (``path(s, order)``, ``dof``,
    ``path_interval``, ``waypoints``).

    Attributes:
        knots: the path parameter of the points, increasing, (n,).
        values: the joint values at them, (n, dof).
        coefficients: per interval, (c3, c2, m, y) of y + m u + c2 u^2 + c3 u^3, each
            (n - 1, dof).
    """

    def __init__(self, knots: np.ndarray, values: np.ndarray) -> None:
        x = np.asarray(knots, dtype=float)
        y = np.asarray(values, dtype=float)
        if y.ndim == 1:
            y = y[:, None]
        n = len(x)
        if n < 4 or y.shape[0] != n or np.any(np.diff(x) <= 0.0):
            raise ValueError("a not-a-knot cubic path needs at least 4 increasing knots, "
                             "one row of values per knot")
        h = np.diff(x)
        secant = np.diff(y, axis=0) / h[:, None]
        sub, diag, sup = np.empty(n), np.empty(n), np.empty(n)
        rhs = np.empty_like(y)
        sub[1:-1], diag[1:-1], sup[1:-1] = h[1:], 2.0 * (h[:-1] + h[1:]), h[:-1]
        rhs[1:-1] = 3.0 * (h[1:, None] * secant[:-1] + h[:-1, None] * secant[1:])
        span0, span1 = x[2] - x[0], x[-1] - x[-3]
        diag[0], sup[0] = h[1], span0
        rhs[0] = ((h[0] + 2.0 * span0) * h[1] * secant[0] + h[0] ** 2 * secant[1]) / span0
        diag[-1], sub[-1] = h[-2], span1
        rhs[-1] = (h[-1] ** 2 * secant[-2] + (2.0 * span1 + h[-1]) * h[-2] * secant[-1]) / span1
        m = _tridiagonal(sub, diag, sup, rhs)
        hh = h[:, None]
        c3 = (m[:-1] + m[1:] - 2.0 * secant) / hh**2
        c2 = (secant - m[:-1]) / hh - c3 * hh
        self.knots, self.values = x, y
        self.coefficients = (c3, c2, m[:-1], y[:-1])

    def __call__(self, s, order: int = 0) -> np.ndarray:
        """q(s), q'(s) or q''(s) (``order`` 0, 1, 2) at ``s``: (dof,) for a number, (len(s),
        dof) for an array; the end cubics continue outside [knots[0], knots[-1]]."""
        scalar = np.ndim(s) == 0
        s = np.atleast_1d(np.asarray(s, dtype=float))
        i = np.clip(np.searchsorted(self.knots, s, side="right") - 1, 0, len(self.knots) - 2)
        u = (s - self.knots[i])[:, None]
        c3, c2, m, y = (c[i] for c in self.coefficients)
        if order == 0:
            out = ((c3 * u + c2) * u + m) * u + y
        elif order == 1:
            out = (3.0 * c3 * u + 2.0 * c2) * u + m
        elif order == 2:
            out = 6.0 * c3 * u + 2.0 * c2
        else:
            raise ValueError(f"path derivative of order {order}: 0, 1 or 2")
        return out[0] if scalar else out

    @property
    def dof(self) -> int:
        """Joint values per point."""
        return self.values.shape[1]

    @property
    def path_interval(self) -> np.ndarray:
        """[first knot, last knot]."""
        return np.array([self.knots[0], self.knots[-1]])

    @property
    def waypoints(self) -> tuple[np.ndarray, np.ndarray]:
        """(knots, values)."""
        return self.knots, self.values

    def eval(self, s):  # toppra's older names
        return self(s, 0)

    def evald(self, s):
        return self(s, 1)

    def evaldd(self, s):
        return self(s, 2)
