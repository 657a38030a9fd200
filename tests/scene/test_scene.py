"""Work cells (#24): scene files, distances against coal, the clearance along a run, and
the errors of a scene (docs/work-cells.md)."""

from __future__ import annotations

import json

import coal
import numpy as np
import pinocchio as pin
import pytest

from planner.cli.plan import main
from planner.core.exceptions import EXIT_BAD_INPUT, EXIT_INFEASIBLE, ConfigError
from planner.model.robot import RobotModel
from planner.scene.collision import CollisionModel
from planner.scene.obstacles import load_scene, scene_from_data

# Two revolute joints about z; link1 a box along x, link2 a sphere at its end.
ARM = """<robot name="arm2">
  <link name="base"/>
  <link name="link1">
    <inertial><mass value="1"/><origin xyz="0.2 0 0"/>
      <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.2 0 0"/><geometry><box size="0.4 0.05 0.05"/></geometry></collision>
  </link>
  <link name="link2">
    <inertial><mass value="0.5"/><origin xyz="0.1 0 0"/>
      <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.2 0 0"/><geometry><sphere radius="0.03"/></geometry></collision>
  </link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="link1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="2" effort="50"/></joint>
  <joint name="j2" type="revolute"><parent link="link1"/><child link="link2"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" velocity="2" effort="50"/></joint>
</robot>
"""

OBSTACLES = [
    {"name": "crate", "shape": "box", "size": [0.1, 0.2, 0.3], "xyz": [0.3, 0.5, 0.0],
     "rpy": [0.0, 0.0, 0.4]},
    {"name": "ball", "shape": "sphere", "size": 0.05, "xyz": [-0.5, 0.1, 0.05]},
    {"name": "pillar", "shape": "cylinder", "size": [0.04, 1.0], "xyz": [0.1, -0.6, 0.0],
     "rpy": [0.3, 0.0, 0.0]},
]


@pytest.fixture(scope="module")
def arm(tmp_path_factory) -> RobotModel:
    path = tmp_path_factory.mktemp("arm") / "arm2.urdf"
    path.write_text(ARM)
    return RobotModel.from_urdf(path)


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_scene_file_round_trip(tmp_path):
    f = tmp_path / "cell.toml"
    f.write_text('[[obstacle]]\nname = "t"\nshape = "box"\nsize = [1, 2, 0.1]\n'
                 'xyz = [0.5, 0, -0.05]\n')
    scene = load_scene(f)
    assert scene.obstacles[0].size == (1.0, 2.0, 0.1)
    assert scene.obstacles[0].rpy == (0.0, 0.0, 0.0)


def test_distances_against_coal(arm):
    """Every pair's distance equals coal's on the same hand-placed shapes."""
    cm = CollisionModel(arm, scene_from_data(OBSTACLES), clearance=0.01)
    names = [cm.pair_names(p) for p in range(len(cm.pairs))]
    assert ("link1", "link2") not in names  # adjacent links are skipped
    assert len(names) == 6  # two links x three obstacles
    rng = np.random.default_rng(3)
    req = coal.DistanceRequest()
    for _ in range(5):
        q = rng.uniform(-2.5, 2.5, 2)
        # link placements by hand: link1 at the origin turned by q1, link2 0.4 m along it
        R1, R2 = _rz(q[0]), _rz(q[0] + q[1])
        p2 = R1 @ np.array([0.4, 0.0, 0.0])
        bodies = {
            "link1": (coal.Box(0.4, 0.05, 0.05), R1, R1 @ np.array([0.2, 0.0, 0.0])),
            "link2": (coal.Sphere(0.03), R2, p2 + R2 @ np.array([0.2, 0.0, 0.0])),
        }
        for ob in OBSTACLES:
            shape = {"box": lambda s: coal.Box(*s), "sphere": lambda s: coal.Sphere(s),
                     "cylinder": lambda s: coal.Cylinder(*s)}[ob["shape"]](ob["size"])
            R = pin.rpy.rpyToMatrix(*ob.get("rpy", [0.0, 0.0, 0.0]))
            bodies[ob["name"]] = (shape, R, np.array(ob["xyz"], dtype=float))
        got = cm.distances(q)
        for p, (a, b) in enumerate(names):
            sa, Ra, pa = bodies[a]
            sb, Rb, pb = bodies[b]
            want = coal.distance(sa, coal.Transform3s(Ra, pa), sb, coal.Transform3s(Rb, pb),
                                 req, coal.DistanceResult())
            assert got[p] == pytest.approx(want, abs=1e-6), (a, b)  # GJK tolerance


