"""Reference trajectory: one polynomial in time per task-space component (eq. 3-4).

Order 3 (cubic) meets boundary positions and velocities; order 5 (quintic) also meets
boundary accelerations. Coefficients are kept in powers of the elapsed time t in [s],
t in [0, T], the way the paper prints them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from planner.core.exceptions import ConfigError

SUPPORTED_ORDERS = (3, 5)
ORDER_NAMES = {3: "cubic", 5: "quintic"}


@dataclass(frozen=True)
class PolynomialTrajectory:
    """Vector polynomial ``y(t) = sum_k coefficients[k] t^k`` on ``t in [0, duration]``.

    Attributes:
        coefficients: array of shape (order + 1, m), row k multiplies t^k.
        duration: motion time T in [s]; outside [0, T] the trajectory holds its end.
    """

    coefficients: np.ndarray
    duration: float

    @property
    def order(self) -> int:
        """Polynomial degree."""
        return self.coefficients.shape[0] - 1

    @classmethod
    def from_boundary(
        cls,
        order: int,
        duration: float,
        y0: Sequence[float],
        yf: Sequence[float],
        v0: Sequence[float] | None = None,
        vf: Sequence[float] | None = None,
        a0: Sequence[float] | None = None,
        af: Sequence[float] | None = None,
    ) -> PolynomialTrajectory:
        """Polynomial through the boundary conditions.

        Args:
            order: 3 or 5.
            duration: motion time T in [s], positive.
            y0, yf: start and end values.
            v0, vf: start and end rates in [unit/s]; zero if omitted.
            a0, af: start and end second derivatives in [unit/s^2]; order 5 only,
                zero if omitted.
        """
        if order not in SUPPORTED_ORDERS:
            raise ConfigError(f"unsupported order {order!r}; choose 3 (cubic) or 5 (quintic)")
        T = float(duration)
        if not np.isfinite(T) or T <= 0:
            raise ConfigError(f"motion time must be a positive number of seconds, got {T!r}")
        y0 = np.asarray(y0, dtype=float)
        yf = np.asarray(yf, dtype=float)
        zeros = np.zeros_like(y0)
        v0 = zeros if v0 is None else np.asarray(v0, dtype=float)
        vf = zeros if vf is None else np.asarray(vf, dtype=float)
        if order == 3:
            if a0 is not None or af is not None:
                raise ConfigError("a cubic cannot meet boundary accelerations; use order 5")
            d = y0 - yf
            c = np.stack(
                [
                    y0,
                    v0,
                    (-3.0 * d - (2.0 * v0 + vf) * T) / T**2,
                    (2.0 * d + (v0 + vf) * T) / T**3,
                ]
            )
            return cls(c, T)
        a0 = zeros if a0 is None else np.asarray(a0, dtype=float)
        af = zeros if af is None else np.asarray(af, dtype=float)
        h = yf - y0
        c3 = (20 * h - (8 * vf + 12 * v0) * T - (3 * a0 - af) * T**2) / (2 * T**3)
        c4 = (-30 * h + (14 * vf + 16 * v0) * T + (3 * a0 - 2 * af) * T**2) / (2 * T**4)
        c5 = (12 * h - 6 * (vf + v0) * T + (af - a0) * T**2) / (2 * T**5)
        return cls(np.stack([y0, v0, 0.5 * a0, c3, c4, c5]), T)

    def evaluate(self, t: float | np.ndarray, derivative: int = 0) -> np.ndarray:
        """Value (or derivative) at time(s) ``t`` in [s], clamped to [0, T].

        Returns an array of shape (m,) for scalar t, else (len(t), m). Past T the
        value holds at y(T) and the derivatives at their end values.
        """
        t_arr = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        c = self.coefficients
        n = c.shape[0]
        if derivative < n:  # the powers of t times the derivative's coefficients
            k = np.arange(derivative, n)
            factor = np.ones(k.size)
            for i in range(derivative):
                factor *= k - i
            out = powers(t_arr, n - derivative) @ (c[derivative:] * factor[:, None])
        else:
            out = np.zeros((t_arr.size, c.shape[1]))
        return out[0] if np.ndim(t) == 0 else out

    def sample(self, dt: float, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Values, rates and second derivatives at t = 0, dt, ..., (n - 1) dt."""
        t = np.arange(n) * dt
        return self.evaluate(t), self.evaluate(t, 1), self.evaluate(t, 2)

    def format(self, labels: Sequence[str], digits: int = 4) -> list[str]:
        """One line per component in powers of t, e.g. ``x = 1.7317 - 5.2779 t^2``."""
        lines = []
        for j, label in enumerate(labels):
            terms = []
            for k, a in enumerate(self.coefficients[:, j]):
                if abs(a) < 0.5 * 10**-digits and k > 0:
                    continue
                mag = f"{abs(a):.{digits}f}"
                power = "" if k == 0 else (" t" if k == 1 else f" t^{k}")
                sign = "-" if a < 0 else "+"
                if not terms:
                    terms.append(("-" if a < 0 else "") + mag + power)
                else:
                    terms.append(f"{sign} {mag}{power}")
            lines.append(f"{label} = " + " ".join(terms))
        return lines


def powers(t: np.ndarray, n: int) -> np.ndarray:
    """The (len(t), n) matrix of t^0, t^1, ..., t^(n - 1), each column the previous one
    times t: ``np.vander(t, n, increasing=True)`` bit for bit (it multiplies in the same
    order), without its accumulation along the short rows (several times slower)."""
    out = np.empty((t.size, n))
    if n:
        out[:, 0] = 1.0
    if n > 1:
        out[:, 1] = t
    for k in range(2, n):
        np.multiply(out[:, k - 1], t, out=out[:, k])
    return out
