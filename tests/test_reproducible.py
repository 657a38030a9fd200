"""Reproducibility: the same inputs and seed give the same T_f, bit for bit (docs/errors.md).

Bit for bit means ``==`` on the floats, never a tolerance: the GA's whole history (every
simulated motion time, in order) must repeat, in this process, in a fresh interpreter
(another hash seed), and with the population evaluated by worker processes.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from planner import build as config
from planner.run import solve
from tests.conftest import PLANAR3, planar3_spec

SMALL = {"search.population": 6, "search.generations": 3, "search.elites": 2,
         "search.t_min": 1.0, "search.t_max": 3.0}


def _solve(seed: int = 7, **kwargs):
    return solve(config.build(planar3_spec(**SMALL, **{"search.seed": seed})), **kwargs)


@pytest.fixture(scope="module")
def reference_run():
    return _solve()


def test_same_seed_same_history_in_one_process(reference_run):
    again = _solve()
    assert again.search.best_duration == reference_run.search.best_duration
    assert again.search.evaluated == reference_run.search.evaluated
    assert (again.rollout.tau == reference_run.rollout.tau).all()


def test_the_seed_drives_the_search(reference_run):
    other = _solve(seed=8)
    assert other.search.evaluated != reference_run.search.evaluated


def test_parallel_evaluation_gives_the_serial_history(reference_run):
    par = _solve(workers=2)
    assert par.search.evaluated == reference_run.search.evaluated
    assert par.search.best_duration == reference_run.search.best_duration
    assert (par.rollout.q == reference_run.rollout.q).all()


def test_same_seed_same_t_f_in_a_fresh_interpreter(reference_run, tmp_path):
    """A separate `plan` process (another PYTHONHASHSEED, 2 worker processes) writes the
    T_f of the serial in-process run to JSON; JSON floats round-trip exactly."""
    out = tmp_path / "r.json"
    args = ["--population", "6", "--generations", "3", "--elites", "2", "--t-min", "1.0",
            "--t-max", "3.0", "--seed", "7", "--workers", "2"]
    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    res = subprocess.run([sys.executable, "-m", "planner", "--urdf", str(PLANAR3), *args,
                          "--quiet", "--json", str(out)], capture_output=True, text=True,
                         timeout=300, env=env)
    assert res.returncode == 0, res.stderr
    data = json.loads(out.read_text())
    assert data["result"]["t_f"] == reference_run.search.best_duration
    assert data["result"]["ga_t_f"] == reference_run.search.ga_best_duration


def test_solving_one_plan_twice_simulates_twice_and_gives_the_same_t_f(monkeypatch):
    """The evaluator is made per solve: the second call runs its own simulations (the
    same number), reports its own wall time, and finds the same T_f bit for bit; the
    plan and its problem are not changed by a solve."""
    import dataclasses

    from planner.evaluation import evaluator as evaluator_module

    plan = config.build(planar3_spec(**{"search.population": 6, "search.generations": 3,
                                        "search.elites": 1, "search.seed": 5}))
    ran = []
    real = evaluator_module.simulate_batch

    def counting(controller, references, *args, **kwargs):
        ran.append(len(references))
        return real(controller, references, *args, **kwargs)

    monkeypatch.setattr(evaluator_module, "simulate_batch", counting)
    first = solve(plan)
    n_first, ran[:] = sum(ran), []
    second = solve(plan)
    assert second.t_f.hex() == first.t_f.hex()
    assert second.simulations == first.simulations == n_first == sum(ran) > 0
    assert second.wall_time_s > 0 and first.wall_time_s > 0
    assert second.search.evaluated == first.search.evaluated
    with pytest.raises(dataclasses.FrozenInstanceError):
        plan.problem.order = 3  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        plan.notes = ()  # type: ignore[misc]
