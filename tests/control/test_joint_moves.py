"""Every law plans a joint-space move (``--path joint``): it exits 0, arrives and a
limit binds; computed torque is not faster than the perfect-tracking bound of the same
joint path; bad joint moves are one line and exit 2."""

from __future__ import annotations

import json

import numpy as np
import pytest

import planner
from planner.baselines.bounds import open_loop_bound
from planner.cli.plan import main as plan_main
from planner.control.registry import CONTROLLERS
from tests.conftest import plan_refuses

QUICK = {"population": 8, "generations": 4, "elites": 2}
BINDS = 0.01  # the active constraint keeps less than 1 % of its limit free


@pytest.mark.parametrize("law", CONTROLLERS)
@pytest.mark.parametrize("robot", ["planar3", "ur5"])
def test_every_law_plans_a_joint_move_that_arrives_with_a_limit_binding(robot, law):
    # jtc arrives after T_f (its integral's tail): on planar3 the quick GA's 8 x 4
    # candidates miss the limit-bound T_f (2.03 s, position-bound), 12 x 8 find it (1.78 s)
    ga = {**QUICK, "population": 12, "generations": 8} if law == "jtc" else QUICK
    result = planner.plan(robot, path="joint", controller=law, **ga)
    assert result.is_feasible()
    assert result.arrival_time is not None
    assert result.active.margin < BINDS
    assert result.active.quantity in ("velocity", "effort", "position")
    data = result.to_dict()
    assert data["inputs"]["path"] == "joint"
    assert "path joint" in result.summary().splitlines()[0]


def test_ctc_on_a_joint_path_is_not_below_its_perfect_tracking_bound():
    result = planner.plan("planar3", path="joint", controller="ctc", objective="reference",
                          **QUICK)
    bound = open_loop_bound(result.plan.problem)  # the same joint path and quintic
    assert np.isfinite(bound)
    assert result.t_f >= bound * (1 - 1e-4)
    # with the exact model and no initial error, ctc tracks the path perfectly: the
    # search finds the bound within its resolution
    assert result.t_f <= bound * 1.01


def test_the_json_says_path_joint_and_where_the_goal_configuration_came_from(tmp_path):
    out = tmp_path / "r.json"
    code = plan_main(["--robot", "planar3", "--path", "joint", "--controller", "ctc",
                      "--population", "8", "--generations", "4", "--elites", "2",
                      "--json", str(out), "--quiet"])
    assert code == 0
    inputs = json.loads(out.read_text())["inputs"]
    assert inputs["path"] == "joint" and inputs["goal"]["q_from"] == "ik"


def test_the_default_path_is_the_line():
    plan = planner.build_plan("planar3")
    assert plan.problem.path == "line"


def test_a_joint_move_without_a_goal_is_one_line_exit_2(capsys, urdf_factory):
    path = urdf_factory([{"axis": "0 0 1"}, {"axis": "0 0 1"}])
    line = plan_refuses(capsys, ["--urdf", str(path), "--q0", "0.1", "0.2", "--path", "joint",
                                 "--limit", "*.effort=50"])
    assert "no goal" in line and "--goal-q" in line


def test_a_joint_move_to_an_unreachable_goal_pose_is_one_line_exit_2(capsys):
    line = plan_refuses(capsys, ["--robot", "planar3", "--path", "joint",
                                 "--goal", "5.0", "5.0", "0.0"])
    assert "goal pose" in line


def test_a_joint_move_with_via_points_is_one_line_exit_2(capsys):
    line = plan_refuses(capsys, ["--robot", "planar3", "--path", "joint",
                                 "--via", "0.5", "1.5", "0"])
    assert "[[segment]]" in line


@pytest.mark.slow  # about 10 s of CPU
def test_a_sequence_of_joint_segments_plans_and_reports_each(tmp_path):
    f = tmp_path / "seq.toml"
    f.write_text('[search]\nt_max = 4.0\n[[segment]]\n'
                 'goal_q = [0.5, -1.5, 1.5, -1.5708, -1.2, 0.0]\npath = "joint"\nstop = false\n'
                 '[[segment]]\ngoal_q = [1.0, -1.0, 1.0, -1.5708, -1.5708, 0.5]\n'
                 'path = "joint"\n')
    out = tmp_path / "r.json"
    code = plan_main(["--robot", "ur5", "--config", str(f), "--controller", "ctc",
                      "--population", "8", "--generations", "4", "--elites", "2",
                      "--json", str(out), "--quiet"])
    assert code == 0
    doc = json.loads(out.read_text())
    segs = doc["inputs"]["timing"]["segments"]
    assert [s["path"] for s in segs] == ["joint", "joint"]
    assert sum(s["duration_s"] for s in segs) == pytest.approx(doc["result"]["t_f"], abs=1e-9)
    assert doc["result"]["arrival_time"] is not None


@pytest.mark.parametrize("law", CONTROLLERS)
def test_a_joint_move_simulates_alike_on_every_backend_and_the_plain_oracle(law):
    from dataclasses import replace

    from planner.sim.backends import available_backends
    from planner.sim.oracle import plain_rollout

    base = planner.build_plan("planar3", path="joint", controller=law).problem
    oracle = plain_rollout(base, 1.8)
    for name in available_backends():
        run = replace(base, backend=name).rollout(1.8)
        assert np.allclose(run.q, oracle.q, atol=1e-9), name
        assert np.allclose(run.tau, oracle.tau, atol=1e-6 * np.max(np.abs(oracle.tau))), name


def test_a_joint_move_through_pi_on_a_continuous_joint_plans_the_short_way():
    result = planner.plan("double_pendulum_continuous", q0=[2.9, 0.5], goal_q=[-2.9, 1.0],
                          limits={"*": {"velocity": 5.0, "effort": 1.0}}, path="joint",
                          controller="ctc", **QUICK)
    assert result.is_feasible() and result.active.margin < BINDS
    d = result.plan.problem.joint_image.path(0.0, 1)
    assert d[0] == pytest.approx(2 * np.pi - 5.8)  # through pi, not the long way round
    wrapped = np.angle(np.exp(1j * (result.rollout.q[-1] - [-2.9, 1.0])))
    assert np.max(np.abs(wrapped)) < 1e-3  # at the goal


def test_ctc_under_topp_on_a_joint_path_is_not_below_its_toppra_bound():
    from planner.baselines.bounds import toppra_bound

    result = planner.plan("planar3", path="joint", controller="ctc", timing="topp",
                          objective="reference", **QUICK)
    bound = toppra_bound(result.plan.problem)  # the same joint path, perfect tracking
    assert np.isfinite(bound)
    assert result.t_f >= bound * (1 - 1e-3)
