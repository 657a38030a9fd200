"""Types and ranges: every TOML key and planner.plan() keyword of the wrong type is one
line naming the key and the expected type; every numeric option shows its range in
--help and is checked; no warning text reaches the user unless --debug."""

from __future__ import annotations

import subprocess
import sys

import pytest

import planner
from planner.cli.plan import get_argument_parser, main
from planner.core.exceptions import EXIT_BAD_INPUT, ConfigError
from planner.spec.defaults import DEFAULTS
from planner.spec.options import BY_NAME, EXPECTED, KIND_OF_KEY, OPTIONS
from tests.conftest import PLANAR3, subprocess_env

TINY = ["--population", "2", "--generations", "1", "--elites", "0", "--quiet"]

# A TOML literal of the wrong type for each kind of value.
WRONG = {
    "float": '"fast"',
    "int": "1.5",
    "floats": '"abc"',
    "str": "5",
    "strs": "5",
    "choice": "3",
    "assign": "5",
    "limits": None,  # a section of its own, below
    "dirs": "5",
    "range": "true",
    "scene": "5",
    "tables": "5",
}


def one_error(capsys, argv) -> str:
    code = main([*TINY, *argv])
    out, err = capsys.readouterr()
    assert code == EXIT_BAD_INPUT, err
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("plan: error: "), err
    assert "Traceback" not in err
    return lines[0]


def test_every_key_has_a_kind():
    assert set(KIND_OF_KEY) == set(DEFAULTS)
    assert set(KIND_OF_KEY.values()) <= set(EXPECTED)


@pytest.mark.parametrize("key", sorted(k for k in KIND_OF_KEY if k != "limits"))
def test_wrong_type_in_a_toml_file_names_the_key_and_the_type(capsys, tmp_path, key):
    section, name = key.split(".")
    path = tmp_path / "bad.toml"
    path.write_text(f"[{section}]\n{name} = {WRONG[KIND_OF_KEY[key]]}\n")
    line = one_error(capsys, ["--robot", "planar3", "--config", str(path)])
    assert f"[{section}] {name} = " in line
    assert f": expected {EXPECTED[KIND_OF_KEY[key]]}" in line


@pytest.mark.parametrize("flag", ["--config", "--limits"])
def test_limits_of_the_wrong_type(capsys, tmp_path, flag):
    path = tmp_path / "limits.toml"
    path.write_text("[limits]\njoint1 = 5\n")
    line = one_error(capsys, ["--robot", "planar3", flag, str(path)])
    assert "[limits] joint1 = 5: expected a table of QUANTITY = number" in line


@pytest.mark.parametrize(
    "document",
    ["[limits]\njoint1 = 5", "[robot]\nlock = 5", "[robot]\ncomponents = 5",
     "[robot]\nframe = 5", "[robot]\nbase_frame = 3", "[robot]\nurdf = 5",
     "[robot]\npackage_dirs = 5", "[task]\ngoal = 1979-05-27", "[search]\nseed = true",
     "[controller]\nkp = [1, 'a']"],
)
def test_the_cases_of_issue_15(capsys, tmp_path, document):
    """Each was an internal TypeError (exit 1)."""
    path = tmp_path / "bad.toml"
    path.write_text(document + "\n")
    assert ": expected " in one_error(capsys, ["--robot", "planar3", "--config", str(path)])


@pytest.mark.parametrize(
    ("keyword", "value", "expected"),
    [("frame", 5, "a string"), ("t_max", "5", "a number"), ("population", 2.5, "an integer"),
     ("q0", [1, "x", 3], "a number or a list of numbers"),
     ("lock", {"joint1": "a"}, "a table of JOINT = number"),
     ("limits", {"joint1": 5}, "a table of JOINT tables"),
     ("package_dirs", "abc", "a list of strings"), ("config", 5, "a file path")],
)
def test_wrong_type_as_a_keyword(keyword, value, expected):
    with pytest.raises(ConfigError, match=f"^{keyword} = .*: expected {expected}"):
        planner.build_plan("planar3", **{keyword: value})


def test_right_types_still_pass():
    import numpy as np

    plan = planner.build_plan("planar3", order=5.0, q0=np.array([0.5, 0.3, 0.2]),
                              population=4, elites=1)
    assert plan.problem.order == 5


# ------------------------------------------------------------------ ranges

NUMERIC = [o for o in OPTIONS if o.kind in ("float", "int", "floats", "assign", "limits", "range")]


@pytest.mark.parametrize("option", NUMERIC, ids=lambda o: o.name)
def test_every_numeric_option_shows_its_range_in_help(option):
    assert option.valid
    text = get_argument_parser().format_help()
    assert f"(valid: {option.valid})".split()[0] in text
    assert option.valid.split(",")[0] in " ".join(text.split())


