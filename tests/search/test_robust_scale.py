"""Robust minimum time at scale (issue 25, docs/robustness.md): the sample runs on worker
processes and on a dask cluster give the serial robust T_f bit for bit, and the
chance-constrained reading (``--robust-fraction``)."""

from __future__ import annotations

import numpy as np
import pytest

from planner.api import build_plan
from planner.cli.plan import main
from planner.evaluation.uncertainty import Uncertainty
from planner.run import solve_robust
from planner.search.robust import (
    allowed_failures,
    fraction_search,
    robust_search,
    sample_runner,
)
from planner.search.robust_runners import DistributedRunner

NOMINAL = 1.59  # [s] near planar3's nominal quintic T_f; the searches start here
RESOLUTION = 4e-3  # [s] coarse, to keep the tests short
QUICK = {"order": 5, "population": 8, "generations": 4, "seed": 3}


@pytest.fixture(scope="module")
def case():
    plan = build_plan("planar3", order=5, payload="0..0.4", mass_error=0.1, samples=2)
    unc = Uncertainty.from_spec(plan.spec, plan.search.seed)
    return plan, unc.draw(plan.problem.robot)


def _g(outcome):
    return [ev.feasibility.g.tolist() for ev in outcome.evaluations]


def test_allowed_failures():
    assert allowed_failures(1.0, 36) == 0
    assert allowed_failures(0.9, 10) == 1
    assert allowed_failures(0.95, 20) == 1  # 0.95 x 20 is 19 up to rounding
    assert allowed_failures(0.5, 3) == 1
    assert allowed_failures(1e-6, 8) == 7


def test_every_runner_gives_the_serial_evaluations(case):
    """The same (T_f, sample) pairs on 2 worker processes and on a dask cluster of two
    threads: the serial evaluations bit for bit, in order."""
    distributed = pytest.importorskip("distributed")
    plan, samples = case
    pairs = [(1.6, 0), (1.7, 3), (1.6, 5), (1.75, 1), (1.65, 2)]
    serial = sample_runner(plan.problem, samples)(pairs)
    with DistributedRunner(plan, samples, workers=2) as runner:
        pooled = runner(pairs)
        assert runner.calls == 1
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, host="127.0.0.1",
        protocol="tcp://", dashboard_address=None,
    ) as cluster, DistributedRunner(plan, samples, scheduler=cluster.scheduler_address) as runner:
        remote = runner(pairs)
    for a, b, c in zip(serial, pooled, remote, strict=True):
        assert a.feasibility.g.tolist() == b.feasibility.g.tolist() == c.feasibility.g.tolist()
        assert a.arrival_time == b.arrival_time == c.arrival_time
    assert len({ev.feasible for ev in serial}) == 2  # some hold, some do not


@pytest.mark.slow
def test_workers_and_dask_give_the_serial_robust_t_f(case):
    distributed = pytest.importorskip("distributed")
    plan, samples = case
    p = plan.problem
    serial = robust_search(p, samples, NOMINAL, RESOLUTION, plan.search.t_max)
    assert serial.t_f > NOMINAL  # the uncertainty costs time: the runs were distributed
    with DistributedRunner(plan, samples, workers=2) as runner:
        assert runner.where == "2 processes"
        pooled = robust_search(p, samples, NOMINAL, RESOLUTION, plan.search.t_max,
                               runner=runner)
        assert runner.calls > 0
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, host="127.0.0.1",
        protocol="tcp://", dashboard_address=None,
    ) as cluster, DistributedRunner(plan, samples, scheduler=cluster.scheduler_address) as runner:
        assert runner.where == "dask cluster"
        remote = robust_search(p, samples, NOMINAL, RESOLUTION, plan.search.t_max,
                               runner=runner)
        assert runner.calls > 0
    assert pooled.t_f == serial.t_f and remote.t_f == serial.t_f
    assert _g(pooled) == _g(serial) and _g(remote) == _g(serial)
    assert pooled.trail == serial.trail == remote.trail


def test_a_smaller_fraction_never_gives_a_larger_t_f():
    plan = build_plan("planar3", order=5, payload="0..0.2", samples=2)
    samples = Uncertainty.from_spec(plan.spec, plan.search.seed).draw(plan.problem.robot)
    p = plan.problem
    runner = sample_runner(p, samples)
    cache: dict = {}
    full = robust_search(p, samples, NOMINAL, RESOLUTION, plan.search.t_max, runner=runner,
                         cache=cache)
    S = len(samples)
    last = full.t_f
    seen = []
    for fraction in (1.0, 0.7, 0.25):  # 0, 1 and 3 of the 4 samples may fail
        out = fraction_search(p, samples, NOMINAL, full.t_f, RESOLUTION, fraction,
                              runner=runner, cache=cache)
        allowed = allowed_failures(fraction, S)
        assert out.t_f <= last
        assert NOMINAL <= out.t_f <= full.t_f
        assert out.n_feasible >= S - allowed  # at least that fraction holds there
        if out.t_f > NOMINAL:  # and the lattice point below is too short for it
            below = out.t_f - RESOLUTION
            evs = runner([(below, i) for i in range(S)])
            assert sum(not ev.feasible for ev in evs) > allowed, fraction
        last = out.t_f
        seen.append(out.t_f)
    assert seen[0] == full.t_f  # every sample must hold: the robust T_f itself
    assert seen[-1] < full.t_f  # this uncertainty has samples far apart


