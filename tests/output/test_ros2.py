"""ROS 2 outputs (--trajectory FILE.mcap/.db3/.yaml) read back with rosbags' reader and
deserialiser (and yaml.safe_load for the goal), every field compared with the plan; the
JSON layout of --trajectory FILE.json checked against rosbags' message definitions."""

from __future__ import annotations

import builtins
import json
import os

import numpy as np
import pytest
import yaml

import planner
from planner.cli.plan import main as plan_main
from planner.core.exceptions import ConfigError
from planner.output import ros2
from planner.output import trajectory as tx
from tests.conftest import PLANAR3

pytest.importorskip("rosbags")
from rosbags.rosbag2 import Reader  # noqa: E402
from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402

QUICK = {"population": 8, "generations": 4, "elites": 2, "t_min": 1.0, "t_max": 3.0}


@pytest.fixture(scope="module")
def result():
    return planner.plan(PLANAR3, order=5, **QUICK)


@pytest.fixture(scope="module")
def typestore():
    ts = get_typestore(Stores.ROS2_HUMBLE)
    for name, text in ros2.CONTROL_MSGS.items():
        ts.register(get_types_from_msg(text, name))
    return ts


def read_bag(path, typestore):
    out: dict[str, list] = {}
    with Reader(path) as reader:
        for conn, stamp, raw in reader.messages():
            out.setdefault(conn.topic, []).append(
                (conn.msgtype, stamp, typestore.deserialize_cdr(raw, conn.msgtype)))
    return out


