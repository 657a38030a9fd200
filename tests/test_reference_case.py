"""The paper's planar 3-DOF case with the gains of ``configs/planar3-paper.toml``.

The four gains are fitted (scripts/calibrate_gains.py) to the paper's three numbers:
cubic T_f 1.290893 s, quintic T_f 1.610158 s, overshoot 2.56 %, on the converged plant
(Heun, h = 1 ms). No set meets all three within 1 %, 1 % and 0.5 points
(docs/reference-case.md); the fit gives 1.3119 s (+1.63 %), 1.5916 s (-1.15 %) and a
2.18 % overshoot. These tests pin that fit.

What they prove, without two full GA runs: at 1.003 T_fit the simulated motion keeps
every joint limit and arrives; at every T_f on a 0.01 s grid from the GA's lower bound
up to 0.997 T_fit it does not. So the minimum feasible T_f lies within 0.3 % of the fit,
unless a feasible window narrower than 0.01 s hides below (which a GA would almost
surely miss too). A small GA through the ``plan`` command with the configuration file
then lands inside that band, with the fitted overshoot.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from planner import build as config
from planner.baselines import bounds
from planner.cli.plan import main
from planner.evaluation.evaluator import Evaluator
from planner.search.plan import Plan
from planner.spec import config as spec_config
from tests.conftest import PLANAR3, ROOT, planar3_spec

CONFIG = ROOT / "configs" / "planar3-paper.toml"
PAPER_T = {3: 1.290893, 5: 1.610158}
PAPER_OVERSHOOT = 0.0256
FIT_T = {3: 1.311875, 5: 1.591641}  # scan + bisection to 0.1 ms (calibrate_gains.py)
FIT_OVERSHOOT = {3: 0.02184, 5: 0.01438}  # largest component excursion / travel


def paper_plan(order: int) -> Plan:
    return config.build(planar3_spec(**spec_config.load_toml(CONFIG), **{"task.order": order}))


@pytest.fixture(scope="module", params=[3, 5], ids=["cubic", "quintic"])
def paper(request):
    return request.param, paper_plan(request.param)


def test_the_fit_is_the_best_compromise_not_a_reproduction():
    # stated residuals against the paper: outside 1 % for both T_f, inside 0.5 points
    # for the overshoot (docs/reference-case.md shows that no set meets all three)
    assert FIT_T[3] / PAPER_T[3] - 1 == pytest.approx(0.0163, abs=5e-4)
    assert FIT_T[5] / PAPER_T[5] - 1 == pytest.approx(-0.0115, abs=5e-4)
    assert abs(max(FIT_OVERSHOOT.values()) - PAPER_OVERSHOOT) < 0.005


def test_just_above_the_fitted_time_every_limit_holds(paper):
    order, plan = paper
    problem = plan.problem
    assert problem.objective == "reference"
    assert problem.settings.integrator == "heun"  # the converged plant (docs/modelling.md)
    rollout = problem.rollout(1.003 * FIT_T[order], record=True)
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


def test_the_plant_of_the_fit_is_converged(paper):
    # Halving the integration step (controller rate fixed) leaves the motion at the
    # fitted time unchanged to far inside the 0.1 % criterion of docs/modelling.md.
    order, plan = paper
    t = 1.003 * FIT_T[order]
    spec = {**spec_config.load_toml(CONFIG), "task.order": order, "simulation.substeps": 2}
    halved = config.build(planar3_spec(**spec)).problem
    a = plan.problem.rollout(t, record=True)
    b = halved.rollout(t, record=True)
    for x, y in ((a.v, b.v), (a.tau, b.tau)):
        peak_a, peak_b = np.max(np.abs(x), axis=0), np.max(np.abs(y), axis=0)
        assert np.all(np.abs(peak_a - peak_b) <= 1e-4 * peak_a)


def test_nothing_below_the_fitted_time_is_feasible(paper):
    order, plan = paper
    problem = Evaluator(plan.problem)
    below = 0.997 * FIT_T[order]
    grid = np.arange(plan.search.t_min, below, 0.01)
    feasible = [t for t in np.append(grid, below) if problem.evaluate(t).feasible]
    assert feasible == []
    # Just below, the limit that breaks is the torque of joint 1 (not the arrival).
    worst = problem.evaluate(below).feasibility.violated[0]
    assert (worst.joint, worst.quantity) == ("joint1", "effort")


def test_the_time_optimal_bound_is_below_the_closed_loop_result(paper):
    order, plan = paper
    t_opt = bounds.toppra_bound(plan.problem)
    assert t_opt < 0.99 * PAPER_T[order]


@pytest.mark.parametrize("order", [3, 5])
def test_plan_with_the_configuration_file_gives_the_fit(tmp_path, order):
    out = tmp_path / "plan.json"
    t = FIT_T[order]
    code = main([
        "--urdf", str(PLANAR3), "--config", str(CONFIG), "--order", str(order),
        "--population", "6", "--generations", "3", "--elites", "2",
        "--t-min", f"{0.9 * t}", "--t-max", f"{1.1 * t}",
        "--json", str(out), "--quiet",
    ])
    assert code == 0
    result = json.loads(out.read_text())["result"]
    assert result["feasible"] and result["objective"] == "reference"
    assert result["t_f"] == pytest.approx(t, rel=0.003)
    assert result["active"]["joint"] == "joint1" and result["active"]["quantity"] == "effort"
    over = max(v for v in result["overshoot"].values() if v is not None)
    assert over == pytest.approx(FIT_OVERSHOOT[order], abs=1e-3)
    assert result["arrival_time"] is not None