@pytest.mark.slow
def test_fraction_one_is_the_robust_t_f_bit_for_bit():
    default = solve_robust(build_plan("planar3", payload="0..0.3", samples=2, **QUICK))
    one = solve_robust(build_plan("planar3", payload="0..0.3", samples=2, robust_fraction=1,
                                  **QUICK))
    assert one.t_f == default.t_f and one.outcome.trail == default.outcome.trail
    assert one.outcome.all_samples_t_f is None and one.outcome.allowed == 0
    data = one.to_dict()["robust"]
    assert data["fraction"] == 1.0 and data["all_samples_t_f"] == one.t_f


@pytest.mark.slow
def test_cli_fraction_and_workers_reach_the_json(tmp_path):
    args = ["--robot", "planar3", "--population", "8", "--generations", "4", "--seed", "3",
            "--payload", "0..0.4", "--mass-error", "0.1", "--samples", "4", "--quiet"]
    a, b = tmp_path / "serial.json", tmp_path / "pooled.json"
    assert main([*args, "--robust-fraction", "0.75", "--json", str(a)]) == 0
    assert main([*args, "--robust-fraction", "0.75", "--workers", "2", "--json", str(b)]) == 0
    import json

    ra, rb = (json.loads(x.read_text())["robust"] for x in (a, b))
    assert ra["robust_t_f"] == rb["robust_t_f"]
    assert ra["fraction"] == 0.75 and ra["robust_t_f"] <= ra["all_samples_t_f"]
    assert ra["feasible_samples"] >= len(ra["samples"]) - ra["allowed_failures"]
    assert rb["where"] == "2 processes" and ra["where"] == "this process"


@pytest.mark.parametrize("value", ["0", "1.5", "-0.2", "abc"])
def test_bad_fraction_is_a_one_line_exit_2(capsys, value):
    assert main(["--robot", "planar3", "--quiet", "--payload", "0.2",
                 "--robust-fraction", value]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--robust-fraction" in err[0]


def test_robust_scheduler_is_not_a_pareto_run():
    from planner.cli import pareto_flags
    from planner.cli.plan import get_argument_parser

    args = get_argument_parser().parse_args(["--robot", "planar3",
                                             "--scheduler", "tcp://127.0.0.1:9"])
    assert pareto_flags.wanted(args) and not pareto_flags.wanted(args, robust=True)
    assert np.isfinite(NOMINAL)


def test_unreachable_scheduler_fails_before_any_work(capsys, monkeypatch):
    pytest.importorskip("distributed")
    from planner.search import parallel

    monkeypatch.setattr(parallel, "CONNECT_TIMEOUT", "1s")
    called = []
    monkeypatch.setattr("planner.run.solve", lambda *a, **k: called.append(1))
    assert main(["--robot", "planar3", "--quiet", "--payload", "0.2",
                 "--scheduler", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--scheduler" in err[0] and not called


@pytest.mark.slow
def test_a_dask_worker_process_gives_the_serial_evaluations(case):
    """As on a real cluster: the plants, the specification and the evaluations pickled
    to and from a worker process that rebuilds the plan."""
    distributed = pytest.importorskip("distributed")
    plan, samples = case
    pairs = [(1.6, 0), (1.7, 3), (1.75, 1)]
    serial = sample_runner(plan.problem, samples)(pairs)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
        protocol="tcp://", dashboard_address=None,
    ) as cluster, DistributedRunner(plan, samples, scheduler=cluster.scheduler_address) as runner:
        remote = runner(pairs)
    for a, c in zip(serial, remote, strict=True):
        assert a.feasibility.g.tolist() == c.feasibility.g.tolist()
        assert a.arrival_time == c.arrival_time


def test_api_scheduler_keyword(monkeypatch):
    pytest.importorskip("distributed")
    import planner
    from planner.core.exceptions import ConfigError
    from planner.search import parallel

    with pytest.raises(ConfigError, match="robust plan"):
        planner.plan("planar3", scheduler="tcp://127.0.0.1:9", **QUICK)
    monkeypatch.setattr(parallel, "CONNECT_TIMEOUT", "1s")
    with pytest.raises(ConfigError, match="scheduler"):
        planner.plan("planar3", scheduler="tcp://127.0.0.1:9", payload=0.2, **QUICK)
