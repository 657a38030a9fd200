"""Issue 27, the catalogue of hostile inputs as tests: deep and huge inputs, inputs that
were accepted and should not be, outputs through symbolic links, messages that misled.
Each case goes through the CLI (exit code, one line, the name of what to fix) and, where
it has one, the Python API; a hypothesis test fuzzes nested TOML and URDF structure."""

from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import planner
from planner.cli.compare import main as compare_main
from planner.cli.plan import main
from planner.core.exceptions import EXIT_BAD_INPUT, ConfigError, InputError, render
from tests.conftest import PLANAR3, plan_refuses, subprocess_env

TEXT = PLANAR3.read_text()
TINY = ["--population", "2", "--generations", "1", "--elites", "0", "--quiet"]
J3 = re.search(r'<joint name="joint3".*?</joint>', TEXT, re.S).group(0)


def deep_toml(depth: int, inline: bool = False) -> str:
    value = "{a = " * depth + "1" + "}" * depth if inline else "[" * depth + "]" * depth
    return f"[robot]\nx = {value}\n"


def nested(depth: int, tag: str = "foo") -> str:
    return f"<{tag}>" * depth + f"</{tag}>" * depth


def urdf_with(old: str, new: str, count: int = 1) -> str:
    assert old in TEXT, old
    return TEXT.replace(old, new, count)


# Each case: (file name, content) written to tmp_path, the plan argv with {f} for its
# path, and what the one error line must name.
FILE_CASES = {
    # 1. crashes (exit 1 before)
    "toml 5000 deep": ("c.toml", deep_toml(5000), ["--robot", "planar3", "--config", "{f}"],
                       "nests arrays or tables more than 32 deep"),
    "toml inline 3000 deep": ("c.toml", deep_toml(3000, inline=True),
                              ["--robot", "planar3", "--config", "{f}"], "more than 32 deep"),
    "toml 40 deep": ("c.toml", deep_toml(40), ["--robot", "planar3", "--config", "{f}"],
                     "robot.x[0][0]"),
    "urdf 3000 nested": ("a.urdf", urdf_with("</robot>", nested(3000) + "</robot>"),
                         ["--urdf", "{f}"], "nested more than 64 deep"),
    "urdf in link nested": ("a.urdf", urdf_with("</link>", nested(200, "visual") + "</link>"),
                            ["--urdf", "{f}"], "nested more than 64 deep"),
    "urdf too many elements": ("a.urdf", urdf_with("</robot>", "<foo/>" * 200_001 + "</robot>"),
                               ["--urdf", "{f}"], "more than 200000 elements"),
    "srdf 3000 nested": ("a.srdf", f'<robot name="planar3">{nested(3000, "group")}</robot>',
                         ["--urdf", str(PLANAR3), "--srdf", "{f}", "--group", "g"],
                         "cannot read SRDF"),
    # 2. accepted before
    "negative inertia": ("a.urdf", urdf_with('izz="0.125"', 'izz="-0.125"'), ["--urdf", "{f}"],
                         "link 'link1': inertia izz='-0.125' is negative"),
    "inertia not PSD": ("a.urdf", urdf_with('ixy="0"', 'ixy="1"'), ["--urdf", "{f}"],
                        "link 'link1': its inertia tensor is not positive semi-definite"),
    # 5. messages that misled
    "zero axis": ("a.urdf", urdf_with('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>'),
                  ["--urdf", "{f}"], "joint 'joint1': <axis xyz='0 0 0'>"),
    "huge axis": ("a.urdf", urdf_with('<axis xyz="0 0 1"/>', '<axis xyz="0 0 1e300"/>'),
                  ["--urdf", "{f}"], "joint 'joint1': <axis xyz='0 0 1e300'>"),
    "huge origin": ("a.urdf", urdf_with('<origin xyz="0 0 0" rpy="0 0 0"/>',
                                        '<origin xyz="1e200 0 0" rpy="0 0 0"/>'),
                    ["--urdf", "{f}"], "joint 'joint1': <origin xyz='1e200 0 0'>"),
    "huge inertia": ("a.urdf", urdf_with('izz="0.125"', 'izz="1e200"'), ["--urdf", "{f}"],
                     "inertia izz='1e200' is beyond"),
    "huge mass": ("a.urdf", re.sub(r'<mass value="[^"]*"', '<mass value="1e30"', TEXT, count=1),
                  ["--urdf", "{f}"], "has mass '1e30'"),
    "own parent": ("a.urdf", TEXT.replace(J3, J3.replace('<parent link="link2"/>',
                                                         '<parent link="link3"/>')),
                   ["--urdf", "{f}"], "joint 'joint3' makes link 'link3' its own parent"),
    "kinematic cycle": ("a.urdf", TEXT.replace(J3, J3.replace('<parent link="link2"/>',
                                                              '<parent link="tip"/>')),
                        ["--urdf", "{f}"], "'link3', 'tip' cannot be reached from the root"),
    "64-bit integer in TOML": ("c.toml", "[search]\nseed = 100000000000000000000000\n",
                               ["--robot", "planar3", "--config", "{f}"],
                               "--seed = 100000000000000000000000 is beyond the 64-bit"),
}


