"""The library API: planner.plan and friends, and the CLI as a thin layer over it."""

from __future__ import annotations

import json
import re

import numpy as np
import pinocchio as pin
import pytest

import planner
from planner import build as config
from planner.cli.plan import main as plan_main
from planner.core.exceptions import ConfigError, PlannerError, UnknownName
from planner.spec.defaults import DEFAULTS
from tests.conftest import PLANAR3

QUICK = {"population": 8, "generations": 4, "elites": 2, "t_min": 1.0, "t_max": 3.0}


@pytest.fixture(scope="module")
def result():
    return planner.plan(PLANAR3, order=5, **QUICK)


def test_every_public_name_resolves():
    for name in planner.__all__:
        assert getattr(planner, name) is not None
    with pytest.raises(AttributeError):
        planner.no_such_thing  # noqa: B018


def test_path_name_and_model_give_the_same_t_f_bit_for_bit(result):
    by_name = planner.plan("planar3", order=5, **QUICK)
    model = pin.buildModelFromUrdf(str(PLANAR3))
    by_model = planner.plan(model, **{**planner.task_options("planar3"), **QUICK}, order=5)
    assert by_name.t_f == result.t_f == by_model.t_f
    assert by_model.plan.problem.robot.urdf_path == ""


def test_cli_gives_the_same_t_f_bit_for_bit(result, tmp_path, capsys):
    out = tmp_path / "r.json"
    argv = ["--urdf", str(PLANAR3), "--order", "5", "--json", str(out), "--quiet"]
    for key, value in QUICK.items():
        argv += [f"--{key.replace('_', '-')}", str(value)]
    assert plan_main(argv) == 0
    data = json.loads(out.read_text())
    assert data["result"]["t_f"] == result.t_f
    assert data["result"]["backend"] == result.backend
    assert f"T_f = {result.t_f:.6f} s" in capsys.readouterr().out


def test_unknown_keyword_names_the_closest_one():
    with pytest.raises(TypeError, match=r"'ordr'; did you mean 'order'\?"):
        planner.plan("planar3", ordr=3)
    with pytest.raises(TypeError, match=r"'t_mx'; did you mean 't_max'\?"):
        planner.build_plan("planar3", t_mx=3)


@pytest.mark.parametrize(
    "options, fragment",
    [
        ({"t_min": 3.0, "t_max": 1.0}, "give t_min below t_max"),
        ({"order": 4}, "choose 3 (cubic) or 5 (quintic)"),
        ({"limits": {"joint1": {"effort": -1}}}, "must be a positive number"),
        ({"frame": "tipp"}, "did you mean 'tip'"),
        ({"kp": [1, 2]}, "Kp needs 1 or 3 values"),
    ],
)
def test_bad_values_raise_the_library_exception_without_flags(options, fragment):
    with pytest.raises(PlannerError) as exc:
        planner.build_plan("planar3", **options)
    text = str(exc.value)
    assert fragment in text
    assert "--" not in text and "\x1f" not in text


def test_cli_messages_name_flags():
    with pytest.raises(PlannerError) as exc:
        planner.build_plan("planar3", t_min=3.0, t_max=1.0)
    assert "give --t-min below --t-max" in exc.value.cli_message()


def test_unknown_robot_lists_the_names():
    with pytest.raises(UnknownName, match="did you mean 'ur5'"):
        planner.build_plan("ur6")


