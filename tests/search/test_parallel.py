"""Parallel evaluation gives the serial result bit for bit; the dask mapper gives the
local rows."""

import dataclasses

import numpy as np
import pytest

from planner import build as config
from planner.cli.plan import main
from planner.core.exceptions import ConfigError
from planner.evaluation.evaluator import Evaluator
from planner.run import solve
from planner.search import parallel
from tests.conftest import PLANAR3, QUICK_SEARCH, planar3_spec


def test_partition_balances_cost_deterministically():
    groups = parallel.partition([5.0, 1.0, 4.0, 2.0, 3.0], 2)
    assert groups == [[0, 1, 3], [2, 4]]
    assert parallel.partition([1.0], 4) == [[0]]
    assert sorted(i for g in parallel.partition([1.0] * 7, 3) for i in g) == list(range(7))


def test_workers_must_be_positive():
    with pytest.raises(ConfigError, match="workers"):
        parallel.check_workers(0)
    assert main(["--urdf", str(PLANAR3), "--workers", "0", "--quiet"]) == 2


def _run(workers):
    plan = config.build(planar3_spec(**QUICK_SEARCH, **{"search.seed": 7}))
    return solve(plan, workers=workers)


def test_parallel_search_is_bit_identical_to_serial():
    serial, par = _run(None), _run(2)
    assert par.search.best_duration == serial.search.best_duration
    assert par.search.evaluated == serial.search.evaluated
    assert par.search.ga_best_duration == serial.search.ga_best_duration
    assert np.array_equal(par.feasibility.g, serial.feasibility.g)
    assert np.array_equal(par.rollout.tau, serial.rollout.tau)
    assert par.simulations == serial.simulations > 0


def test_worker_pool_matches_in_process_evaluation():
    plan = config.build(planar3_spec(**QUICK_SEARCH))
    reference = Evaluator(config.build(planar3_spec(**QUICK_SEARCH)).problem)
    durations = [1.1, 2.7, 1.6, 1.1, 0.6]
    with parallel.WorkerPool(plan, 2) as pool:
        ev = Evaluator(plan.problem, pool)
        got = ev(durations)
    expected = reference.evaluate_many(durations)
    # each T_f's objective value (its arrival time; T_f + settle where it did not arrive)
    assert [f for f, _ in got] == [e.value for e in expected]
    assert [e.value for e in expected][1] == expected[1].arrival_time
    for (_, g), e in zip(got, expected, strict=True):
        assert np.array_equal(g, e.feasibility.g)
    assert ev.simulations == ev.evaluated == 4


def test_no_module_holds_run_state():
    from planner.search import points

    assert not hasattr(parallel, "_PLAN") and not hasattr(points, "_SIMULATORS")


def test_dask_local_cluster_gives_the_local_rows():
    distributed = pytest.importorskip("distributed")
    from planner import suite as compare

    overrides = {"search.population": 4, "search.generations": 2, "search.elites": 1,
                 "search.seed": 3}
    jobs = compare.make_jobs(["planar3"], [3], overrides, bounds=False)
    local = compare.run_suite(jobs, map)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, host="127.0.0.1", protocol="tcp://",
        dashboard_address=None,
    ) as cluster, distributed.Client(cluster) as client:
        remote = compare.run_suite(jobs, parallel.dask_mapper(client))
        by_address = parallel.dask_mapper(cluster.scheduler_address)
        assert by_address(abs, [-1, 2]) == [1, 2]
        by_address.client.close()

    def strip(row):
        return {k: v for k, v in dataclasses.asdict(row).items() if k != "wall_time"}

    assert [strip(r) for r in remote] == [strip(r) for r in local]
    assert local[0].status == "planned"


def test_unreachable_scheduler_is_a_clear_error(monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(parallel, "CONNECT_TIMEOUT", "1s")
    with pytest.raises(ConfigError, match="scheduler"):
        parallel.dask_mapper("tcp://127.0.0.1:9")


def test_compare_scheduler_option_reaches_the_cluster(tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")
    monkeypatch.setattr(parallel, "CONNECT_TIMEOUT", "1s")
    from planner.cli import compare

    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, host="127.0.0.1", protocol="tcp://",
        dashboard_address=None,
    ) as cluster:
        args = compare.get_argument_parser().parse_args(["--scheduler", cluster.scheduler_address])
        mapper = compare.select_mapper(args)
        assert mapper(abs, [-3, 4]) == [3, 4]
        mapper.client.close()
    args = compare.get_argument_parser().parse_args([])
    assert compare.select_mapper(args) is map
    assert compare.main(["--scheduler", "tcp://127.0.0.1:9", "--robots", "planar3",
                         "--out", str(tmp_path / "out"), "--quiet"]) == 2
