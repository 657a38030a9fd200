"""planner.control.gains, scripts/tune_gains.py: the default tasks' gains are what the rule gives.

The check recomputes Kp = Lambda w^2, Kd = 2 zeta Lambda w (w lowered until the 1 kHz
damping budget holds) from the robot model and compares every value with the task
file, so editing a gain of planner/tasks/ur5.toml or panda.toml without re-running the
script makes these tests fail. The task-space inertia is checked against forward
dynamics (a wrench applied at the end effector from rest accelerates it by Lambda^-1 f),
and the budget figure against one explicit velocity step of the damped arm.
"""

from __future__ import annotations

import os
import runpy
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from planner import build_plan
from planner.control.gains import (
    DEFAULT_RULE,
    GainRule,
    auto_gains,
    check_gains,
    damping_mode,
    mass_matrix,
    task_inertia,
)
from planner.core.exceptions import ConfigError
from planner.search.plan import Plan
from planner.spec import config as spec_config
from tests.conftest import ROOT

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

SCRIPT = ROOT / "scripts" / "tune_gains.py"
FAST = ["ur5", "panda"]


def _tune(plan: Plan, rule: GainRule = DEFAULT_RULE):
    p = plan.problem
    return auto_gains(p.robot, p.task, plan.q0_dofs, plan.goal_q_dofs, p.settings.rate,
                      p.gains.null_damping, rule)


def _script_main():
    """The script's main(), run as a file (scripts/ is not a package)."""
    return runpy.run_path(str(SCRIPT))["main"]


@pytest.fixture(scope="module", params=FAST)
def checked(request):
    plan = build_plan(request.param)
    tuning = _tune(plan)
    return request.param, tuning, check_gains(tuning, plan.problem.gains.kp,
                                              plan.problem.gains.kd)


def test_task_file_gains_are_the_recomputed_gains(checked):
    name, tuning, rows = checked
    assert len(rows) == 2 * len(tuning.components) == 12
    differing = [(r.component, r.gain, r.given, r.rounded) for r in rows if not r.agrees]
    assert not differing, f"{name}: re-run scripts/tune_gains.py --write {name}"
    # Exactly the rounded recomputed values.
    assert [r.given for r in rows] == [r.rounded for r in rows]


def test_the_tuned_gains_keep_the_damping_budget(checked):
    """The recomputed gains meet h l_max <= 0.8; a component's omega is only lowered when
    the starting omega broke the budget (panda), never otherwise (ur5)."""
    name, tuning, _ = checked
    rule = DEFAULT_RULE
    assert tuning.hl_max <= rule.budget
    lowered = tuning.omega < rule.omega
    assert lowered.any() == (tuning.worst_start.hl > rule.budget)
    assert lowered.any() == (name == "panda")
    # Kd/Kp = 2 zeta / omega before rounding: each component's lag time.
    np.testing.assert_allclose(tuning.kd_raw / tuning.kp_raw, 2 * tuning.zeta / tuning.omega)
    summary = tuning.to_dict()
    assert summary["kp"] == tuning.kp.tolist() and summary["hl_max"] == tuning.hl_max
    assert ("null_space" in summary) == (name == "panda")


@pytest.mark.parametrize("name", FAST)
def test_task_inertia_matches_forward_dynamics(name):
    """With gravity off and the arm at rest, tau = J^T f gives the end effector the
    acceleration J qdd = Lambda^-1 f (pin.aba, independent of the CRBA mass matrix)."""
    plan = build_plan(name)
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
        lam = task_inertia(mass_matrix(robot, q), J)
        np.testing.assert_allclose(inverse @ lam, np.eye(len(rows)), atol=1e-8)


