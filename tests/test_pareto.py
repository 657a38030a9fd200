"""Pareto fronts and bounded minima of closed-loop motions (planner.pareto)."""

import json

import numpy as np
import pytest

from planner import config, pareto
from planner.__main__ import main
from planner.exceptions import ConfigError
from planner.solve import solve

from .conftest import planar3_spec

SMALL = {"search.population": 10, "search.generations": 4, "search.t_min": 1.0,
         "search.t_max": 4.0, "search.seed": 5}


def _plan(**extra):
    return config.build(planar3_spec(**SMALL, **extra))


@pytest.fixture(scope="module")
def planar3_front():
    return pareto.front(_plan(), ("time", "energy"))


def test_every_front_point_is_a_feasible_closed_loop_motion(planar3_front):
    r = planar3_front
    assert len(r.points) >= 5
    for i in (0, r.min_time_index, len(r.points) - 1):
        res = r.point_result(i)
        assert res.is_feasible()
        assert res.arrival_time == r.points[i].arrival_time
    F = r.values
    assert np.array_equal(pareto.nondominated(F), np.arange(len(F)))


def test_min_time_end_matches_the_single_objective_minimum(planar3_front):
    single = solve(_plan()).t_f
    assert planar3_front.points[planar3_front.min_time_index].t_f == pytest.approx(
        single, rel=5e-3)


def test_hypervolume_and_nondominated_by_hand():
    F = np.array([[1.0, 2.0], [2.0, 1.0], [2.0, 2.0], [1.0, 2.0]])
    assert pareto.nondominated(F).tolist() == [0, 1]
    assert pareto.hypervolume(F[:2], [3.0, 3.0]) == pytest.approx(3.0)


def _same(a, b):
    assert [p.x for p in a.points] == [p.x for p in b.points]
    assert np.array_equal(a.values, b.values)
    assert a.hypervolume == b.hypervolume


def test_same_seed_same_front_in_processes_and_on_dask(planar3_front):
    distributed = pytest.importorskip("distributed")
    _same(pareto.front(_plan(), ("time", "energy"), workers=2), planar3_front)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, host="127.0.0.1",
        protocol="tcp://", dashboard_address=None,
    ) as cluster, distributed.Client(cluster) as client:
        on_dask = pareto.front(_plan(), ("time", "energy"), scheduler=client)
    assert on_dask.where == "dask cluster"
    _same(on_dask, planar3_front)


def test_three_objectives_with_gains_stay_within_the_budget():
    r = pareto.front(_plan(), ("time", "energy", "jerk"), optimise_gains=True)
    assert r.algorithm == "NSGA-III" and r.space.names == ["t_f", "kp_scale", "kd_scale"]
    for p in r.points:
        assert pareto.damping_figure(r.plan, p.x[2]) <= r.space.budget
    assert r.point_result(r.min_time_index).is_feasible()


def test_minimum_energy_under_a_time_bound():
    best = pareto.minimise(_plan(), "energy", bounds={"time": 2.0})
    o = best.point.objectives
    assert o.time <= 2.0 and best.result.is_feasible()
    fastest = pareto.minimise(_plan(), "time")
    assert o.energy < fastest.point.objectives.energy
    d = best.to_dict()
    assert d["result"]["minimise"]["bounds"] == {"time": 2.0}
    assert d["result"]["objectives"]["energy"] == o.energy


def test_impossible_bound_is_no_feasible_front():
    with pytest.raises(pareto.NoFeasibleFront, match="energy bound"):
        pareto.minimise(_plan(), "time", bounds={"energy": 1e-6})


def test_bad_criteria_are_input_errors():
    with pytest.raises(ConfigError, match="one to three"):
        pareto.Criteria.create(["time", "energy", "jerk", "work"])
    with pytest.raises(ConfigError, match="two or three"):
        pareto.front(_plan(), ["time"])
    with pytest.raises(ConfigError, match="positive"):
        pareto.Criteria.create(["time"], {"energy": -1.0})


def test_cli_writes_json_csv_figure_and_pages(tmp_path):
    out = tmp_path / "f.json"
    args = ["--robot", "planar3", "--pareto", "time,energy", "--population", "8",
            "--generations", "3", "--t-min", "1", "--t-max", "4", "--json", str(out),
            "--csv", str(tmp_path / "f.csv"), "--plots", str(tmp_path / "figs"),
            "--html", str(tmp_path / "f.html"), "--quiet"]
    assert main(args) == 0
    d = json.loads(out.read_text())
    assert d["pareto"]["objectives"] == ["time", "energy"] and d["pareto"]["hypervolume"] > 0
    point = d["front"][0]
    assert set(point) >= {"decision", "objectives", "active", "arrival_time"}
    rows = (tmp_path / "f.csv").read_text().splitlines()
    assert rows[0].startswith("t_f,time,arrival,energy") and len(rows) == len(d["front"]) + 1
    assert (tmp_path / "figs" / "planar3-pareto.png").stat().st_size > 0
    assert (tmp_path / "figs" / "planar3-pareto.svg").exists()
    assert (tmp_path / "f-min-time.html").exists() and (tmp_path / "f-min-energy.html").exists()


def test_cli_bad_input_exits_2(tmp_path):
    base = ["--robot", "planar3", "--quiet", "--population", "4", "--generations", "1"]
    assert main([*base, "--pareto", "time,speed"]) == 2
    assert main([*base, "--csv", str(tmp_path / "x.csv")]) == 2
    assert main([*base, "--minimise", "energy", "--pareto", "time,energy"]) == 2