def test_result_fields_arrays_and_sample(result):
    r = result
    assert r.feasible and r.is_feasible()
    assert r.backend in ("python", "compiled")
    assert r.active in r.margins and r.active.margin == min(m.margin for m in r.margins)
    n = len(r.t)
    assert r.q.shape == r.v.shape == r.tau.shape == (n, 3)
    assert r.z.shape == r.z_d.shape == (n, 3)
    assert r.joint_names == ("joint1", "joint2", "joint3")
    k = n // 3
    q, v, tau = r.sample(r.t[k])
    np.testing.assert_array_equal(q, r.q[k])
    np.testing.assert_array_equal(tau, r.tau[k])
    # between ticks: q and v linear, tau held from the earlier tick
    mid = 0.5 * (r.t[k] + r.t[k + 1])
    q, v, tau = r.sample(mid)
    np.testing.assert_allclose(q, 0.5 * (r.q[k] + r.q[k + 1]), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(v, 0.5 * (r.v[k] + r.v[k + 1]), rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(tau, r.tau[k])
    qs, _, _ = r.sample(np.array([-1.0, 1e9]))
    np.testing.assert_array_equal(qs, r.q[[0, -1]])


def test_write_json_records_the_backend_and_replaces_atomically(result, tmp_path):
    path = tmp_path / "plan.json"
    path.write_text("old")
    result.write_json(path)
    data = json.loads(path.read_text())
    assert data["result"]["backend"] == result.backend
    assert data["result"]["t_f"] == result.t_f
    assert [p.name for p in tmp_path.iterdir()] == ["plan.json"]


def test_mistyped_specification_keys_are_refused():
    spec = {"robot.urdf": str(PLANAR3), "controller.kpp": 100.0}
    with pytest.raises(UnknownName, match="'controller.kpp'; did you mean 'controller.kp'"):
        config.build(spec)


def test_a_model_built_by_hand_runs_on_workers():
    model = pin.buildModelFromUrdf(str(PLANAR3))
    options = {**planner.task_options("planar3"), **QUICK, "order": 3, "backend": "python"}
    serial = planner.plan(model, workers=1, **options)
    pooled = planner.plan(model, workers=2, **options)
    assert pooled.t_f == serial.t_f


def test_model_without_limits_names_the_joint():
    model = pin.buildModelFromUrdf(str(PLANAR3))
    model.effortLimit[:] = 0.0
    with pytest.raises(PlannerError, match="joint 'joint1': effort limit is 0"):
        planner.build_plan(model, **planner.task_options("planar3"))


def test_compare_returns_rows():
    rows = planner.compare(["planar3"], [5], population=6, generations=2, bounds=False)
    assert [(r.robot, r.order, r.status) for r in rows] == [("planar3", 5, "planned")]
    assert rows[0].t_f > 0
    with pytest.raises(ConfigError, match="unsupported order '4'"):
        planner.compare(["planar3"], [4])


def test_task_options_are_plan_keywords():
    options = planner.task_options("ur5")
    assert options["frame"] == "tool0" and len(options["goal_q"]) == 6
    planner.spec.options.check_keywords(options)
    with pytest.raises(UnknownName, match="robot with a default task"):
        planner.task_options("nope")


def test_help_defaults_come_from_the_defaults_table(capsys):
    with pytest.raises(SystemExit):
        plan_main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    for flag, key in (("--t-max", "search.t_max"), ("--rate", "controller.rate")):
        value = DEFAULTS[key]
        assert re.search(re.escape(flag) + r".*?\[default: " + f"{value:g}" + r"\]", text)


def test_a_start_posture_beyond_an_effort_limit_is_an_input_error(urdf_factory):
    weak = {"lower": -2, "upper": 2, "velocity": 3, "effort": 1}
    path = urdf_factory([{"axis": "0 1 0", "limit": weak}, {"axis": "0 1 0", "limit": weak}])
    with pytest.raises(planner.InputError) as exc:
        planner.build_plan(path, components="x,z", q0=[0.0, 0.0], goal_q=[-0.3, 0.2])
    assert "start configuration: holding the arm still there already needs" in str(exc.value)
    assert exc.value.joint == "j1" and abs(exc.value.torque) > exc.value.limit == 1.0
    assert "--limit j1.effort=VALUE" in exc.value.cli_message()


def test_a_t_f_at_the_lower_end_of_the_interval_is_flagged():
    r = planner.plan("planar3", order=5, t_min=1.6, t_max=3.0)
    assert r.t_f == pytest.approx(1.6, abs=1e-3)
    assert any("lower end of the search interval (t_min = 1.6 s)" in w for w in r.warnings)
    assert "--t-min" in r.summary(cli=True) and r.to_dict()["result"]["warnings"]
