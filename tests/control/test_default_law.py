"""The controller chosen when nobody chose one (issue 22, item 2; planner.control.choice):
a robot without a task file gets ctc and says so (note and JSON); a task-file robot and
the paper's configuration keep jtpd; --controller, a config's law and --kp win."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from planner.api import build_plan
from planner.cli.plan import main

ROOT = Path(__file__).resolve().parents[2]
SCARA = str(ROOT / "urdf" / "examples" / "scara4.urdf")
Q0, GOAL = [0.3, 1.2, -0.05, 0.0], [1.2, 0.6, -0.15, 1.0]


def test_a_urdf_without_task_file_gets_ctc_and_a_note_saying_why():
    plan = build_plan(SCARA, q0=Q0, goal_q=GOAL)
    assert plan.problem.controller_law == "ctc" and plan.spec["controller.law"] == "ctc"
    assert plan.law_choice.startswith("no task file: computed torque")
    (note,) = [n for n in plan.notes if n.startswith("controller ctc chosen: no task file")]
    assert "to choose another" in note
    assert plan.rebuild(plan.spec).problem.controller_law == "ctc"  # workers keep it


@pytest.mark.parametrize("robot", ["planar3", "ur5", "panda", str(ROOT / "urdf" / "planar3.urdf")])
def test_a_task_file_robot_keeps_jtpd_without_a_note(robot):
    plan = build_plan(robot)
    assert plan.problem.controller_law == "jtpd"
    assert "task" in plan.law_choice and "J^T-PD" in plan.law_choice
    assert not any(n.startswith("controller ") and "chosen" in n for n in plan.notes)


def test_the_papers_configuration_keeps_jtpd():
    plan = build_plan(str(ROOT / "urdf" / "planar3.urdf"),
                      config=str(ROOT / "configs" / "planar3-paper.toml"))
    assert plan.problem.controller_law == "jtpd"


@pytest.mark.parametrize("law", ["jtpd", "osc", "jpd"])
def test_an_explicit_controller_wins(law):
    plan = build_plan(SCARA, q0=Q0, goal_q=GOAL, controller=law)
    assert plan.problem.controller_law == law and plan.law_choice is None
    assert not any("chosen" in n for n in plan.notes)


def test_a_configuration_file_law_wins(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[controller]\nlaw = "jpd"\n')
    plan = build_plan(SCARA, q0=Q0, goal_q=GOAL, config=str(cfg))
    assert plan.problem.controller_law == "jpd" and plan.law_choice is None


def test_given_jtpd_gains_keep_jtpd():
    plan = build_plan(SCARA, q0=Q0, goal_q=GOAL, kp=[300.0], kd=[40.0])
    assert plan.problem.controller_law == "jtpd" and "J^T-PD gains" in plan.law_choice


def test_a_joint_move_gets_ctc_on_its_own_path_without_a_posture():
    arm5 = str(ROOT / "urdf" / "examples" / "arm5.urdf")  # 5 DOF, x, y, z: 2 joints free
    q0, goal = [0.0] * 5, [1.0, 0.5, -0.5, 0.3, 0.2]
    line = build_plan(arm5, q0=q0, goal_q=goal)
    assert line.problem.posture is not None  # the line's path resolves toward goal_q
    plan = build_plan(arm5, q0=q0, goal_q=goal, path="joint")
    assert plan.problem.controller_law == "ctc" and plan.problem.posture is None
    assert "straight joint-space path" in plan.law_choice and "no IK" in plan.law_choice
    assert "IK joint path of the line" not in plan.law_choice


def test_a_moving_boundary_gets_osc():
    plan = build_plan(SCARA, q0=Q0, goal_q=GOAL, vf=[0.1, 0.0, 0.0, 0.0])
    assert plan.problem.controller_law == "osc" and "rest to rest" in plan.law_choice


def test_the_json_records_the_choice(tmp_path, capsys):
    out = tmp_path / "r.json"
    code = main(["--urdf", SCARA, "--q0", *map(str, Q0), "--goal-q", *map(str, GOAL),
                 "--generations", "2", "--population", "4", "--elites", "1", "--json", str(out)])
    text = capsys.readouterr()
    assert code in (0, 3), text.err
    controller = json.loads(out.read_text())["inputs"]["controller"]
    assert controller["name"] == "ctc" and controller["chosen"].startswith("no task file")
    assert "controller ctc chosen" in text.out + text.err


def test_a_urdf_named_like_a_task_file_robot_is_not_that_robot(tmp_path):
    """pybullet's panda.urdf is named "panda" inside, but planner/tasks/panda.toml is for
    example-robot-data's file: the rule looks at the task file merged, not the name."""
    urdf = tmp_path / "p.urdf"
    urdf.write_text(Path(SCARA).read_text().replace('<robot name="scara4"', '<robot name="panda"'))
    plan = build_plan(str(urdf), q0=Q0, goal_q=GOAL)
    assert plan.problem.robot.name == "panda" and plan.problem.controller_law == "ctc"


def test_a_best_t_f_at_the_default_lower_end_is_searched_again_lower():
    """Limits far above the dynamics' needs leave every limit free at 0.2 s: the default
    interval is searched again below it, with a note; a --t-min given is kept. (Limits
    free even at the floor of the lowering are exit 2: tests/test_placeholder_limits.py.)"""
    import planner

    loose = {"*": {"velocity": 20.0, "effort": 1e5}}
    quick = {"population": 6, "generations": 3, "elites": 1}
    result = planner.plan(SCARA, q0=Q0, goal_q=GOAL, limits=loose, **quick)
    assert result.plan.search.t_min < 0.2 and result.t_f < 0.2
    assert any(n.startswith("T_f was at the lower end of the default search interval")
               for n in result.plan.notes)
    kept = planner.plan(SCARA, q0=Q0, goal_q=GOAL, limits=loose, t_min=0.3, **quick)
    assert kept.plan.search.t_min == 0.3


@pytest.mark.parametrize("law", ["jtpd", "ctc", "jtc"])
def test_the_task_file_gains_note_only_where_those_gains_are_used(law):
    plan = build_plan("ur5", goal_q=[0.8, -1.0, 1.0, -1.5, -1.57, 0.3], controller=law)
    noted = any("task-file gains" in n for n in plan.notes)
    assert noted == (law == "jtpd") and plan.task_file_gains == (law == "jtpd")