@pytest.mark.parametrize("case", sorted(FILE_CASES))
def test_file_cases_cli(case, capsys, tmp_path):
    name, content, argv, expected = FILE_CASES[case]
    path = tmp_path / name
    path.write_text(content)
    line = plan_refuses(capsys, [a.replace("{f}", str(path)) for a in argv] + TINY)
    assert expected in line


@pytest.mark.parametrize("case", sorted(c for c in FILE_CASES if FILE_CASES[c][0] == "a.urdf"))
def test_urdf_cases_api(case, tmp_path):
    _, content, _, expected = FILE_CASES[case]
    path = tmp_path / "a.urdf"
    path.write_text(content)
    with pytest.raises(InputError) as info:
        planner.build_plan(str(path))
    assert expected in str(info.value)


OPTION_CASES = {
    # 2. accepted before
    "rate 1e-10": (["--rate", "1e-10"], "raise --rate to at least 4 Hz"),
    "rate 0.01": (["--rate", "0.01"], "0.05 controller ticks for the slowest motion"),
    "lock outside": (["--lock", "joint1=99"], "--lock joint1=99: 99 is outside the limits"),
    "limit on fixed joint": (["--limit", "tip_joint.effort=3"], "joint 'tip_joint' is fixed"),
    # 3. resources
    "trajectory size": (["--t-max", "2000", "--trajectory", "{d}/big.csv"],
                        "--trajectory {d}/big.csv would hold up to 2e+06 ticks"),
    "json size": (["--t-max", "2000", "--json", "{d}/big.json"], "beyond the budget of 256 MiB"),
    # 5. messages
    "64-bit integer": (["--seed", str(10**23)], "--seed = 100000000000000000000000 is beyond"),
    "osc zeta 1e300": (["--controller", "osc", "--zeta", "1e300"], "--zeta = 1e+300 is beyond"),
    "frame case": (["--frame", "TIP"], "did you mean 'tip'?"),
    "velocity 1e-300": (["--limit", "joint1.velocity=1e-300"],
                        "joint 'joint1': velocity limit is 1e-300, below the smallest usable"),
}


@pytest.mark.parametrize("case", sorted(OPTION_CASES))
def test_option_cases_cli(case, capsys, tmp_path):
    argv, expected = OPTION_CASES[case]
    argv = [a.replace("{d}", str(tmp_path)) for a in argv]
    line = plan_refuses(capsys, ["--robot", "planar3", *argv, *TINY])
    assert expected.replace("{d}", str(tmp_path)) in line
    assert not list(tmp_path.iterdir())


API_CASES = {
    "rate 1e-10": ({"rate": 1e-10}, "rate = 1e-10 Hz gives 5e-10 controller ticks"),
    "lock outside": ({"lock": {"joint1": 99}}, "lock['joint1']: 99 is outside"),
    "limit on fixed joint": ({"limits": {"tip_joint": {"effort": 3}}}, "'tip_joint' is fixed"),
    "64-bit integer": ({"substeps": 10**30}, "substeps = 1000000000000000000000000000000 is"),
    "osc zeta": ({"controller": "osc", "zeta": 1e300}, "zeta = 1e+300 is beyond 100"),
    "frame case": ({"frame": "TIP"}, "did you mean 'tip'?"),
    "velocity 1e-300": ({"limits": {"joint1": {"velocity": 1e-300}}}, "below the smallest"),
    "progress not callable": ({"progress": 5}, "progress = 5: expected a function"),
}


@pytest.mark.parametrize("case", sorted(API_CASES))
def test_option_cases_api(case):
    kw, expected = API_CASES[case]
    with pytest.raises(InputError) as info:
        planner.plan("planar3", population=2, generations=1, elites=0, **kw)
    assert expected in str(info.value)


def test_progress_is_checked_before_any_work():
    with pytest.raises(ConfigError, match="progress = 5"):
        planner.plan("planar3", progress=5, population=100000)  # before the budget


def test_nan_gravity_is_named():
    model = pin.buildModelFromUrdf(str(PLANAR3))
    model.gravity.linear = np.array([np.nan, 0.0, 0.0])
    with pytest.raises(ConfigError, match="gravity"):
        planner.build_plan(model, goal_q=[1.0, 1.0, 1.0])


def test_topp_notes_unused_order():
    plan = planner.build_plan("planar3", timing="topp", order=3)
    assert any("order 3 is not used by timing topp" in render(n) for n in plan.notes)


def test_srdf_chain_of_3000_groups(tmp_path):
    from planner.model.srdf import read_group

    n = 3000
    groups = "".join(f'<group name="g{i}"><group name="g{i + 1}"/></group>' for i in range(n))
    srdf = tmp_path / "a.srdf"
    srdf.write_text(f'<robot name="planar3">{groups}<group name="g{n}"><chain '
                    'base_link="base_link" tip_link="tip"/></group></robot>')
    group = read_group(srdf, "g0", pin.buildModelFromUrdf(str(PLANAR3)))
    assert group.joints == {"joint1", "joint2", "joint3"} and group.tip == "tip"