@pytest.mark.parametrize("suffix", [".mcap", ".db3"])
def test_bag_reads_back_as_the_plan(result, typestore, tmp_path, suffix):
    path = tmp_path / f"motion{suffix}"
    result.write_trajectory(path)
    assert path.is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]  # nothing left beside
    topics = read_bag(path, typestore)
    assert set(topics) == {ros2.TRAJECTORY_TOPIC, ros2.JOINT_STATE_TOPIC}

    (msgtype, stamp, plan), = topics[ros2.TRAJECTORY_TOPIC]
    assert msgtype == "trajectory_msgs/msg/JointTrajectory" and stamp == 0
    traj = tx.joint_trajectory(result)
    rate = result.plan.problem.settings.rate
    assert plan.joint_names == list(result.joint_names)
    assert (plan.header.stamp.sec, plan.header.stamp.nanosec, plan.header.frame_id) == (0, 0, "")
    assert len(plan.points) == len(result.t)
    for k in (0, 1, len(result.t) // 2, len(result.t) - 1):
        p = plan.points[k]
        np.testing.assert_array_equal(p.positions, result.q[k])
        np.testing.assert_array_equal(p.velocities, result.v[k])
        np.testing.assert_array_equal(p.accelerations, traj.a[k])
        np.testing.assert_array_equal(p.effort, result.tau[k])
        ns = p.time_from_start.sec * 10**9 + p.time_from_start.nanosec
        assert ns == round(k * 1e9 / rate)
    np.testing.assert_array_equal(np.array([p.positions for p in plan.points]), result.q)
    np.testing.assert_array_equal(np.array([p.effort for p in plan.points]), result.tau)

    states = topics[ros2.JOINT_STATE_TOPIC]
    assert len(states) == len(result.t)
    stamps = np.array([s for _, s, _ in states])
    np.testing.assert_array_equal(stamps, np.round(np.arange(len(result.t)) * 1e9 / rate))
    for msgtype, stamp, js in states:
        assert msgtype == "sensor_msgs/msg/JointState"
        assert js.header.stamp.sec * 10**9 + js.header.stamp.nanosec == stamp
        assert js.name == list(result.joint_names)
    np.testing.assert_array_equal(np.array([js.position for *_, js in states]), result.q)
    np.testing.assert_array_equal(np.array([js.velocity for *_, js in states]), result.v)
    np.testing.assert_array_equal(np.array([js.effort for *_, js in states]), result.tau)


def build(typestore, typename, value):
    """The rosbags message of ``typename`` from plain data: every field name must be a
    field of the registered type, and every value of its type, or this fails."""
    _, fields = typestore.fielddefs[typename]
    assert set(value) <= {name for name, _ in fields}, (typename, set(value))
    kwargs = {}
    for name, (kind, detail) in fields:
        if name not in value:
            kwargs[name] = default(typestore, kind, detail)
            continue
        kwargs[name] = convert(typestore, kind, detail, value[name])
    return typestore.types[typename](**kwargs)


def convert(typestore, kind, detail, v):
    if kind.name == "NAME":
        assert isinstance(v, dict)
        return build(typestore, detail, v)
    if kind.name == "BASE":
        base = detail[0]
        if base == "string":
            assert isinstance(v, str)
        elif base.startswith(("int", "uint")):
            assert isinstance(v, int) and not isinstance(v, bool)
        elif base.startswith("float"):
            assert isinstance(v, float)
        return v
    assert kind.name == "SEQUENCE" and isinstance(v, list)
    (ekind, edetail), _ = detail
    if ekind.name == "BASE" and edetail[0].startswith("float"):
        assert all(isinstance(x, float) for x in v)
        return np.array(v, dtype=np.float64)
    return [convert(typestore, ekind, edetail, x) for x in v]


def default(typestore, kind, detail):
    if kind.name == "NAME":
        return build(typestore, detail, {})
    if kind.name == "SEQUENCE":
        (ekind, edetail), _ = detail
        floats = ekind.name == "BASE" and edetail[0].startswith("float")
        return np.array([], dtype=np.float64) if floats else []
    return "" if detail[0] == "string" else 0


def test_goal_yaml_is_a_follow_joint_trajectory_goal_of_the_plan(result, typestore, tmp_path):
    path = tmp_path / "goal.yaml"
    result.write_trajectory(path)
    goal = yaml.safe_load(path.read_text())
    name = "control_msgs/action/FollowJointTrajectory_Goal"
    msg = build(typestore, name, goal)  # every field and type as the message's
    again = typestore.deserialize_cdr(typestore.serialize_cdr(msg, name), name)
    assert again.trajectory.joint_names == list(result.joint_names)

    traj = tx.joint_trajectory(result)
    rate = result.plan.problem.settings.rate
    points = goal["trajectory"]["points"]
    ticks = [round((p["time_from_start"]["sec"] * 10**9 + p["time_from_start"]["nanosec"])
                   * rate / 1e9) for p in points]
    assert ticks[0] == 0 and all(b - a == 10 for a, b in zip(ticks[:-2], ticks[1:-1],
                                                              strict=True))
    arrival_tick = round(result.arrival_time * rate)
    assert ticks[-1] == arrival_tick and 0 < ticks[-1] - ticks[-2] <= 10
    for p, k in zip(points, ticks, strict=True):
        assert p["positions"] == result.q[k].tolist()
        assert p["velocities"] == result.v[k].tolist()
        assert p["accelerations"] == traj.a[k].tolist()
        assert "effort" not in p
    settle = result.plan.problem.settings.settle
    slack = goal["goal_time_tolerance"]
    assert slack["sec"] + slack["nanosec"] * 1e-9 == pytest.approx(
        result.t_f + settle - result.arrival_time, abs=1e-9)
    tol = result.plan.problem.arrival
    assert [g["name"] for g in goal["goal_tolerance"]] == list(result.joint_names)
    assert all(g["velocity"] == tol.velocity for g in goal["goal_tolerance"])
    assert all(g["acceleration"] == 0.0 for g in goal["goal_tolerance"])
    assert goal["path_tolerance"] == []

    # Every joint off by its tolerance, in any sign pattern: the end effector stays
    # within the arrival tolerances of where the last point puts it (to first order,
    # so within a little more than them).
    robot = result.plan.problem.robot
    task = result.plan.problem.task
    q_last = result.q[arrival_tick]
    d = np.array([g["position"] for g in goal["goal_tolerance"]])
    assert np.all(d > 0)
    here = robot.frame_pose(robot.q_from_dofs(q_last))
    worst = 0.0
    for signs in np.array(np.meshgrid(*[[-1, 1]] * len(d))).T.reshape(-1, len(d)):
        there = robot.frame_pose(robot.q_from_dofs(q_last + signs * d))
        e_p, e_r = task.split_error(there, here)
        worst = max(worst, e_p / tol.position, e_r / tol.orientation)
    assert 0.5 < worst <= 1.01  # tight (not needlessly small) and safe


def test_goal_tolerance_is_first_order_exact_on_one_joint(result):
    # Moving one joint alone by n times its tolerance moves the frame by the tolerance
    # of the binding component (to first order): checked against a finite difference.
    robot, task = result.plan.problem.robot, result.plan.problem.task
    tol = result.plan.problem.arrival
    q = result.q[-1]
    d = ros2.joint_tolerances(result, q)
    n = len(d)
    here = robot.frame_pose(robot.q_from_dofs(q))
    for i in range(n):
        dq = np.zeros(n)
        dq[i] = 1e-3 * n * d[i]
        e_p, e_r = task.split_error(robot.frame_pose(robot.q_from_dofs(q + dq)), here)
        assert max(e_p / tol.position, e_r / tol.orientation) == pytest.approx(1e-3, rel=1e-3)


def test_json_layout_is_the_message_definition(result, typestore, tmp_path):
    path = tmp_path / "traj.json"
    result.write_trajectory(path)
    data = json.loads(path.read_text())
    msg = build(typestore, "trajectory_msgs/msg/JointTrajectory", data)
    # every field present, in the definition's order, at every level
    names = [n for n, _ in typestore.fielddefs["trajectory_msgs/msg/JointTrajectory"][1]]
    assert list(data) == names
    point_names = [n for n, _ in
                   typestore.fielddefs["trajectory_msgs/msg/JointTrajectoryPoint"][1]]
    assert all(list(p) == point_names for p in data["points"])
    assert list(data["points"][0]["time_from_start"]) == [
        n for n, _ in typestore.fielddefs["builtin_interfaces/msg/Duration"][1]]
    assert list(data["header"]) == [n for n, _ in typestore.fielddefs["std_msgs/msg/Header"][1]]
    np.testing.assert_array_equal(np.array([p.positions for p in msg.points]), result.q)


def test_a_missing_rosbags_is_one_line_naming_the_extra(tmp_path, capsys, monkeypatch):
    real = builtins.__import__

    def no_rosbags(name, *args, **kwargs):
        if name.startswith("rosbags"):
            raise ImportError(name)
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_rosbags)
    for suffix in (".mcap", ".db3"):
        code = plan_main(["--urdf", str(PLANAR3), "--trajectory", str(tmp_path / f"m{suffix}")])
        err = capsys.readouterr().err
        assert code == 2
        assert err.count("\n") == 1 and 'pip install "cl-planner[ros]"' in err
    assert list(tmp_path.iterdir()) == []


def test_a_failed_bag_write_leaves_the_earlier_file(result, tmp_path, monkeypatch):
    path = tmp_path / "motion.mcap"
    path.write_bytes(b"earlier")
    from rosbags.typesys.store import Typestore

    calls = {"n": 0}
    real = Typestore.serialize_cdr

    def failing(self, message, typename, *a, **k):
        calls["n"] += 1
        if calls["n"] > 100:
            raise OSError(28, "No space left on device")
        return real(self, message, typename, *a, **k)

    monkeypatch.setattr(Typestore, "serialize_cdr", failing)
    with pytest.raises(ConfigError, match="left unchanged"):
        result.write_trajectory(path)
    assert path.read_bytes() == b"earlier"
    assert sorted(os.listdir(tmp_path)) == ["motion.mcap"]
