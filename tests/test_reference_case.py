"""The paper's planar 3-DOF case: the reference configuration reproduces both results.

``configs/planar3-paper.toml`` (gains fitted by scripts/calibrate_gains.py) must give the
paper's minimum motion times, cubic 1.290893 s and quintic 1.610158 s, within 1 %.

What the tests prove, without two full GA runs: at 1.01 T_paper the simulated motion
keeps every joint limit and arrives; at every T_f on a 0.01 s grid from the GA's lower
bound up to 0.99 T_paper it does not. So the minimum feasible T_f lies within 1 % of the
paper's, unless a feasible window narrower than 0.01 s hides below (which a GA would
almost surely miss too). A small GA through the ``plan`` command with the configuration
file then lands inside that 1 % band.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from planner import bounds, config
from planner.__main__ import main

from .conftest import PLANAR3, ROOT, planar3_spec

CONFIG = ROOT / "configs" / "planar3-paper.toml"
PAPER_T = {3: 1.290893, 5: 1.610158}


def paper_plan(order: int) -> config.Plan:
    return config.build(planar3_spec(**config.load_toml(CONFIG), **{"task.order": order}))


@pytest.fixture(scope="module", params=[3, 5], ids=["cubic", "quintic"])
def paper(request):
    return request.param, paper_plan(request.param)


def test_just_above_the_paper_time_every_limit_holds(paper):
    order, plan = paper
    problem = plan.problem
    rollout = problem.rollout(1.01 * PAPER_T[order], record=True)
    feas = problem.check(rollout)
    assert feas.feasible, feas.describe_violation()
    # Re-check against the URDF's limits directly (Table 2 of the paper).
    lim = problem.robot.limits
    assert np.all(rollout.q >= lim.lower) and np.all(rollout.q <= lim.upper)
    assert np.all(np.abs(rollout.v) <= lim.velocity)
    assert np.all(np.abs(rollout.tau) <= lim.effort)
    assert rollout.final_position_error < problem.arrival.position
    assert rollout.final_orientation_error < problem.arrival.orientation
    # The motion is not trivial: joint 1 torque is close to its limit.
    assert np.max(np.abs(rollout.tau[:, 0])) > 0.95 * lim.effort[0]


def test_nothing_below_the_paper_time_is_feasible(paper):
    order, plan = paper
    problem = plan.problem
    grid = np.arange(plan.search.t_min, 0.99 * PAPER_T[order], 0.01)
    feasible = [t for t in np.append(grid, 0.99 * PAPER_T[order]) if problem.evaluate(t).feasible]
    assert feasible == []
    # Just below, the limit that breaks is the torque of joint 1 (not the arrival).
    worst = problem.evaluate(0.99 * PAPER_T[order]).feasibility.violated[0]
    assert (worst.joint, worst.quantity) == ("joint1", "effort")


def test_the_time_optimal_bound_is_below_the_closed_loop_result(paper):
    order, plan = paper
    t_opt = bounds.toppra_bound(plan.problem)
    assert t_opt < 0.99 * PAPER_T[order]


@pytest.mark.parametrize("order", [3, 5])
def test_plan_with_the_configuration_file_reproduces_the_paper(tmp_path, order):
    out = tmp_path / "plan.json"
    t = PAPER_T[order]
    code = main([
        "--urdf", str(PLANAR3), "--config", str(CONFIG), "--order", str(order),
        "--population", "6", "--generations", "3", "--elites", "2",
        "--t-min", f"{0.9 * t}", "--t-max", f"{1.1 * t}",
        "--json", str(out), "--quiet",
    ])
    assert code == 0
    result = json.loads(out.read_text())["result"]
    assert result["feasible"]
    assert result["t_f"] == pytest.approx(t, rel=0.01)
    assert result["active"]["joint"] == "joint1" and result["active"]["quantity"] == "effort"