@pytest.mark.parametrize("a1, a2", [(0.5, 0.4), (1.2, 0.9)])
def test_advancement_finds_the_tick_minimum(arm, a1, a2):
    """The clearance of a run equals the brute-force minimum over every tick (within the
    stated tolerance above the clearance, exactly below it), with far fewer distance
    computations; the first contact is the first tick in contact."""
    cm = CollisionModel(arm, scene_from_data(OBSTACLES), clearance=0.01)
    dt = 1e-3
    t = np.arange(0.0, 2.0, dt)
    q = np.column_stack((a1 * np.sin(1.3 * t), a2 * np.sin(2.1 * t + 0.3)))
    v = np.column_stack((1.3 * a1 * np.cos(1.3 * t), 2.1 * a2 * np.cos(2.1 * t + 0.3)))
    res = cm.clearance_of(q, v, dt)
    brute = np.array([cm.distances(x) for x in q])
    d_true = float(brute.min())
    if d_true < 0.01:
        assert res.distance == pytest.approx(d_true, abs=1e-12)
    else:
        assert d_true <= res.distance <= d_true + 0.002 + 0.2 * (d_true - 0.01)
    assert res.queries < brute.size / 5
    touching = np.flatnonzero(brute.min(axis=1) <= 0.0)
    if touching.size:
        assert res.contact is not None and res.contact[0] <= touching[0] * dt + 1e-12
    else:
        assert res.contact is None


def test_travel_bounds_are_the_summed_lever_speeds(arm):
    """S[p, k] is the sum over the ticks before k of sum_j C_pj (max(|v_j|) at the tick's
    ends + the run's largest one-tick change of v_j) h, summed here tick by tick."""
    cm = CollisionModel(arm, scene_from_data(OBSTACLES), clearance=0.01)
    dt = 1e-3
    t = np.arange(0.0, 0.5, dt)
    v = np.column_stack((np.sin(7 * t), np.cos(3 * t) - 0.5))
    S = cm.travel_bounds(v, dt)
    delta = np.abs(np.diff(v, axis=0)).max(axis=0)
    want = np.zeros_like(S)
    for k in range(1, len(t)):
        speed = np.maximum(np.abs(v[k - 1]), np.abs(v[k])) + delta
        want[:, k] = want[:, k - 1] + cm.levers @ speed * dt
    assert S.shape == (len(cm.pairs), len(t)) and S.flags.c_contiguous
    assert np.allclose(S, want, rtol=1e-12, atol=1e-15)
    assert np.all(np.diff(S, axis=1) >= 0.0)


def test_advancement_never_skips_a_breach(arm):
    """A scene placed so that the motion comes within the clearance: the tick minimum is
    then found exactly."""
    obstacles = [{"name": "ball", "shape": "sphere", "size": 0.05, "xyz": [0.6, 0.35, 0.0]}]
    cm = CollisionModel(arm, scene_from_data(obstacles), clearance=0.05)
    dt = 1e-3
    t = np.arange(0.0, 1.5, dt)
    q = np.column_stack((0.8 * t, 0.0 * t))
    v = np.column_stack((0.8 + 0 * t, 0 * t))
    res = cm.clearance_of(q, v, dt)
    brute = min(cm.distances(x).min() for x in q)
    assert brute < 0.05
    assert res.distance == pytest.approx(brute, abs=1e-12)


