"""Pareto fronts and bounded minima of closed-loop motions (planner.search.pareto)."""

import json

import numpy as np
import pytest

from planner import build as config
from planner import run
from planner.cli.plan import main
from planner.core.exceptions import ConfigError
from planner.output.front import csv_text as front_csv
from planner.output.pareto import point_result
from planner.reference.timing import shape_bounds
from planner.run import solve
from planner.search import pareto, points
from tests.conftest import planar3_spec

SMALL = {"search.population": 10, "search.generations": 4, "search.t_min": 1.0,
         "search.t_max": 4.0, "search.seed": 5}


def _plan(**extra):
    return config.build(planar3_spec(**SMALL, **extra))


@pytest.fixture(scope="module")
def planar3_front():
    return run.front(_plan(), ("time", "energy"))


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
    # default --objective arrival: "time" is the arrival time, as plan minimises it
    single = solve(_plan())
    end = planar3_front.points[planar3_front.min_time_index]
    assert end.objectives.time == end.arrival_time
    assert end.objectives.time == pytest.approx(single.arrival_time, rel=5e-3)


def test_time_is_t_f_under_the_reference_objective():
    r = run.front(_plan(**{"search.objective": "reference"}), ("time", "energy"))
    for p in r.points:
        assert p.objectives.time == p.t_f != p.arrival_time
    assert r.points[r.min_time_index].t_f == min(p.t_f for p in r.points)
    single = solve(_plan(**{"search.objective": "reference"})).t_f
    assert r.points[r.min_time_index].t_f == pytest.approx(single, rel=5e-3)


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
    _same(run.front(_plan(), ("time", "energy"), workers=2), planar3_front)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, host="127.0.0.1",
        protocol="tcp://", dashboard_address=None,
    ) as cluster, distributed.Client(cluster) as client:
        on_dask = run.front(_plan(), ("time", "energy"), scheduler=client)
    assert on_dask.where == "dask cluster"
    _same(on_dask, planar3_front)


def test_three_objectives_with_gains_stay_within_the_budget():
    r = run.front(_plan(), ("time", "energy", "jerk"), optimise_gains=True)
    assert r.algorithm == "NSGA-III" and r.space.names == ["t_f", "kp_scale", "kd_scale"]
    for p in r.points:
        assert points.damping_figure(r.plan, p.x[2]) <= r.space.budget
    assert r.point_result(r.min_time_index).is_feasible()


def test_minimum_energy_under_a_time_bound():
    # time is the arrival time (default objective): the fastest arrives at about 2.46 s
    best = run.minimise(_plan(), "energy", bounds={"time": 2.8})
    o = best.point.objectives
    assert o.time == o.arrival <= 2.8 and best.result.is_feasible()
    fastest = run.minimise(_plan(), "time")
    assert o.energy < fastest.point.objectives.energy
    d = best.to_dict()
    assert d["result"]["minimise"]["bounds"] == {"time": 2.8}
    assert d["result"]["objectives"]["energy"] == o.energy
    # the summary names the criterion that chose T_f, not the default search's objective
    head = best.summary().splitlines()
    assert f"minimised energy; {best.polish_steps} polish simulations" in head[1]
    assert "objective arrival" not in head[1] and "(minimised;" not in head[3]


def test_impossible_bound_is_no_feasible_front():
    with pytest.raises(pareto.NoFeasibleFront, match="energy bound"):
        run.minimise(_plan(), "time", bounds={"energy": 1e-6})


def test_bad_criteria_are_input_errors():
    with pytest.raises(ConfigError, match="one to three"):
        pareto.Criteria.create(["time", "energy", "jerk", "work"])
    with pytest.raises(ConfigError, match="two or three"):
        run.front(_plan(), ["time"])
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


# ---------------------------------------------------------------- topp: shape parameters
def _topp(**extra):
    return config.build(planar3_spec(**{**SMALL, "task.timing": "topp", **extra}))


@pytest.fixture(scope="module")
def topp_front():
    return run.front(_topp(), ("time", "energy"))


