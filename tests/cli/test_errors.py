"""Bad input gives exit code 2 and one clear line on stderr; no feasible T_f gives 3.

Every case of docs/errors.md is run through ``main([...])`` in-process and checked for
its exit code, the single stderr line and the facts that line must name (joint, frame,
valid choices, how to fix it). A few run the real console script to check that no
traceback reaches the user unless ``--debug`` is given.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from planner import build as config
from planner.cli.plan import main
from planner.core.exceptions import (
    EXIT_BAD_INPUT,
    EXIT_INFEASIBLE,
    FloatingBaseError,
    MissingLimit,
    NoFeasiblePlan,
    UnstableGains,
)
from planner.evaluation.evaluator import Evaluator
from planner.model.robot import RobotModel
from planner.run import solve
from planner.search.plan import check_stable
from tests.conftest import PLANAR3, planar3_spec

URDF = ["--urdf", str(PLANAR3)]
# A GA so small that a case which wrongly got past validation still ends fast.
TINY = ["--population", "2", "--generations", "1", "--elites", "0", "--quiet"]


def fails(capsys, *argv: str, code: int = EXIT_BAD_INPUT) -> str:
    """Run ``plan argv``; check the exit code, that stdout is empty (no work was reported)
    and that stderr is one line; return that line."""
    got = main([*TINY, *argv])
    out, err = capsys.readouterr()
    assert got == code, err
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    prefix = "plan: " if code == EXIT_INFEASIBLE else "plan: error: "
    assert lines[0].startswith(prefix)
    return lines[0]


def planar3_variant(tmp_path: Path, old: str, new: str, name: str = "variant.urdf") -> Path:
    """planar3.urdf with one piece of text replaced (the robot keeps its default task)."""
    text = PLANAR3.read_text()
    assert old in text
    path = tmp_path / name
    path.write_text(text.replace(old, new, 1))
    return path


JOINT1_LIMIT = '<limit lower="-0.3" upper="4.0" velocity="10" effort="25"/>'


# ------------------------------------------------------------------ the URDF file


def test_missing_urdf_path(capsys, tmp_path):
    path = tmp_path / "nowhere" / "arm.urdf"
    line = fails(capsys, "--urdf", str(path))
    assert str(path) in line and "no such file" in line


def test_urdf_path_is_a_folder(capsys, tmp_path):
    line = fails(capsys, "--urdf", str(tmp_path))
    assert "folder, not a URDF file" in line


def test_urdf_path_is_a_device(capsys):
    """Not read at all: reading /dev/zero as text would never end."""
    assert "not a regular file" in fails(capsys, "--urdf", "/dev/zero")


@pytest.mark.parametrize(
    "content, expected",
    [
        ("this is not XML <<", "not well-formed XML"),
        ("<robot name='r'><link name='a'></robot>", "not well-formed XML"),
        (b"\xff\xfe\x00<\x00r", "cannot read it as UTF-8"),
    ],
)
def test_file_that_is_not_xml(capsys, tmp_path, content, expected):
    path = tmp_path / "broken.urdf"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    line = fails(capsys, "--urdf", str(path))
    assert f"cannot load URDF '{path}'" in line and expected in line


@pytest.mark.parametrize(
    "content, expected",
    [
        ("<html><body/></html>", "the root element is <html>, a URDF needs <robot>"),
        ("<robot name='empty'/>", "no <link> elements"),
        (
            "<robot name='r'><link name='a'/><link name='b'/></robot>",
            "expected one root link",
        ),
        (
            "<robot name='r'><link name='a'/><link name='b'/><joint name='j' type='hinge'>"
            "<parent link='a'/><child link='b'/></joint></robot>",
            "joint 'j' has unknown type 'hinge'",
        ),
    ],
)
def test_xml_that_is_not_a_urdf(capsys, tmp_path, content, expected):
    path = tmp_path / "other.xml"
    path.write_text(content)
    line = fails(capsys, "--urdf", str(path))
    assert expected in line


def test_revolute_joint_without_limit_tag(capsys, urdf_factory):
    path = urdf_factory([{"limit": None}, {}])
    line = fails(capsys, "--urdf", str(path), "--q0", "0", "0", "--goal-q", "0.1", "0.1")
    assert "joint 'j1'" in line
    assert "lower, upper, velocity and effort limits are missing" in line
    for quantity in ("lower", "upper", "velocity", "effort"):
        assert f"--limit j1.{quantity}=VALUE" in line


def test_limit_tag_without_lower_and_upper_asks_only_for_those(urdf_factory):
    path = urdf_factory([{"limit": None}])
    with pytest.raises(MissingLimit) as exc:
        RobotModel.from_urdf(path, limit_overrides={"j1": {"effort": 3, "velocity": 2}})
    assert exc.value.quantities == ["lower", "upper"]
    assert "velocity" not in str(exc.value)


@pytest.mark.parametrize(
    "limit, quantity, shown",
    [
        ({"lower": -1, "upper": 1, "velocity": 0, "effort": 5}, "velocity", "is 0"),
        ({"lower": -1, "upper": 1, "velocity": 2, "effort": 0}, "effort", "is 0"),
        ({"lower": -1, "upper": 1, "velocity": -2, "effort": 5}, "velocity", "is -2"),
        ({"lower": -1, "upper": 1, "velocity": 2}, "effort", "is missing"),
        ({"lower": -1, "upper": 1, "effort": 5}, "velocity", "is missing"),
    ],
)
def test_zero_or_absent_velocity_or_effort_limit(capsys, urdf_factory, limit, quantity, shown):
    path = urdf_factory([{"limit": limit}])
    line = fails(capsys, "--urdf", str(path), "--q0", "0", "--goal-q", "0.1")
    assert f"joint 'j1': {quantity} limit {shown}" in line
    assert f"--limit j1.{quantity}=VALUE" in line


def test_continuous_joint_without_limit_tag(capsys, urdf_factory):
    path = urdf_factory([{"type": "continuous", "limit": None}])
    line = fails(capsys, "--urdf", str(path), "--q0", "0", "--goal-q", "0.1")
    assert "joint 'j1': velocity and effort limits are missing" in line


def test_the_suggested_limit_override_fixes_a_missing_limit(urdf_factory):
    """The fix the message names works: --limit supplies what the URDF lacks."""
    path = urdf_factory([{"limit": {"lower": -1, "upper": 1, "velocity": 2}},
                         {"type": "continuous", "limit": None}])
    robot = RobotModel.from_urdf(
        path, limit_overrides={"j1": {"effort": 4}, "j2": {"velocity": 3, "effort": 6}}
    )
    np.testing.assert_allclose(robot.limits.effort, [4, 6])
    np.testing.assert_allclose(robot.limits.velocity, [2, 3])


@pytest.mark.parametrize("kind", ["floating", "planar"])
def test_floating_base_urdf(capsys, urdf_factory, kind):
    path = urdf_factory([{"type": kind, "limit": None}, {}, {}])
    line = fails(capsys, "--urdf", str(path), "--q0", "0", "0", "--goal-q", "0", "0")
    assert f"joint 'j1' is a {kind} joint" in line
    assert "fixed-base" in line and "'fixed'" in line


def test_humanoid_by_name_lists_fixed_base_robots(capsys):
    line = fails(capsys, "--robot", "talos")
    assert "robot 'talos' has a floating (free-flyer) base" in line
    valid = line.split("choose a fixed-base robot: ", 1)[1].split(", ")
    assert {"planar3", "talos_arm", "ur5", "panda"} <= set(valid)
    assert "talos" not in valid and "anymal" not in valid


def test_every_listed_fixed_base_robot_is_accepted():
    from planner.model.registry import resolve_robot

    with pytest.raises(FloatingBaseError) as exc:
        resolve_robot("talos")
    for name in exc.value.valid:
        assert resolve_robot(name).name == name


def test_missing_mesh_does_not_stop_the_planner(capsys, tmp_path):
    """Meshes matter only for the HTML page: the plan is computed and nothing warns."""
    path = planar3_variant(
        tmp_path,
        '<geometry><box size="0.2 0.2 0.1"/></geometry>',
        '<geometry><mesh filename="package://no_such_package/meshes/base.stl"/></geometry>',
    )
    code = main(["--urdf", str(path), "--population", "4", "--generations", "1", "--elites", "1",
                 "--t-min", "2.5", "--t-max", "3", "--quiet"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "T_f = " in out
    assert "mesh" not in err and "warning" not in err


# ------------------------------------------------------------------ names


def test_unknown_frame_lists_frames(capsys):
    line = fails(capsys, *URDF, "--frame", "tool")
    assert "unknown frame 'tool'" in line
    valid = line.split("valid choices: ", 1)[1].split(", ")
    assert {"tip", "link3", "base_link"} <= set(valid)


def test_unknown_base_frame_lists_frames(capsys):
    line = fails(capsys, *URDF, "--base-frame", "table")
    assert "unknown base frame 'table'" in line and "world" in line


def test_unknown_robot_lists_robots(capsys):
    line = fails(capsys, "--robot", "ur6")
    assert "unknown robot 'ur6'; did you mean 'ur5'" in line
    valid = line.split("valid choices: ", 1)[1].split(", ")
    assert {"planar3", "ur5", "panda", "talos_arm"} <= set(valid)


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["--components", "x,y,yaw"], "unknown task component 'yaw'; valid choices: x, y, z"),
        (["--lock", "elbow=0"], "unknown joint to lock 'elbow'; valid choices: joint1"),
        (["--limit", "joint1.torque=3"], "unknown limit quantity 'torque'; valid choices: lower"),
        (["--limit", "elbow.effort=3"], "unknown joint in a limit override 'elbow'"),
    ],
)
def test_other_unknown_names_list_valid_choices(capsys, argv, expected):
    assert expected in fails(capsys, *URDF, *argv)


# ------------------------------------------------------------------ task


@pytest.mark.parametrize("option", ["--goal", "--start-pose"])
def test_pose_outside_the_workspace(capsys, option):
    line = fails(capsys, *URDF, option, "4", "0", "0")
    which = "goal" if option == "--goal" else "start"
    assert f"the {which} pose of frame 'tip' is unreachable" in line
    assert "move the pose into the workspace" in line


@pytest.mark.parametrize("option", ["--q0", "--goal-q"])
@pytest.mark.parametrize("values", [["0.1", "0.2"], ["0.1", "0.2", "0.3", "0.4"]])
def test_joint_values_of_the_wrong_length(capsys, option, values):
    line = fails(capsys, *URDF, option, *values)
    key = option.lstrip("-").replace("-", "_")
    assert f"{key} needs 3 values (joint1, joint2, joint3), got {len(values)}" in line


@pytest.mark.parametrize(
    "q0, joint, value",
    [(["5", "0", "0"], "joint1", "5"), (["1", "0", "-2.8"], "joint3", "-2.8")],
)
def test_start_outside_the_joint_limits(capsys, q0, joint, value):
    line = fails(capsys, *URDF, "--q0", *q0)
    assert f"start configuration: joint '{joint}' = {value} is outside its limits" in line


def test_goal_configuration_outside_the_joint_limits(capsys):
    line = fails(capsys, *URDF, "--goal-q", "0", "3.5", "0")
    assert "goal configuration: joint 'joint2' = 3.5 is outside its limits [-3, 3]" in line


def test_goal_of_the_wrong_length_names_the_components(capsys):
    line = fails(capsys, *URDF, "--goal", "1", "1")
    assert "needs 3 values (x, y, rz), got 2; give --goal with 3 values" in line


def test_fewer_components_than_the_task_files_goal_say_how_to_match(capsys):
    line = fails(capsys, "--robot", "planar3", "--components", "x,y", *TINY)
    assert "the goal needs 2 values (x, y), got 3" in line
    assert "give --goal with 2 values, or --components to match" in line


@pytest.mark.parametrize("order", ["0", "2", "4", "7"])
def test_unsupported_order(capsys, order):
    line = fails(capsys, *URDF, "--order", order)
    assert f"unsupported order {order}; choose 3 (cubic) or 5 (quintic)" in line


def test_non_integer_order(capsys):
    assert "argument --order: invalid int value: 'five'" in fails(capsys, *URDF, "--order", "five")


# ------------------------------------------------------------------ timing law and controller


@pytest.mark.parametrize("flag, value, valid", [("--timing", "spline", "'poly', 'topp'"),
                                                ("--controller", "pid", "'jtpd', 'osc'")])
def test_unknown_timing_or_controller(capsys, flag, value, valid):
    line = fails(capsys, *URDF, flag, value)
    assert f"argument {flag}: invalid choice: '{value}'" in line and valid in line


@pytest.mark.parametrize("flag", ["--v0", "--vf", "--a0", "--af"])
def test_topp_timing_is_rest_to_rest(capsys, flag):
    line = fails(capsys, *URDF, "--timing", "topp", flag, "0.1", "0", "0")
    assert line == f"plan: error: --timing topp is rest to rest; drop {flag} or use --timing poly"


def test_topp_timing_on_a_path_toppra_cannot_time(capsys, monkeypatch):
    from planner.reference import topp

    def refuse(*args, **kwargs):
        raise topp.PathError(topp.NO_TIMING)

    monkeypatch.setattr(topp, "toppra_speeds", refuse)
    line = fails(capsys, *URDF, "--timing", "topp")
    assert line == ("plan: error: --timing topp needs the TOPP-RA timing of the path: TOPP-RA "
                    "found no admissible timing of the path under the torque and velocity limits")


@pytest.mark.parametrize("argv, message", [
    (["--omega", "-3"], "omega = [-3.0, -3.0, -3.0] must be positive numbers [rad/s]"),
    (["--omega", "nan"], "omega = [nan] must be finite numbers"),
    (["--omega", "1", "2"], "omega needs 1 or 3 values (x, y, rz)"),
    (["--zeta", "0"], "zeta = 0.0 must be a positive number"),
    (["--gains", "manual"], "--controller osc with --gains manual needs --omega"),
])
def test_osc_gain_errors(capsys, argv, message):
    assert fails(capsys, *URDF, "--controller", "osc", *argv) == f"plan: error: {message}"


def test_negative_stall_window(capsys):
    line = fails(capsys, *URDF, "--stall-generations", "-1")
    assert line == ("plan: error: --stall-generations = -1 must be 0 (automatic) or a number "
                    "of generations")


# ------------------------------------------------------------------ search interval


@pytest.mark.parametrize(
    "t_min, t_max, expected",
    [
        ("3", "1", "search interval [3, 1] s is empty or inverted; give --t-min below --t-max"),
        ("2", "2", "search interval [2, 2] s is empty or inverted"),
        ("-1", "3", "t-min = -1.0 s must be a positive number"),
        ("1", "-3", "t-max = -3.0 s must be a positive number"),
        ("0", "3", "t-min = 0.0 s must be a positive number"),
        ("1", "0", "t-max = 0.0 s must be a positive number"),
        ("nan", "3", "t-min = nan s must be a positive number"),
        ("1", "nan", "t-max = nan s must be a positive number"),
        ("1", "inf", "t-max = inf s must be a positive number"),
    ],
)
def test_bad_search_interval(capsys, t_min, t_max, expected):
    assert expected in fails(capsys, *URDF, "--t-min", t_min, "--t-max", t_max)


def test_non_numeric_search_bound(capsys):
    assert "argument --t-max: invalid float value: 'soon'" in fails(
        capsys, *URDF, "--t-max", "soon")


# ------------------------------------------------------------------ gains and numbers


@pytest.mark.parametrize("option, name", [("--kp", "Kp"), ("--kd", "Kd")])
@pytest.mark.parametrize("value", ["-5", "0", "nan", "inf"])
def test_non_positive_or_nan_gains(capsys, option, name, value):
    line = fails(capsys, *URDF, option, value)
    assert f"{name} = [" in line and "must be positive, finite numbers" in line


def test_one_bad_gain_among_several(capsys):
    line = fails(capsys, *URDF, "--kp", "200", "-1", "200")
    assert "Kp = [200.0, -1.0, 200.0] must be positive" in line


@pytest.mark.parametrize("value", ["abc", "1,x", "2e"])
def test_non_numeric_gains(capsys, value):
    assert "--kd: '" in fails(capsys, *URDF, "--kd", value)


def test_gains_of_the_wrong_length_name_the_components(capsys):
    line = fails(capsys, *URDF, "--kp", "1", "2")
    assert "Kp needs 1 or 3 values (x, y, rz), got 2" in line


def test_non_numeric_gain_in_a_config_file(capsys, tmp_path):
    path = tmp_path / "gains.toml"
    path.write_text('[controller]\nkp = "stiff"\n')
    line = fails(capsys, *URDF, "--config", str(path))
    assert "[controller] kp = 'stiff': expected a number or a list of numbers" in line


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["--rate", "0"], "controller rate 0.0 Hz must be positive"),
        (["--rate", "nan"], "controller rate nan Hz must be positive"),
        (["--rate", "fast"], "argument --rate: invalid float value: 'fast'"),
        (["--null-damping", "-1"], "null-space damping = -1.0 must be >= 0"),
        (["--settle", "-1"], "settle time -1.0 s must be >= 0"),
        (["--settle", "nan"], "settle time nan s must be >= 0"),
        (["--null-damping", "nan"], "null-space damping = nan must be >= 0"),
        (["--pos-tol", "nan"], "arrival tolerance position = nan must be positive"),
        (["--tolerance", "nan"], "tolerance nan must be positive"),
        (["--pos-tol", "0"], "arrival tolerance position = 0.0 must be positive"),
        (["--population", "1"], "population 1 must be at least 2"),
        (["--population", "many"], "argument --population: invalid int value: 'many'"),
        (["--limit", "joint1.effort=strong"], "'strong' is not a number"),
        (["--limit", "joint1.effort=-2"], "joint1.effort = -2.0 must be a positive number"),
        (["--lock", "joint1"], "expected JOINT=VALUE"),
        (["--workers", "0"], "--workers 0: give a positive number of processes"),
        (["--workers", "two"], "argument --workers: invalid int value: 'two'"),
    ],
)
def test_other_bad_numbers(capsys, argv, expected):
    assert expected in fails(capsys, *URDF, *argv)


def test_config_file_missing_or_a_folder(capsys, tmp_path):
    line = fails(capsys, *URDF, "--config", str(tmp_path / "plan.toml"))
    assert f"configuration file '{tmp_path / 'plan.toml'}' does not exist" in line
    line = fails(capsys, *URDF, "--config", str(tmp_path))
    assert f"configuration file '{tmp_path}' is not a regular file" in line


def test_config_file_errors_name_the_valid_keys(capsys, tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[controller]\nkpp = 1\n")
    line = fails(capsys, *URDF, "--config", str(path))
    assert "unknown key in [controller]" in line and "'kpp'" in line and "kp, kd" in line


# ------------------------------------------------------------------ output paths


@pytest.mark.parametrize("option", ["--json", "--html"])
def test_output_in_a_missing_folder(capsys, tmp_path, option):
    target = tmp_path / "missing" / "out.file"
    line = fails(capsys, *URDF, option, str(target))
    assert f"{option} folder '{target.parent}' does not exist; create it first" in line


def test_output_folder_that_is_a_file(capsys, tmp_path):
    blocker = tmp_path / "results"
    blocker.write_text("a file, not a folder")
    line = fails(capsys, *URDF, "--json", str(blocker / "out.json"))
    assert f"--json folder '{blocker}' is a file, not a folder" in line
    line = fails(capsys, *URDF, "--json", str(blocker / "deeper" / "out.json"))
    assert f"'{blocker}' is a file, not a folder" in line


def test_output_path_that_is_a_folder(capsys, tmp_path):
    assert "is a folder; give a file name" in fails(capsys, *URDF, "--json", str(tmp_path))


def test_output_in_a_folder_nobody_can_write(capsys):
    """Tests run as root, for whom permission bits do not stop writing; /proc refuses new
    files even to root, so it stands in for a read-only folder. The check must probe by
    writing, and must do so before the GA (stdout stays empty)."""
    line = fails(capsys, *URDF, "--json", "/proc/out.json")
    assert "--json folder '/proc' is not writable" in line


def test_plots_folder_that_is_a_file(capsys, tmp_path):
    blocker = tmp_path / "figs"
    blocker.write_text("")
    assert "is a regular file, not a folder" in fails(capsys, *URDF, "--plots", str(blocker))


def test_plots_folder_under_proc(capsys):
    assert "is not writable" in fails(capsys, *URDF, "--plots", "/proc/figures")


# ------------------------------------------------------------------ gains too high


@pytest.mark.parametrize("argv", [["--kp", "1e7"], ["--kd", "3000"]])
def test_gains_that_diverge_at_the_controller_rate(capsys, argv):
    line = fails(capsys, *URDF, *argv)
    assert "the closed loop diverges" in line and "1000 Hz controller rate" in line
    assert "lower --kp/--kd or raise --rate" in line


XARM7_ELSEWHERE = ["--robot", "xarm7", "--q0", "0", "-0.5", "0", "0.8", "0", "1.3", "0",
                   "--goal-q", "0.8", "-0.2", "0.3", "1.2", "0.2", "1.0", "0.5"]


def test_task_file_gains_that_diverge_elsewhere_point_to_automatic_gains(capsys):
    """xarm7's task-file gains are chosen for its own start and goal; from another start
    they diverge, and the message says how to tune them for this task."""
    line = fails(capsys, *XARM7_ELSEWHERE)
    assert "the closed loop diverges" in line
    assert ("they are the robot's task-file gains, chosen for its own start and goal: give "
            "--gains auto to tune them for this task, or lower --kp/--kd or raise --rate") in line


def test_explicit_automatic_gains_replace_the_task_file_gains():
    from planner.api import build_plan

    task = build_plan("xarm7")
    assert task.tuning is None and task.task_file_gains
    kw = dict(q0=[0, -0.5, 0, 0.8, 0, 1.3, 0], goal_q=[0.8, -0.2, 0.3, 1.2, 0.2, 1.0, 0.5])
    kept = build_plan("xarm7", **kw)
    assert kept.tuning is None and kept.task_file_gains
    assert any("task-file gains, chosen for its own start and goal" in n for n in kept.notes)
    assert not any("task-file gains" in n for n in task.notes)
    np.testing.assert_array_equal(kept.problem.gains.kp, task.problem.gains.kp)
    tuned = build_plan("xarm7", gains="auto", **kw)
    assert tuned.tuning is not None and not tuned.task_file_gains
    assert not np.array_equal(tuned.problem.gains.kp, task.problem.gains.kp)
    assert "gains tuned for this task" in tuned.notes[0]
    check_stable(tuned)  # no longer diverges
    mine = build_plan("xarm7", gains="auto", kp=[100.0], kd=[10.0], **kw)  # given gains win
    assert mine.tuning is None and mine.problem.gains.kp.tolist() == [100.0] * 6


def _stability_spec(kp: float, rate: float) -> dict:
    return planar3_spec(**{"controller.kp": kp, "controller.rate": rate,
                           "search.t_min": 1.0, "search.t_max": 1.5, "simulation.settle": 0.5})


def test_raising_the_rate_cures_the_divergence():
    """The advice in the message is right: Kp = 1e6 diverges at 1 kHz, not at 24 kHz.
    (On the converged plant it still diverges at 16 kHz, with Heun and RK4 alike; the
    one-step semi-implicit Euler of earlier versions was stable from 4 kHz, a numerical
    artefact of its staggered position update.)"""
    with pytest.raises(UnstableGains) as exc:
        check_stable(config.build(_stability_spec(1e6, 1000.0)))
    assert exc.value.rate == 1000.0 and exc.value.kp == 1e6
    assert 0 < exc.value.time < 0.1
    check_stable(config.build(_stability_spec(1e6, 24000.0)))


def test_divergence_is_caught_before_the_ga():
    calls = []

    class Refusing(Evaluator):
        def __call__(self, durations):
            calls.append(list(durations))
            raise AssertionError("the GA must not start")

    plan = config.build(_stability_spec(1e7, 1000.0))
    with pytest.raises(UnstableGains):
        solve(plan, evaluator=Refusing(plan.problem))
    assert calls == []


# ------------------------------------------------------------------ no feasible T_f


def test_search_interval_without_a_feasible_time(capsys):
    """Exit 3 names the closest individual, the constraint it broke and the fix."""
    line = fails(capsys, *URDF, "--t-min", "0.2", "--t-max", "0.3", "--population", "4",
                 code=EXIT_INFEASIBLE)
    m = re.fullmatch(
        r"plan: no feasible T_f in \[0\.2, 0\.3\] s; the closest individual, T_f = "
        r"(?P<t>[0-9.]+) s, broke (?P<what>.+) \((?P<peak>[-0-9.e+]+) against "
        r"(?P<limit>[-0-9.e+]+) at t = [0-9.]+ s\); (?P<advice>.+)",
        line,
    )
    assert m, line
    assert 0.2 <= float(m["t"]) <= 0.3
    assert re.fullmatch(
        r"(joint 'joint\d' (position|velocity|effort))|arrival_\w+: the end effector did not "
        r"arrive within the horizon T_f \+ --settle", m["what"])
    assert abs(float(m["peak"])) > abs(float(m["limit"]))
    # the advice follows what broke: a joint limit or the settling after T_f
    if m["what"].startswith("arrival"):
        assert m["advice"] == ("the end effector does not settle within --settle = 1 s: "
                               "raise --settle or --t-max, or give stiffer gains")
    else:
        assert m["advice"] == "widen --t-max or lower the gains"


def test_no_feasible_plan_carries_the_closest_individual():
    spec = planar3_spec(**{"search.t_min": 0.2, "search.t_max": 0.3, "search.population": 4,
                           "search.generations": 1, "search.elites": 0})
    with pytest.raises(NoFeasiblePlan) as exc:
        solve(config.build(spec))
    err = exc.value
    assert err.exit_code == EXIT_INFEASIBLE
    worst = err.result.feasibility.violated[0]
    assert err.best_t == err.result.search.best_duration
    assert worst.quantity in err.broken and worst.margin < 0


# ------------------------------------------------------------------ tracebacks


def _plan(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "planner", *argv], capture_output=True,
                          text=True, timeout=120)


def test_console_shows_one_line_and_no_traceback(tmp_path):
    res = _plan("--urdf", str(tmp_path / "arm.urdf"))
    assert res.returncode == EXIT_BAD_INPUT
    assert res.stdout == ""
    assert res.stderr.count("\n") == 1 and "Traceback" not in res.stderr
    assert res.stderr.startswith("plan: error: cannot load URDF")


def test_debug_shows_the_traceback(tmp_path):
    res = _plan("--urdf", str(PLANAR3), "--kp", "-1", "--debug")
    assert res.returncode == EXIT_BAD_INPUT
    assert "Traceback (most recent call last)" in res.stderr
    assert res.stderr.strip().splitlines()[-1].startswith("plan: error: Kp = [-1.0")


def test_non_numeric_limit_in_the_urdf(capsys, urdf_factory):
    path = urdf_factory([{"limit": {"lower": -1, "upper": 1, "velocity": "fast", "effort": 5}}])
    line = fails(capsys, "--urdf", str(path), "--q0", "0", "--goal-q", "0.1")
    assert "joint 'j1': <limit velocity=\"fast\"> is not a number" in line
    assert "--limit j1.velocity=VALUE" in line
    robot = RobotModel.from_urdf(path, limit_overrides={"j1": {"velocity": 1.5}})
    assert robot.limits.velocity[0] == 1.5


def test_negative_limit_can_be_overridden(urdf_factory):
    path = urdf_factory([{"limit": {"lower": -1, "upper": 1, "velocity": -2, "effort": 5}}])
    robot = RobotModel.from_urdf(path, limit_overrides={"j1": {"velocity": 2.5}})
    assert robot.limits.velocity[0] == 2.5


def test_missing_mesh_warns_once_in_the_html_export_only(tmp_path):
    """The same URDF with --html: the plan succeeds, the page is written, and stderr
    carries one warning counting the missing meshes, naming the first and the package to
    give with --package-dir (checked in a real process: that is where the
    user sees it)."""
    mesh = "package://no_such_package/meshes/base.stl"
    path = planar3_variant(tmp_path, '<geometry><box size="0.2 0.2 0.1"/></geometry>',
                           f'<geometry><mesh filename="{mesh}"/></geometry>')
    page = tmp_path / "plan.html"
    res = _plan("--urdf", str(path), "--population", "4", "--generations", "1", "--elites",
                "1", "--t-min", "2.5", "--t-max", "3", "--quiet", "--html", str(page))
    assert res.returncode == 0, res.stderr
    assert "T_f = " in res.stdout
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr
    assert lines[0].startswith("warning: 1 of 1 visual meshes of planar3 were not found "
                               f"(first: '{mesh}')")
    assert "'no_such_package/' with --package-dir DIR" in lines[0]
    assert page.stat().st_size > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.html", "variant.urdf"]


@pytest.mark.parametrize("with_option", [True, False])
def test_package_dir_finds_the_mesh(tmp_path, with_option):
    """--package-dir points package:// paths at a folder: the mesh is found (no warning)
    and embedded; without it the same URDF warns (checked in a real process, where the
    warning reaches the user)."""
    from planner.model.registry import resolve_robot

    ur5 = Path(resolve_robot("ur5").urdf).parent.parent / "meshes" / "ur5" / "collision"
    stl = sorted(ur5.glob("*.stl"))[0]
    packages = tmp_path / "packages"  # not the URDF's own folder, which is searched anyway
    (packages / "mypkg" / "meshes").mkdir(parents=True)
    (packages / "mypkg" / "meshes" / "base.stl").write_bytes(stl.read_bytes())
    path = planar3_variant(tmp_path, '<geometry><box size="0.2 0.2 0.1"/></geometry>',
                           '<geometry><mesh filename="package://mypkg/meshes/base.stl"/>'
                           "</geometry>")
    page = tmp_path / "plan.html"
    option = ["--package-dir", str(packages)] if with_option else []
    res = _plan("--urdf", str(path), *option, "--population", "4", "--generations", "1",
                "--elites", "1", "--t-min", "2.5", "--t-max", "3", "--quiet", "--workers",
                "1", "--html", str(page))
    assert res.returncode == 0, res.stderr
    assert ("visual meshes of planar3 were not found" in res.stderr) != with_option
    assert page.stat().st_size > 0