def test_contact_between_two_ticks_is_caught(arm):
    """At both ticks the link is well clear of a small ball, but it swept through the ball
    in between: the bound (d_k + d_k+1 - travel) / 2 <= 0 reports the contact."""
    phi, delta = 0.6, 0.25
    obstacles = [{"name": "pin", "shape": "sphere", "size": 0.01,
                  "xyz": [0.3 * np.cos(phi), 0.3 * np.sin(phi), 0.0]}]
    cm = CollisionModel(arm, scene_from_data(obstacles), clearance=0.01)
    dt = 1e-3
    q = np.array([[phi - delta, 0.0], [phi + delta, 0.0], [phi + 3 * delta, 0.0]])
    v = np.full((3, 2), 0.0)
    v[:, 0] = 2 * delta / dt
    ticks = [cm.distances(x) for x in q]
    assert min(d.min() for d in ticks) > 0.01  # every tick keeps the clearance
    res = cm.clearance_of(q, v, dt)
    assert res.distance > 0.01
    assert res.between < 0.0
    assert res.contact is not None and res.contact[0] == pytest.approx(0.0)
    assert set(res.contact[1:]) == {"link1", "pin"}


def test_start_in_collision_names_both_bodies(arm):
    cm = CollisionModel(arm, scene_from_data(
        [{"name": "wall", "shape": "box", "size": [0.1, 0.1, 0.1], "xyz": [0.2, 0.0, 0.0]}]))
    with pytest.raises(ConfigError, match="'link1' and 'wall'"):
        cm.check_configuration(np.zeros(2), "start configuration")


@pytest.mark.parametrize("entry, words", [
    ({"name": "a", "shape": "cone", "size": [1]}, "shape = 'cone'"),
    ({"name": "a", "shape": "box", "size": [1, 2]}, "needs 3 numbers"),
    ({"name": "a", "shape": "box"}, "needs size"),
    ({"name": "a", "shape": "sphere", "size": [-1]}, "must be positive"),
    ({"name": "a", "shape": "mesh", "file": "nowhere.stl"}, "does not exist"),
    ({"name": "a", "shape": "box", "size": [1, 1, 1], "colour_": 1}, "unknown key 'colour_'"),
    ({"shape": "box", "size": [1, 1, 1]}, "needs a name"),
    ({"name": "a", "shape": "box", "size": [1, 1, 1], "xyz": [0, "x", 0]}, "finite number"),
])
def test_bad_obstacles(entry, words):
    with pytest.raises(ConfigError, match=words.replace("(", r"\(")):
        scene_from_data([entry])


def test_duplicate_names():
    with pytest.raises(ConfigError, match="two obstacles are named 'a'"):
        scene_from_data([{"name": "a", "shape": "sphere", "size": 1},
                         {"name": "a", "shape": "sphere", "size": 1}])


TINY = ["--population", "4", "--generations", "2", "--elites", "1", "--quiet"]


def _cli(capsys, tmp_path, text: str, *extra: str) -> tuple[int, str]:
    f = tmp_path / "cell.toml"
    f.write_text(text)
    code = main(["--robot", "ur5", "--scene", str(f), *TINY, *extra])
    err = capsys.readouterr().err.strip()
    return code, err


def test_cli_bad_scene_is_exit_2(capsys, tmp_path):
    code, err = _cli(capsys, tmp_path, '[[obstacle]]\nname = "t"\nshape = "box"\n')
    assert code == EXIT_BAD_INPUT
    assert len(err.splitlines()) == 1 and "obstacle 't'" in err and "size" in err


def test_cli_start_in_collision_is_exit_2(capsys, tmp_path):
    # the UR5's default start: tool0 at about (0.49, 0.11, 0.43), pointing down
    code, err = _cli(capsys, tmp_path, '[[obstacle]]\nname = "block"\nshape = "box"\n'
                     'size = [0.2, 0.2, 0.2]\nxyz = [0.49, 0.11, 0.38]\n')
    assert code == EXIT_BAD_INPUT
    assert len(err.splitlines()) == 1
    assert "start configuration is in collision" in err and "'block'" in err


