"""scripts/tune_gains.py: the default tasks' gains are what the documented rule gives.

The check recomputes Kp = Lambda w^2, Kd = 2 zeta Lambda w (w lowered until the 1 kHz
damping budget holds) from the robot model and compares every value with the task
file, so editing a gain of planner/tasks/ur5.toml or panda.toml without re-running the
script makes these tests fail. The task-space inertia itself is checked against forward
dynamics: a wrench applied at the end effector from rest accelerates it by Lambda^-1 f.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from .conftest import ROOT

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

SCRIPT = ROOT / "scripts" / "tune_gains.py"


def _load_script():
    spec = importlib.util.spec_from_file_location("tune_gains", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up here
    spec.loader.exec_module(module)
    return module


tg = _load_script()
FAST = ["ur5", "panda"]


@pytest.fixture(scope="module", params=FAST)
def checked(request):
    tuning, rows = tg.check_robot(request.param)
    return request.param, tuning, rows


def test_task_file_gains_are_the_recomputed_gains(checked):
    name, tuning, rows = checked
    assert len(rows) == 2 * len(tuning.components) == 12
    differing = [(r.component, r.gain, r.file, r.rounded) for r in rows if not r.agrees]
    assert not differing, f"{name}: re-run scripts/tune_gains.py --write {name}"
    # Exactly the rounded recomputed values.
    assert [r.file for r in rows] == [r.rounded for r in rows]


def test_the_tuned_gains_keep_the_damping_budget(checked):
    """The recomputed gains meet h l_max <= 0.8; a component's omega is only lowered when
    the starting omega broke the budget (panda), never otherwise (ur5)."""
    name, tuning, _ = checked
    rule = tg.Rule()
    assert tuning.worst.hl <= rule.budget
    lowered = tuning.omega < rule.omega
    assert lowered.any() == (tuning.worst_start.hl > rule.budget)
    assert lowered.any() == (name == "panda")
    # Kd/Kp = 2 zeta / omega before rounding: each component's lag time.
    np.testing.assert_allclose(tuning.kd_raw / tuning.kp_raw, 2 * rule.zeta / tuning.omega)


@pytest.mark.parametrize("name", FAST)
def test_task_inertia_matches_forward_dynamics(name):
    """With gravity off and the arm at rest, tau = J^T f gives the end effector the
    acceleration J qdd = Lambda^-1 f (pin.aba, independent of the CRBA mass matrix)."""
    plan = tg.load_plan(name)
    robot = plan.problem.robot
    rows = plan.problem.task.indices
    model = pin.Model(robot.model)
    model.gravity.linear[:] = 0.0
    data = model.createData()
    for s in (0.0, 0.5, 1.0):
        q = robot.q_from_dofs((1 - s) * plan.q0_dofs + s * plan.goal_q_dofs)
        J = robot.frame_jacobian(q)[rows]
        inverse = np.column_stack(
            [J @ pin.aba(model, data, q, np.zeros(robot.nv), J.T @ f) for f in np.eye(len(rows))]
        )
        lam = tg.task_inertia(tg.mass_matrix(robot, q), J)
        np.testing.assert_allclose(inverse @ lam, np.eye(len(rows)), atol=1e-8)


def test_an_edited_gain_is_reported(tmp_path):
    """One step to the next two-digit value, and a value within rounding of the
    recomputed one that is not the rounded value, both count as edits."""
    text = tg.task_path("ur5").read_text()
    kp = "kp = [12000.0, 10000.0, 6200.0, 500.0, 500.0, 27.0]"
    kd = "kd = [430.0, 360.0, 220.0, 17.0, 18.0, 0.96]"
    assert kp in text and kd in text
    edited = tmp_path / "ur5.toml"
    edited.write_text(
        text.replace(kp, kp.replace("12000.0", "13000.0")).replace(kd, kd.replace("0.96", "0.961"))
    )
    _, rows = tg.check_robot("ur5", path=edited)
    assert {(r.component, r.gain) for r in rows if not r.agrees} == {("x", "kp"), ("rz", "kd")}


def test_write_prints_a_controller_table_equal_to_the_task_file(capsys):
    assert tg.main(["--write", "panda"]) == 0
    snippet = capsys.readouterr().out
    written = tomllib.loads(snippet)["controller"]
    task = tomllib.loads(tg.task_path("panda").read_text())["controller"]
    assert written == task


def test_bad_robot_names_exit_2_with_one_line(capsys):
    assert tg.main(["--check", "ur6"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'ur6'" in err[0] and "ur5" in err[0]
    assert tg.main(["--check", "planar3"]) == 2
    assert "calibrate_gains.py" in capsys.readouterr().err


def test_check_as_a_script_exits_0_and_1():
    ok = subprocess.run(
        [sys.executable, str(SCRIPT), "--check", "ur5"], capture_output=True, text=True
    )
    assert ok.returncode == 0, ok.stderr
    assert "all 12 gains of 1 robot(s) agree" in ok.stdout
    # Another starting omega gives other gains: the check says so and exits 1.
    other = subprocess.run(
        [sys.executable, str(SCRIPT), "--check", "--omega", "30", "ur5"],
        capture_output=True, text=True,
    )
    assert other.returncode == 1
    assert "12 gain(s) differ" in other.stdout