# One value just outside the range of each numeric option.
OUT_OF_RANGE = {
    "omega": ["-1"], "zeta": ["0"],
    "order": ["4"], "q0": ["nan", "0", "0"], "start_pose": ["inf", "0", "0"],
    "goal": ["nan", "0", "0"], "goal_q": ["0", "nan", "0"], "v0": ["inf", "0", "0"],
    "vf": ["nan", "0", "0"], "a0": ["nan", "0", "0"], "af": ["inf", "0", "0"],
    "lock": ["joint1=nan"], "limit": ["joint1.effort=0"], "kp": ["0"], "kd": ["-1"],
    "null_damping": ["-1"], "rate": ["0"], "substeps": ["0"], "settle": ["-1"],
    "pos_tol": ["0"], "rot_tol": ["nan"], "vel_tol": ["-1"], "t_min": ["0"],
    "t_max": ["inf"], "population": ["1"], "generations": ["0"], "elites": ["20"],
    "tolerance": ["0"], "seed": ["-1"], "polish_resolution": ["-1"], "workers": ["0"],
    "stall_generations": ["-1"],
    "inertia_from_geometry": ["0"], "payload": ["-1"], "viscous": ["-1"], "coulomb": ["-1"],
    "payload_com": ["nan", "0", "0"], "payload_inertia": ["-1", "0", "0"],
    "mass_error": ["1"], "com_error": ["1"], "inertia_error": ["-0.1"],
    "delay": ["-1"], "noise_q": ["-1"], "noise_v": ["nan"],
    "samples": ["-1"], "robust_fraction": ["0"],
    "via": ["nan", "0", "0"], "clearance": ["-1"],
    "ki": ["-1"], "i_clamp": ["0"], "ff_velocity_scale": ["nan"], "topp_grid": ["5"],
}


def test_out_of_range_table_covers_every_numeric_option():
    assert {o.name for o in NUMERIC} | {"workers"} == set(OUT_OF_RANGE)


@pytest.mark.parametrize("name", sorted(OUT_OF_RANGE))
def test_out_of_range_is_refused(capsys, name):
    argv = ["--robot", "planar3", BY_NAME[name].flag, *OUT_OF_RANGE[name]]
    if name in ("goal", "start_pose"):
        argv += ["--q0", "0.5", "0.3", "0.2"] if name == "goal" else ["--goal-q", "0", "0", "0"]
    if name in ("omega", "zeta"):  # gains of the osc law only
        argv += ["--controller", "osc"]
    if name in ("ki", "i_clamp", "ff_velocity_scale"):  # the PID of jtc only
        argv += ["--controller", "jtc"]
    if name == "topp_grid":
        argv += ["--timing", "topp"]
    one_error(capsys, argv)


def test_seed_range_of_plan_compare(capsys, tmp_path):
    from planner.cli.compare import main as compare_main

    for seed in ("-1", str(2**32)):
        code = compare_main(["--robots", "planar3", "--seed", seed, "--out", str(tmp_path)])
        err = capsys.readouterr().err
        assert code == EXIT_BAD_INPUT, err
        assert "--seed = " in err and "from 0 to 4294967295" in err


# ------------------------------------------------------------------ quiet


def _console(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "planner", *TINY, *argv],
                          capture_output=True, text=True, timeout=120, env=subprocess_env())


@pytest.mark.parametrize(
    "argv",
    [["--robot", "planar3", "--goal", "1e300", "1e300", "0"],
     ["--robot", "planar3", "--t-min", "1e-300", "--t-max", "1e-299"],
     ["--robot", "planar3", "--v0", "1e308", "0", "0"]],
    ids=["huge goal", "tiny search interval", "huge boundary velocity"],
)
def test_no_warning_text_before_the_error_line(argv):
    proc = _console(*argv)
    assert proc.returncode == EXIT_BAD_INPUT
    assert proc.stderr.count("\n") == 1, proc.stderr
    assert "Warning" not in proc.stderr
    debug = _console(*argv, "--debug")
    assert debug.returncode == EXIT_BAD_INPUT
    if "--goal" in argv:  # the others no longer compute with non-finite numbers at all
        assert "RuntimeWarning" in debug.stderr  # --debug still shows everything


def test_tiny_search_interval_is_not_blamed_on_the_gains(capsys):
    line = one_error(capsys, ["--robot", "planar3", "--t-min", "1e-300", "--t-max", "1e-299"])
    # issue 27: refused by the tick count before the reference is even built
    assert "controller ticks for the slowest motion" in line and "--t-max" in line
    assert "gains" not in line


def test_continuous_joints_without_a_start_are_quiet(tmp_path):
    """neutral_dofs took the middle of (-inf, inf): a RuntimeWarning on every load."""
    import warnings

    from planner.model.robot import RobotModel

    text = PLANAR3.read_text().replace('type="revolute"', 'type="continuous"')
    path = tmp_path / "wheel.urdf"
    path.write_text(text.replace('name="planar3"', 'name="wheel"', 1))
    robot = RobotModel.from_urdf(path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert robot.neutral_dofs().tolist() == [0.0, 0.0, 0.0]