def test_cli_line_through_an_obstacle_is_exit_3(capsys, tmp_path):
    code, err = _cli(capsys, tmp_path, '[[obstacle]]\nname = "post"\nshape = "box"\n'
                     'size = [0.1, 0.1, 0.6]\nxyz = [0.45, 0.35, 0.3]\n')
    assert code == EXIT_INFEASIBLE
    assert len(err.splitlines()) == 1
    assert "obstacle 'post'" in err and "first contact at t = " in err


def test_cli_clearance_margin_in_json(capsys, tmp_path):
    out = tmp_path / "r.json"
    code, err = _cli(capsys, tmp_path, '[[obstacle]]\nname = "post"\nshape = "box"\n'
                     'size = [0.1, 0.1, 0.6]\nxyz = [0.55, 0.55, 0.3]\n', "--json", str(out))
    assert code == 0, err
    doc = json.loads(out.read_text())
    (m,) = [m for m in doc["result"]["margins"] if m["quantity"] == "clearance"]
    assert len(m["bodies"]) == 2 and m["limit"] == 0.01 and m["margin"] > 0
    assert doc["inputs"]["scene"]["obstacles"][0]["name"] == "post"


# ---------------------------------------------------------------- sequences


def _sequence_plan(tmp_path, segments: str, *extra):
    from planner.api import build_plan

    f = tmp_path / "seq.toml"
    f.write_text(segments)
    return build_plan("ur5", config=str(f), **dict(extra))


SEGMENTS = """
[[segment]]
goal_q = [0.5, -1.3, 1.3, -1.5708, -1.5708, 0.25]
stop = false
[[segment]]
name = "shelf"
goal_q = [1.0, -1.0, 1.0, -1.5708, -1.5708, 0.5]
"""


def test_sequence_total_is_the_sum_of_its_segments(tmp_path):
    plan = _sequence_plan(tmp_path, SEGMENTS)
    p = plan.problem
    assert p.shape_bounds and len(p.shape_bounds) == 1
    ref = p.reference(1.3, (1.7,))
    times = ref.line.segment_durations
    assert len(times) == 2 and times.sum() == pytest.approx(1.3, abs=1e-12)
    assert ref.duration == pytest.approx(1.3, abs=1e-12)
    # the weight moves time between the segments, the total stays
    assert p.reference(1.3, (0.5,)).line.segment_durations[0] < times[0]


def test_velocity_is_continuous_through_a_via_point(tmp_path):
    plan = _sequence_plan(tmp_path, SEGMENTS)
    motion = plan.problem.reference(1.0, (1.0,)).line
    t1 = motion.starts[1]
    for d in (0, 1, 2):
        before, after = motion.evaluate(t1 - 1e-9, d), motion.evaluate(t1 + 1e-9, d)
        assert np.allclose(before, after, atol=1e-5), d
    v = motion.evaluate(t1, 1)
    assert np.linalg.norm(v[:3]) > 0.1  # it passes through, it does not stop
    assert np.allclose(motion.evaluate(motion.duration, 1), 0.0)  # the last one stops


def test_sequence_plan_reports_each_segment(tmp_path, capsys):
    f = tmp_path / "seq.toml"
    f.write_text("[search]\nt_max = 4.0\n" + SEGMENTS)
    out = tmp_path / "r.json"
    code = main(["--robot", "ur5", "--config", str(f), *TINY, "--json", str(out)])
    assert code == 0, capsys.readouterr().err
    text = capsys.readouterr().out
    assert "segments: 2, total" in text
    doc = json.loads(out.read_text())
    segs = doc["inputs"]["timing"]["segments"]
    assert [s["stop"] for s in segs] == [False, True] and segs[1]["label"] == "shelf"
    assert sum(s["duration_s"] for s in segs) == pytest.approx(doc["result"]["t_f"], abs=1e-9)


def test_via_point(tmp_path):
    from planner.api import build_plan

    plan = build_plan("ur5", via=[0.45, 0.45, 0.45])
    wps = plan.problem.waypoints
    assert [w.stop for w in wps] == [False, True]
    assert np.allclose(wps[0].pose.translation, [0.45, 0.45, 0.45])


