"""``--check-robust`` of a user's joint trajectory file (issue 25, docs/robustness.md):
the file forms read back, bad files as one line and exit 2, and the trajectory followed
by the controller against the plan it was sampled from."""

from __future__ import annotations

import json

import numpy as np
import pytest

from planner.api import build_plan
from planner.cli.plan import main
from planner.output.trajectory_file import TrajectoryFile, read_trajectory
from planner.run import check_robust, solve

DOFS = ("joint1", "joint2", "joint3")
FIXED = {"order": 5, "samples": 1, "viscous": 0.0}  # one plant: the nominal model
T = 1.9  # [s] the reference duration the trajectories are sampled from


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """planar3's quick plan written as CSV, ROS JSON and an action goal."""
    folder = tmp_path_factory.mktemp("traj")
    result = solve(build_plan("planar3", order=5, population=6, generations=2, seed=3))
    paths = {}
    for suffix in (".csv", ".json", ".yaml"):
        paths[suffix] = folder / f"motion{suffix}"
        result.write_trajectory(paths[suffix])
    return result, paths


def test_every_export_form_reads_back(exported):
    result, paths = exported
    csv = read_trajectory(paths[".csv"], DOFS)
    assert np.array_equal(csv.q, result.q) and np.array_equal(csv.v, result.v)
    assert np.array_equal(csv.t, result.t)
    ros = read_trajectory(paths[".json"], DOFS)
    assert np.array_equal(ros.q, result.q) and np.allclose(ros.t, result.t, atol=1e-9)
    goal = read_trajectory(paths[".yaml"], DOFS)  # every k-th tick up to the arrival
    assert np.array_equal(goal.q[0], result.q[0]) and len(goal.t) < len(result.t)
    assert np.all(np.isin(np.round(goal.t, 6), np.round(result.t, 6)))


def test_columns_are_taken_by_joint_name_and_velocities_are_optional(tmp_path):
    path = tmp_path / "mine.csv"
    path.write_text("t,q_joint3,q_joint1,q_joint2\n0,3,1,2\n0.5,6,4,5\n")
    traj = read_trajectory(path, DOFS)
    assert traj.v is None
    assert np.array_equal(traj.q, [[1, 2, 3], [4, 5, 6]])


@pytest.mark.parametrize("name, text, words", [
    ("a.csv", "t,q_joint1,q_joint2\n0,1,2\n1,1,2\n", "joint3' is missing"),
    ("a.csv", "t,q_joint1,q_joint2,q_joint3,q_elbow\n0,1,2,3,4\n1,1,2,3,4\n", "'elbow'"),
    ("a.csv", "t,q_joint1,q_joint2,q_joint3\n0,1,2,3\n0,1,2,3\n", "increase strictly"),
    ("a.csv", "t,q_joint1,q_joint2,q_joint3\n0.1,1,2,3\n1,1,2,3\n", "first time must be 0"),
    ("a.csv", "t,q_joint1,q_joint2,q_joint3\n0,1,2,nan\n1,1,2,3\n", "finite"),
    ("a.csv", "t,q_joint1,q_joint2,q_joint3\n0,1,2,x\n1,1,2,3\n", "numbers only"),
    ("a.csv", "t,q_joint1,q_joint2,q_joint3\n0,1,2,3\n", "at least two rows"),
    ("a.csv", "t,q_joint1,q_joint2,q_joint3\n0,1,2,3\n1,1,2\n", "columns"),
    ("a.csv", "time_s,q_joint1,q_joint2,q_joint3\n0,1,2,3\n1,1,2,3\n", "first column"),
    ("a.json", '{"points": []}', "joint_names and points"),
    ("a.json", '{"joint_names": ["joint1"], "points": [{"positions": [1]}, {}]}',
     "time_from_start"),
    ("a.json", "{not json", "not valid JSON"),
    ("a.yaml", "trajectory: [1, 2\n", "not valid YAML"),
    ("a.mcap", "", "convert a rosbag2"),
])
def test_bad_trajectory_files(tmp_path, capsys, name, text, words):
    path = tmp_path / name
    path.write_text(text)
    code = main(["--robot", "planar3", "--quiet", "--payload", "0.2", "--samples", "1",
                 "--check-robust", str(path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, err
    assert len(err) == 1 and words in err[0] and "--check-robust" in err[0]


def _sampled_reference(law: str):
    """The plan's own reference at T as a joint trajectory at the controller rate: the
    joint laws' IK path q_d(t), q̇_d(t)."""
    p = build_plan("planar3", controller="jpd", **FIXED).problem
    dt = p.settings.dt
    n = int(round(T / dt)) + 1
    feed = p.controller.feed(p.reference(T), dt, n)
    return TrajectoryFile(DOFS, np.arange(n) * dt, feed["q_d"], feed["qd_d"], "sampled")


@pytest.mark.parametrize("law, rtol", [("jpd", 1e-12), ("jtpd", 1e-6), ("osc", 1e-4)])
def test_a_sampled_reference_gives_the_plan_s_peaks(law, rtol):
    """The joint path of the plan's reference, followed as a trajectory, gives the peaks
    of the plan itself: exactly for joint PD (the Hermite spline meets the samples at
    every tick), to the IK path's accuracy for the task-space laws (osc also through the
    trajectory's velocity and classical acceleration as feed-forward, whose second
    derivative the C¹ spline only approximates between ticks)."""
    traj = _sampled_reference(law)
    plan = build_plan("planar3", controller=law, **FIXED)
    given = build_plan("planar3", controller=law, q0=list(traj.q[0]), goal_q=list(traj.q[-1]),
                       **FIXED)
    a = check_robust(plan, T)
    b = check_robust(given, trajectory=traj)
    assert b.kind == "trajectory" and b.t_f == pytest.approx(T)
    for ra, rb in zip(a.table, b.table, strict=True):
        assert (ra["joint"], ra["quantity"]) == (rb["joint"], rb["quantity"])
        if ra["quantity"].startswith("arrival"):
            continue  # errors near zero at rest: no relative figure
        assert rb["max"] == pytest.approx(ra["max"], rel=rtol, abs=1e-12), ra
    assert a.feasible == b.feasible


def test_cli_checks_a_trajectory_with_its_plot(exported, tmp_path):
    _, paths = exported
    out, figs = tmp_path / "check.json", tmp_path / "figs"
    code = main(["--robot", "planar3", "--quiet", "--payload", "0..0.5", "--samples", "2",
                 "--check-robust", str(paths[".csv"]), "--json", str(out), "--plots",
                 str(figs)])
    assert code == 0
    data = json.loads(out.read_text())
    assert data["kind"] == "trajectory" and len(data["samples"]) == 4
    effort = {r["joint"]: r for r in data["constraints"] if r["quantity"] == "effort"}
    assert effort["joint1"]["min"] <= effort["joint1"]["median"] <= effort["joint1"]["max"]
    assert (figs / "robust-torque-envelope.png").stat().st_size > 1000


def test_a_trajectory_must_start_where_the_plan_does():
    from planner.core.exceptions import ConfigError

    plan = build_plan("planar3", **FIXED)  # the task file's start
    traj = TrajectoryFile(DOFS, np.array([0.0, 1.0]), np.array([[0.1, 0.2, 0.3]] * 2), None,
                          "elsewhere.csv")
    with pytest.raises(ConfigError, match="starts elsewhere"):
        check_robust(plan, trajectory=traj)
