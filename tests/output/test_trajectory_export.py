"""Joint-trajectory exports (--trajectory FILE.csv / FILE.json), read back against the
result; the accelerations checked against the simulated velocities and inverse dynamics."""

from __future__ import annotations

import csv
import json

import numpy as np
import pinocchio as pin
import pytest

import planner
from planner.cli.plan import main as plan_main
from planner.core.exceptions import ConfigError
from planner.output import trajectory as tx
from tests.conftest import PLANAR3

QUICK = {"population": 8, "generations": 4, "elites": 2, "t_min": 1.0, "t_max": 3.0}
POINT_FIELDS = {"positions", "velocities", "accelerations", "effort", "time_from_start"}


@pytest.fixture(scope="module")
def result():
    return planner.plan(PLANAR3, order=5, **QUICK)


def read_csv(path):
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def test_csv_reads_back_as_the_result(result, tmp_path):
    path = tmp_path / "traj.csv"
    result.write_trajectory(path)
    header, table = read_csv(path)
    names = result.joint_names
    n = len(names)
    assert header == (
        ["t [s]"] + [f"q_{j} [rad]" for j in names] + [f"qd_{j} [rad/s]" for j in names]
        + [f"qdd_{j} [rad/s^2]" for j in names] + [f"tau_{j} [N*m]" for j in names]
    )
    assert table.shape == (len(result.t), 1 + 4 * n)
    rate = result.plan.problem.settings.rate
    np.testing.assert_array_equal(table[:, 0], result.t)
    np.testing.assert_allclose(table[:, 0], np.arange(len(result.t)) / rate, rtol=0, atol=1e-12)
    assert table[-1, 0] == pytest.approx(result.t_f + result.plan.problem.settings.settle,
                                         abs=1.0 / rate)
    # full precision: the numbers come back bit for bit
    np.testing.assert_array_equal(table[:, 1:1 + n], result.q)
    np.testing.assert_array_equal(table[:, 1 + n:1 + 2 * n], result.v)
    np.testing.assert_array_equal(table[:, 1 + 3 * n:], result.tau)
    np.testing.assert_array_equal(table[:, 1 + 2 * n:1 + 3 * n], tx.accelerations(result))


def test_ros_json_reads_back_as_the_result(result, tmp_path):
    path = tmp_path / "traj.json"
    result.write_trajectory(path)
    msg = json.loads(path.read_text())
    assert set(msg) == {"header", "joint_names", "points"}
    assert msg["header"] == {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}
    assert msg["joint_names"] == list(result.joint_names)
    points = msg["points"]
    assert len(points) == len(result.t)
    rate = result.plan.problem.settings.rate
    a = tx.accelerations(result)
    for k in (0, 1, len(points) // 2, len(points) - 1):
        p = points[k]
        assert set(p) == POINT_FIELDS
        assert p["positions"] == result.q[k].tolist()
        assert p["velocities"] == result.v[k].tolist()
        assert p["effort"] == result.tau[k].tolist()
        assert p["accelerations"] == a[k].tolist()
        d = p["time_from_start"]
        assert 0 <= d["nanosec"] < 1_000_000_000
        assert d["sec"] * 10**9 + d["nanosec"] == round(k * 1e9 / rate)
    times = [p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"]
             for p in points]
    np.testing.assert_allclose(times, result.t, rtol=0, atol=1e-9)
    assert all(np.diff(times) > 0)


def test_accelerations_are_the_simulated_ones(result):
    """q̈ is ABA at the tick: inverse dynamics of (q, q̇, q̈) gives back τ; with Heun (the default) the
    forward difference of v is the period's mean acceleration, within O(dt) of it; with
    Euler and one substep, v[k+1] = v[k] + dt ABA(q_k, v_k, tau_k): the difference
    itself."""
    problem = result.plan.problem
    assert problem.settings.integrator == "heun"
    a = tx.accelerations(result)
    fd = np.diff(result.v, axis=0) * problem.settings.rate
    assert np.abs(a[:-1] - fd).max() < 0.02 * np.abs(fd).max()  # measured: 0.007
    robot = problem.robot
    data = robot.model.createData()
    for k in (0, len(a) // 3, len(a) - 1):
        q = robot.q_from_dofs(result.q[k])
        tau = pin.rnea(robot.model, data, q, result.v[k], a[k])
        np.testing.assert_allclose(tau, result.tau[k], rtol=1e-9, atol=1e-9)
    assert np.abs(a).max() > 0.1  # the arm does accelerate
    euler = planner.plan(PLANAR3, order=5, integrator="euler", **QUICK)
    assert euler.plan.problem.settings.substeps == 1
    a = tx.accelerations(euler)
    fd = np.diff(euler.v, axis=0) * problem.settings.rate
    np.testing.assert_allclose(a[:-1], fd, rtol=1e-9, atol=1e-9 * np.abs(fd).max())


def test_cli_writes_both_forms_matching_the_json_result(tmp_path, capsys):
    argv = ["--urdf", str(PLANAR3), "--order", "5", "--json", str(tmp_path / "r.json"),
            "--trajectory", str(tmp_path / "t.csv")]
    for key, value in QUICK.items():
        argv += [f"--{key.replace('_', '-')}", str(value)]
    assert plan_main(argv) == 0
    assert f"wrote {tmp_path / 't.csv'}" in capsys.readouterr().err
    series = json.loads((tmp_path / "r.json").read_text())["series"]
    _, table = read_csv(tmp_path / "t.csv")
    np.testing.assert_array_equal(table[:, 0], series["t"])
    np.testing.assert_array_equal(table[:, 1:4], series["q"])
    np.testing.assert_array_equal(table[:, 10:13], series["tau"])


@pytest.mark.parametrize("name", ["traj.txt", "traj"])
def test_other_suffixes_are_refused_before_planning(name, tmp_path, capsys):
    code = plan_main(["--urdf", str(PLANAR3), "--trajectory", str(tmp_path / name)])
    assert code == 2
    err = capsys.readouterr().err
    assert "--trajectory" in err and ".csv, .json, .mcap, .db3 or .yaml" in err
    assert len(err.strip().splitlines()) == 1
    with pytest.raises(ConfigError, match=r"\.csv, \.json, \.mcap, \.db3 or \.yaml"):
        tx.trajectory_format(name)


def test_a_failed_write_leaves_the_earlier_file(result, tmp_path, monkeypatch):
    path = tmp_path / "traj.json"
    path.write_text("earlier\n")

    def full(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("planner.core.io.os.fsync", full)
    with pytest.raises(ConfigError, match="left unchanged"):
        result.write_trajectory(path)
    assert path.read_text() == "earlier\n"
    assert [p.name for p in tmp_path.iterdir()] == ["traj.json"]