@pytest.mark.parametrize("segments, words", [
    ('[[segment]]\ngoal_q = [0.5, -1.3, 1.3, -1.5708, -1.5708, 0.25]\npath = "joint"\n'
     '[[segment]]\ngoal_q = [1.0, -1.0, 1.0, -1.5708, -1.5708, 0.5]\n',
     "all line or all joint segments"),
    ('[[segment]]\ngoal_q = [1.0, -1.0, 1.0, -1.5708, -1.5708, 0.5]\nstop = false\n',
     "the last segment must stop"),
    ('[[segment]]\nstop = true\n', "give goal"),
    ('[[segment]]\ngoal_q = [1.0, -1.0]\n', "goal_q needs 6 values"),
    ('[[segment]]\ngoal_q = [1.0, -1.0, 1.0, -1.5708, -1.5708, 0.5]\nspeed = 2\n',
     "unknown key 'speed'"),
])
def test_bad_segments_are_exit_2(tmp_path, capsys, segments, words):
    f = tmp_path / "seq.toml"
    f.write_text(segments)
    code = main(["--robot", "ur5", "--config", str(f), *TINY])
    err = capsys.readouterr().err.strip()
    assert code == EXIT_BAD_INPUT and len(err.splitlines()) == 1
    assert words in err, err


def test_page_and_figure_show_the_cell(tmp_path):
    from planner.output.html import Motion, render_page
    from planner.output.plots import export_plots

    result = planner_plan_with_post()
    motion = Motion.from_result(result)
    assert [o.name for o in motion.obstacles] == ["post"]
    a, b = motion.closest
    m = [m for m in result.feasibility.margins if m.quantity == "clearance"][0]
    assert np.linalg.norm(a - b) == pytest.approx(m.peak, abs=1e-6)
    assert "<html" in render_page(result.plan.problem.robot, motion)[:2000].lower()
    written = export_plots(result, tmp_path)
    assert any(p.name.endswith("-clearance.png") for p in written)


def planner_plan_with_post():
    import planner

    return planner.plan("ur5", scene=[{"name": "post", "shape": "box", "size": [0.1, 0.1, 0.6],
                                       "xyz": [0.55, 0.55, 0.3]}],
                        population=4, generations=2, elites=1)


def test_without_a_scene_the_constraints_are_those_of_before():
    from planner.api import build_plan
    from planner.evaluation.constraints import n_constraints

    p = build_plan("ur5").problem
    assert p.collision is None and p.waypoints == ()
    assert p.n_constraints == n_constraints(p.robot.nv) == 3 * p.robot.nv + 3
    assert p.shape_bounds == ()


@pytest.mark.parametrize("path", ["joint", "line"])
def test_a_stop_in_collision_before_the_goal_is_refused_naming_both_bodies(tmp_path, path):
    from planner.api import build_plan

    stop_q = [0.5, -1.3, 1.3, -1.5708, -1.5708, 0.25]
    robot = build_plan("ur5").problem.robot
    tip = robot.frame_pose(robot.q_from_dofs(np.array(stop_q))).translation
    scene = tmp_path / "scene.toml"
    scene.write_text('[[obstacle]]\nname = "crate"\nshape = "box"\nsize = [0.08, 0.08, 0.08]\n'
                     f"xyz = [{tip[0]}, {tip[1]}, {tip[2]}]\n")
    seq = tmp_path / "seq.toml"
    seq.write_text(f'[[segment]]\nname = "drop"\ngoal_q = {stop_q}\npath = "{path}"\n'
                   '[[segment]]\ngoal_q = [1.0, -1.0, 1.0, -1.5708, -1.5708, 0.5]\n'
                   f'path = "{path}"\n')
    with pytest.raises(ConfigError, match="stop 'drop'.* is in collision: .*'crate'"):
        build_plan("ur5", config=str(seq), scene=str(scene))
    seq.write_text(seq.read_text().replace("[[segment]]\nname", "[[segment]]\nstop = false\nname"))
    build_plan("ur5", config=str(seq), scene=str(scene))  # passing through: the run judges it
