"""plan --cross-check mujoco: the planned motion re-run in MuJoCo agrees with the
planner's on planar3 (every limit's peak, the arrival), and the comparison is strict
enough to catch a real mismatch (joint damping the planner does not model)."""

from __future__ import annotations

import builtins
import json

import numpy as np
import pytest

import planner
from planner.api import build_plan
from planner.cli.plan import main as plan_main
from planner.output import crosscheck
from tests.conftest import PLANAR3

pytest.importorskip("mujoco")

QUICK = {"population": 8, "generations": 4, "elites": 2, "t_min": 1.0, "t_max": 3.0}
# Measured: largest difference 0.0004 % of a limit (Heun against MuJoCo's RK4 at 1 ms).
STRICT = 0.01  # [% of the limit]


@pytest.fixture(scope="module")
def result():
    return planner.plan(PLANAR3, order=5, **QUICK)


def test_planar3_agrees_with_mujoco(result):
    check = crosscheck.cross_check(result)
    assert not check.diverged
    assert {(r.joint, r.quantity) for r in check.rows} == {
        (j, q) for j in result.joint_names for q in ("position", "velocity", "effort")}
    for row in check.rows:
        assert abs(row.difference) < STRICT, row
        ref = next(m for m in result.margins if (m.joint, m.quantity) == (row.joint,
                                                                          row.quantity))
        assert row.planner == ref.peak
    rate = result.plan.problem.settings.rate
    assert check.arrival_mujoco == pytest.approx(check.arrival_planner, abs=1.5 / rate)
    assert check.agrees


def test_the_joint_motion_is_the_same_tick_by_tick():
    # A fixed T_f with a locked joint (rewritten as a fixed joint at its value for
    # MuJoCo): joint angles within 1e-6 rad, torques within 1e-4 of the largest.
    plan = build_plan(str(PLANAR3), lock={"joint3": 0.4}, q0=[0.5, 0.3],
                      goal_q=[1.0, 0.9], components="x,y", kp=200, kd=30)
    problem = plan.problem
    mine = problem.rollout(1.5)
    other = crosscheck.run_mujoco(problem, 1.5)
    assert other.q.shape == mine.q.shape
    np.testing.assert_allclose(other.q, mine.q, atol=1e-6, rtol=0)
    scale = np.abs(mine.tau).max()
    np.testing.assert_allclose(other.tau, mine.tau, atol=1e-4 * scale, rtol=0)


def test_a_real_mismatch_is_reported(result, monkeypatch):
    # MuJoCo with joint damping 0.05 N·m·s/rad (what a URDF <dynamics> tag would give if
    # the cross-check kept it): the peaks move by more than the agreement.
    build = crosscheck.build_arm

    def damped(robot, step):
        arm = build(robot, step)
        arm.model.dof_damping[:] = 0.05
        return arm

    monkeypatch.setattr(crosscheck, "build_arm", damped)
    check = crosscheck.cross_check(result)
    assert abs(check.worst.difference) > crosscheck.AGREEMENT
    assert not check.agrees
    assert "DIFFERS" in check.summary()


def test_cli_summary_and_json(tmp_path, capsys):
    out = tmp_path / "r.json"
    argv = ["--urdf", str(PLANAR3), "--order", "5", "--population", "8", "--generations",
            "4", "--t-min", "1", "--t-max", "3", "--cross-check", "mujoco", "--json",
            str(out), "--quiet"]
    assert plan_main(argv) == 0
    text = capsys.readouterr().out
    assert "cross-check in MuJoCo (agrees;" in text
    data = json.loads(out.read_text())["result"]["cross_check"]
    assert data["engine"] == "mujoco" and data["agrees"] is True
    assert len(data["limits"]) == 9
    assert all(abs(r["difference_percent"]) < STRICT for r in data["limits"])
    assert set(data["arrival_s"]) == {"planner", "mujoco"}


def test_without_mujoco_one_line_naming_the_extra(tmp_path, capsys, monkeypatch):
    real = builtins.__import__

    def no_mujoco(name, *args, **kwargs):
        if name == "mujoco" or name.startswith("mujoco."):
            raise ImportError(name)
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_mujoco)
    code = plan_main(["--urdf", str(PLANAR3), "--cross-check", "mujoco",
                      "--json", str(tmp_path / "r.json")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and 'pip install "cl-planner[mujoco]"' in err
    assert list(tmp_path.iterdir()) == []


def test_the_scaled_rest_is_judged_the_same_way_in_mujoco():
    scaled = planner.plan(PLANAR3, order=5, arrival_band="scaled", **QUICK)
    check = crosscheck.cross_check(scaled)
    rate = scaled.plan.problem.settings.rate
    assert check.arrival_planner is not None
    assert check.arrival_mujoco == pytest.approx(check.arrival_planner, abs=1.5 / rate)