def test_topp_front_has_the_shape_in_its_decision_vector(topp_front):
    r = topp_front
    lo, hi = shape_bounds("topp")[0]
    assert r.space.names == ["t_f", "smoothing"] and r.space.n_shape == 1
    assert len(r.points) >= 3
    for p in r.points:
        assert lo <= r.space.shape(p.x)[0] <= hi
        d = p.to_dict(r.space)
        assert d["decision"] == {"t_f": p.x[0], "smoothing": p.x[1]}
        assert d["shape"] == {"smoothing": p.x[1]}
    for i in {0, r.min_time_index, len(r.points) - 1}:
        res = r.point_result(i)
        assert res.is_feasible() and res.shape == r.space.shape(r.points[i].x)
        assert res.arrival_time == r.points[i].arrival_time
        assert res.timing()["parameters"] == {"smoothing": r.points[i].x[1]}
    assert front_csv(r).splitlines()[0].startswith("t_f,smoothing,time,arrival")
    assert r.to_dict()["inputs"]["timing"] == "topp"


def test_topp_shape_reaches_the_simulated_reference(topp_front):
    r = topp_front
    t_f = 3.0
    a, b = points.PointSimulator(r.plan, r.space).run([(t_f, 0.01), (t_f, 0.25)])
    assert a.objectives.energy != b.objectives.energy
    za = point_result(r.plan, r.space, (t_f, 0.01)).z_d
    zb = point_result(r.plan, r.space, (t_f, 0.25)).z_d
    assert za.shape == zb.shape and not np.allclose(za, zb)


def test_topp_min_time_end_is_polished_at_its_shape():
    # --objective reference: time is T_f and the polish bisects it at the end's shape
    plan = _topp(**{"search.objective": "reference"})
    r = run.front(plan, ("time", "energy"))
    end = r.points[r.min_time_index]
    t_f, shape = end.x[0], r.space.shape(end.x)
    same = [ev for ev in r.evaluated if r.space.shape(ev.x) == shape]
    below = [ev.x[0] for ev in same if ev.x[0] < t_f and not ev.limits_hold]
    assert below and t_f - max(below) <= plan.search.polish_resolution
    faster, = points.PointSimulator(plan, r.space).run([(t_f * (1 - 5e-3), *shape)])
    assert not faster.limits_hold


@pytest.mark.slow
def test_topp_min_time_end_matches_the_single_objective_minimum():
    # default search settings (population 20, 20 generations): about 20 s
    spec = planar3_spec(**{"task.timing": "topp"})
    r = run.front(config.build(spec), ("time", "energy"))
    single = solve(config.build(spec))
    assert r.points[r.min_time_index].objectives.time == pytest.approx(
        single.arrival_time, rel=5e-3)


def test_topp_front_is_reproducible_with_its_seed(topp_front):
    _same(run.front(_topp(), ("time", "energy")), topp_front)
    _same(run.front(_topp(), ("time", "energy"), workers=2), topp_front)
    other = run.front(_topp(**{"search.seed": 6}), ("time", "energy"))
    assert [p.x for p in other.points] != [p.x for p in topp_front.points]


def test_topp_front_is_the_same_on_dask(topp_front):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, host="127.0.0.1",
        protocol="tcp://", dashboard_address=None,
    ) as cluster, distributed.Client(cluster) as client:
        on_dask = run.front(_topp(), ("time", "energy"), scheduler=client)
    _same(on_dask, topp_front)


def test_cli_topp_front_writes_the_shape(tmp_path):
    out = tmp_path / "f.json"
    args = ["--robot", "planar3", "--pareto", "time,energy", "--timing", "topp",
            "--population", "8", "--generations", "3", "--t-min", "1", "--t-max", "4",
            "--json", str(out), "--csv", str(tmp_path / "f.csv"),
            "--html", str(tmp_path / "f.html"), "--quiet"]
    assert main(args) == 0
    assert (tmp_path / "f-min-time.html").exists() and (tmp_path / "f-min-energy.html").exists()
    d = json.loads(out.read_text())
    names = [v["name"] for v in d["pareto"]["decision_variables"]]
    assert names == ["t_f", "smoothing"]
    assert all(set(p["decision"]) == {"t_f", "smoothing"} for p in d["front"])
    rows = (tmp_path / "f.csv").read_text().splitlines()
    assert rows[0].startswith("t_f,smoothing,")
