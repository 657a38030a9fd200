"""The plan's result is converged in the plant step: halving the integration step (the
controller rate fixed) moves T_f by under 0.05 % and every limit peak by under 0.1 %
with the default RK4 (and with Heun's method); the old semi-implicit Euler at 1 ms does
not pass the same test.
docs/modelling.md ("Integration") has the table for planar3, the UR5 and the Panda."""

from __future__ import annotations

import numpy as np
import pytest

import planner
from planner.evaluation.constraints import QUANTITIES
from planner.output.result import margin_decimals
from tests.conftest import PLANAR3

QUICK = {"population": 8, "generations": 4, "elites": 2, "t_min": 1.0, "t_max": 3.0}


def largest_peak_change(a, b) -> float:
    """Largest change of a limit peak between two plans: relative to the peak for
    velocity and effort, to the joint's range for position."""
    lim = a.plan.problem.robot.limits
    span = dict(zip(a.joint_names, lim.upper - lim.lower, strict=True))
    worst = 0.0
    for ma, mb in zip(a.margins, b.margins, strict=True):
        assert (ma.joint, ma.quantity) == (mb.joint, mb.quantity)
        if ma.quantity in QUANTITIES:
            scale = span[ma.joint] if ma.quantity == "position" else abs(ma.peak)
            worst = max(worst, abs(mb.peak - ma.peak) / scale)
    return worst


@pytest.fixture(scope="module")
def plans():
    """planar3, quintic: plans at h = 1 ms and 0.5 ms with each integrator."""
    return {
        (integ, n): planner.plan(PLANAR3, order=5, integrator=integ, substeps=n, **QUICK)
        for integ in ("rk4", "heun", "euler")
        for n in (1, 2)
    }


@pytest.mark.parametrize("integrator", ["rk4", "heun"])
def test_halving_the_step_leaves_the_plan_unchanged(plans, integrator):
    coarse, fine = plans[integrator, 1], plans[integrator, 2]
    assert coarse.plan.problem.settings.h == pytest.approx(1e-3)
    assert fine.plan.problem.settings.h == pytest.approx(5e-4)
    assert coarse.feasible and fine.feasible
    assert abs(fine.t_f - coarse.t_f) < 5e-4 * coarse.t_f
    assert largest_peak_change(coarse, fine) < 1e-3
    assert (coarse.active.joint, coarse.active.quantity) == ("joint1", "effort")


def test_euler_at_one_millisecond_is_not_converged(plans):
    """The same test on the old scheme fails: its peaks move by ~0.3 % per halving."""
    coarse, fine = plans["euler", 1], plans["euler", 2]
    assert largest_peak_change(coarse, fine) > 1e-3
    assert abs(fine.t_f - coarse.t_f) > 5e-4 * coarse.t_f


def test_margins_are_printed_to_the_precision_of_the_integration(plans):
    """RK4's margin error is far below the printed digits; Euler's is about 1 %, so its
    margins are printed as whole percents (no "0.0035 %")."""
    rk4, euler = plans["rk4", 1], plans["euler", 1]
    assert 0 <= rk4.margin_error < 1e-7
    assert 2e-3 < euler.margin_error < 5e-2
    # the estimate is the step-halving change: compare it with the two Euler plans
    assert euler.margin_error >= largest_peak_change(euler, plans["euler", 2]) * 0.5
    assert margin_decimals(rk4.margin_error) == 3
    assert margin_decimals(euler.margin_error) == 0
    line = next(s for s in euler.summary().splitlines() if s.startswith("active constraint"))
    assert f"margin {100 * euler.active.margin:.0f} %" in line
    table = [s for s in euler.summary().splitlines() if " effort " in s]
    assert table and all("." not in s.split("%")[0] for s in table), table
    assert np.isfinite(rk4.to_dict()["result"]["margin_error"])