def test_the_budget_figure_is_the_decay_of_one_explicit_damped_step():
    """Panda's fastest mode with the task file's Kd and null damping: starting on its
    eigenvector v, one tick of h with the damping torque -(J^T Kd J + d N) v held and the
    velocity updated explicitly by forward dynamics (pin.aba, gravity off) leaves
    (1 - h l) v, the figure the rule budgets."""
    plan = build_plan("panda")
    p = plan.problem
    robot, h = p.robot, 1.0 / p.settings.rate
    mode = damping_mode(robot, p.task, plan.q0_dofs, plan.goal_q_dofs, p.settings.rate,
                        p.gains.kd, p.gains.null_damping)
    assert mode.hl == _tune(plan).hl_max
    q = robot.q_from_dofs((1 - mode.s) * plan.q0_dofs + mode.s * plan.goal_q_dofs)
    J = robot.frame_jacobian(q)[p.task.indices]
    D = J.T @ np.diag(p.gains.kd) @ J + p.gains.null_damping * (
        np.eye(robot.nv) - np.linalg.pinv(J) @ J)
    model = pin.Model(robot.model)
    model.gravity.linear[:] = 0.0
    data = model.createData()
    values, vectors = np.linalg.eig(np.linalg.solve(mass_matrix(robot, q), D))
    v = 1e-6 * vectors[:, np.argmax(values.real)].real  # small: Coriolis terms vanish
    v1 = v + h * pin.aba(model, data, q, v, -D @ v)
    np.testing.assert_allclose(v1, (1 - mode.hl) * v, rtol=1e-6, atol=1e-16)


def test_an_edited_gain_is_reported(tmp_path):
    """One step to the next two-digit value, and a value within rounding of the
    recomputed one that is not the rounded value, both count as edits."""
    text = spec_config.task_file("ur5").read_text()
    kp = "kp = [12000.0, 10000.0, 6200.0, 500.0, 500.0, 27.0]"
    kd = "kd = [430.0, 360.0, 220.0, 17.0, 18.0, 0.96]"
    assert kp in text and kd in text
    edited = tmp_path / "ur5.toml"
    edited.write_text(
        text.replace(kp, kp.replace("12000.0", "13000.0")).replace(kd, kd.replace("0.96", "0.961"))
    )
    plan = build_plan("ur5", config=edited)
    rows = check_gains(_tune(plan), plan.problem.gains.kp, plan.problem.gains.kd)
    assert {(r.component, r.gain) for r in rows if not r.agrees} == {("x", "kp"), ("rz", "kd")}


def test_bad_inputs_raise_config_errors(planar3):
    from planner.model.task_space import TaskSpace

    task = TaskSpace.create(["x", "y", "rz"], np.eye(3))
    with pytest.raises(ConfigError, match="budget"):
        GainRule(budget=0.0)
    with pytest.raises(ConfigError, match="3 finite joint values"):
        auto_gains(planar3, task, [0.1, 0.2], [0.3, 0.2, 0.1], 1000.0, 0.0)
    # Stretched out straight, the planar arm cannot move its tip radially.
    with pytest.raises(ConfigError, match="singular"):
        auto_gains(planar3, task, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 1000.0, 0.0)
    with pytest.raises(ConfigError, match="after 0 reductions"):
        auto_gains(planar3, task, [0.5, 0.5, 0.5], [0.6, 0.4, 0.5], 1000.0, 0.0,
                   GainRule(omega=1e4, max_steps=0))


def test_write_prints_a_controller_table_equal_to_the_task_file(capsys):
    assert _script_main()(["--write", "panda"]) == 0
    snippet = capsys.readouterr().out
    written = tomllib.loads(snippet)["controller"]
    task = tomllib.loads(spec_config.task_file("panda").read_text())["controller"]
    assert written == task


def test_bad_robot_names_and_rules_exit_2_with_one_line(capsys):
    main = _script_main()
    assert main(["--check", "ur6"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'ur6'" in err[0] and "ur5" in err[0]
    assert main(["--check", "planar3"]) == 2
    assert "calibrate_gains.py" in capsys.readouterr().err
    assert main(["--check", "--zeta", "nan", "ur5"]) == 2
    assert "zeta = nan" in capsys.readouterr().err


def test_check_as_a_script_exits_0_and_1():
    env = {**os.environ, "PYTHONPATH": str(ROOT)}  # this checkout's planner
    ok = subprocess.run(
        [sys.executable, str(SCRIPT), "--check", "ur5"], capture_output=True, text=True, env=env
    )
    assert ok.returncode == 0, ok.stderr
    assert "all 12 gains of 1 robot(s) agree" in ok.stdout
    # Another starting omega gives other gains: the check says so and exits 1.
    other = subprocess.run(
        [sys.executable, str(SCRIPT), "--check", "--omega", "30", "ur5"],
        capture_output=True, text=True, env=env,
    )
    assert other.returncode == 1
    assert "12 gain(s) differ" in other.stdout
