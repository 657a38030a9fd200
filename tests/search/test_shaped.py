"""The shaped (``--timing topp``) search finds the best plan (issue 23, item 3).

A dense scan of (T_f, smoothing), independent of the search: a coarse grid over the
whole smoothing interval and a T_f window holding every shape's feasibility boundary,
then a finer grid around the coarse grid's best point (1 ms in T_f, a tenth of the
coarse smoothing step). The planner's arrival must be no worse than 0.5 % above the
scan's best feasible arrival.
"""

from __future__ import annotations

import numpy as np
import pytest

import planner
from planner.evaluation.evaluator import Evaluator
from planner.sim import kernel

pytestmark = pytest.mark.skipif(not kernel.available(), reason="compiled kernel not built")

TIGHT = {"pos_tol": 0.001, "rot_tol": 0.002, "vel_tol": 0.01}


def _best(ev: Evaluator, t_f: np.ndarray, shapes: np.ndarray) -> tuple[float, float, float]:
    """(arrival, T_f, w) of the best feasible point of the grid t_f x shapes."""
    cands = [(float(t), float(w)) for w in shapes for t in t_f]
    best = (np.inf, np.nan, np.nan)
    for (t, w), e in zip(cands, ev.evaluate_many(cands), strict=True):
        if e.feasibility.feasible and (e.value, t, w) < best:
            best = (e.value, t, w)
    return best


def dense_scan(plan, t_lo: float, t_hi: float) -> tuple[float, float, float]:
    """The best feasible (arrival, T_f, smoothing) of a coarse-then-fine grid scan."""
    (w_lo, w_hi), = plan.problem.shape_bounds
    ev = Evaluator(plan.problem)
    coarse_w = np.linspace(w_lo, w_hi, 16)
    dt = (t_hi - t_lo) / 40
    arrival, t_f, w = _best(ev, np.linspace(t_lo, t_hi, 41), coarse_w)
    assert np.isfinite(arrival), "no feasible point in the scan window"
    dw = coarse_w[1] - coarse_w[0]
    fine_w = np.clip(np.linspace(w - dw, w + dw, 21), w_lo, w_hi)
    fine_t = np.arange(t_f - 1.5 * dt, t_f + dt, 1e-3)
    return min((arrival, t_f, w), _best(ev, fine_t, np.unique(fine_w)))


CASES = {
    "planar3-tight": ("planar3", TIGHT, 0.9, 1.3),
    "planar3": ("planar3", {}, 0.9, 1.3),
    "ur5": ("ur5", {}, 0.35, 0.6),
}


@pytest.mark.parametrize("case", list(CASES))
def test_topp_search_within_half_a_percent_of_a_dense_scan(case):
    robot, options, t_lo, t_hi = CASES[case]
    options = {"timing": "topp", "controller": "osc", **options}
    scan, t_scan, w_scan = dense_scan(planner.build_plan(robot, **options), t_lo, t_hi)
    result = planner.plan(robot, seed=1, **options)
    assert result.feasible
    assert result.arrival_time <= 1.005 * scan, (
        f"{case}: arrival {result.arrival_time:.4f} s at (T_f {result.t_f:.6f} s, "
        f"w {result.search.best_shape[0]:.4f}), scan {scan:.4f} s at ({t_scan:.4f}, {w_scan:.4f})")