def test_compare_task_deep_toml(capsys, tmp_path):
    task = tmp_path / "t.toml"
    task.write_text(deep_toml(5000))
    assert compare_main(["--task", str(task), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nests arrays or tables more than 32 deep" in err[0]


@pytest.mark.parametrize("flag,value,expected", [
    ("--population", "100000", "--population = 100000 simulations"),
    ("--population", "1", "population 1 must be at least 2"),
    ("--generations", "0", "generations 0 must be at least 1"),
])
def test_compare_stops_on_a_shared_ga_setting(flag, value, expected, capsys, tmp_path):
    code = compare_main(["--robots", "planar3", "--orders", "3", "--no-bounds", "--quiet",
                         "--out", str(tmp_path / "o"), flag, value])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == EXIT_BAD_INPUT and len(err) == 1 and expected in err[0], err
    assert not (tmp_path / "o" / "compare.csv").exists()


@pytest.mark.parametrize("prog", [["planner"], ["planner.cli.compare"]])
def test_stdout_on_a_full_device(prog, tmp_path):
    args = (TINY + ["--robot", "planar3"] if prog == ["planner"] else
            ["--robots", "planar3", "--orders", "3", "--no-bounds", "--quiet",
             "--population", "2", "--generations", "1", "--elites", "0",
             "--out", str(tmp_path)])
    with open("/dev/full", "w") as full:
        proc = subprocess.run([sys.executable, "-m", *prog, *args], stdout=full,
                              stderr=subprocess.PIPE, text=True, env=subprocess_env(),
                              timeout=300)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == EXIT_BAD_INPUT, proc.stderr
    assert len(lines) == 1 and "standard output (No space left on device)" in lines[0]


@pytest.mark.parametrize("flag", ["--json", "--trajectory", "--html", "--plots"])
def test_output_through_a_link_is_refused(flag, capsys, tmp_path):
    target = tmp_path / ("target" if flag == "--plots" else "target.csv")
    if flag == "--plots":
        target.mkdir()
    else:
        target.write_text("keep")
    link = tmp_path / ("link" if flag == "--plots" else "link.csv" if flag == "--trajectory"
                       else "link.json")
    link.symlink_to(target)
    line = plan_refuses(capsys, ["--robot", "planar3", flag, str(link), *TINY])
    assert f"{flag} {link} is a symbolic link; give the target path or remove the link" in line
    assert link.is_symlink() and (target.is_dir() or target.read_text() == "keep")


def test_huge_mesh_is_not_read(tmp_path, caplog):
    from planner.model.robot import RobotModel
    from planner.output.geometry import load_geometry

    mesh = tmp_path / "huge.stl"
    with open(mesh, "wb") as f:
        f.truncate(300 * 1024**2)  # sparse: 300 MiB that take no space
    urdf = tmp_path / "a.urdf"
    urdf.write_text(urdf_with('<geometry><box size="0.2 0.2 0.1"/></geometry>',
                              f'<geometry><mesh filename="{mesh}"/></geometry>'))
    robot = RobotModel.from_urdf(str(urdf))
    geom = load_geometry(robot, "visual")
    assert all(g.meshPath != str(mesh) for g in geom.geometryObjects)
    assert "is 300 MiB, beyond the limit of 256 MiB for --html" in caplog.text


# ---------------------------------------------------------------- fuzz (hypothesis)

CONTAINERS = st.sampled_from(["array", "inline"])
TAGS = st.sampled_from(["foo", "link", "joint", "inertial", "visual", "group"])
PLACES = st.sampled_from(["robot", "link"])


def _contract(capsys, argv) -> None:
    code = main(argv)
    err = [ln for ln in capsys.readouterr().err.splitlines() if not ln.startswith("note:")]
    assert code in (0, 2, 3), err
    assert len(err) <= 1, err
    assert not any("internal error" in ln or "Traceback" in ln for ln in err), err


@settings(max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(depth=st.one_of(st.integers(0, 40), st.integers(900, 6000)), kind=CONTAINERS,
       section=st.sampled_from(["robot", "search", "controller", "limits"]))
def test_fuzz_nested_toml(capsys, tmp_path, depth, kind, section):
    body = deep_toml(depth, kind == "inline").replace("[robot]", f"[{section}]")
    path = tmp_path / "c.toml"
    path.write_text(body)
    _contract(capsys, ["--robot", "planar3", "--config", str(path), *TINY])


@settings(max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(depth=st.one_of(st.integers(0, 70), st.integers(900, 4000)), tag=TAGS, place=PLACES,
       repeat=st.integers(1, 3))
def test_fuzz_nested_urdf(capsys, tmp_path, depth, tag, place, repeat):
    anchor = "</robot>" if place == "robot" else "</link>"
    text = TEXT.replace(anchor, nested(depth, tag) * repeat + anchor, 1)
    path = tmp_path / "a.urdf"
    path.write_text(text)
    _contract(capsys, ["--urdf", str(path), *TINY])
