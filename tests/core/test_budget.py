"""The resource budget: absurd options are refused before any allocation or simulation,
the worker count is capped at what can be used, and the GA's duplicate test needs no
population-by-population matrix."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from planner import build as config
from planner.cli.plan import main
from planner.core import budget
from planner.core.exceptions import EXIT_BAD_INPUT, ConfigError
from planner.search.ga import has_earlier_twin, has_twin
from planner.spec import config as spec_config
from planner.spec.defaults import DEFAULTS
from tests.conftest import plan_refuses, planar3_spec, subprocess_env


def _one_error_line(capsys, *argv: str) -> str:
    return plan_refuses(capsys, ["--robot", "planar3", "--quiet", *argv])


@pytest.mark.parametrize(
    ("argv", "named", "limit"),
    [
        (["--t-max", "1e6"], "--t-max", "1e+07"),
        (["--rate", "1e9"], "--rate", "1e+07"),
        (["--settle", "1e5"], "--settle", "1e+07"),
        (["--t-max", "1e300"], "--t-max", "1e+07"),
        (["--substeps", "1000000"], "--substeps", "1e+08"),
        (["--population", "100000"], "--population", "2 GiB"),
    ],
)
def test_beyond_budget_is_refused_with_the_option_and_the_limit(capsys, argv, named, limit):
    line = _one_error_line(capsys, *argv)
    assert named in line and limit in line and "budget" in line


def test_budget_is_checked_before_simulating(monkeypatch):
    """The plan is refused in config.build: no PlanningProblem, no rollout exists yet."""
    from planner.evaluation import problem

    def no_problem(*args, **kwargs):  # pragma: no cover - must not be reached
        raise AssertionError("a problem was built before the budget check")

    monkeypatch.setattr(config, "PlanningProblem", no_problem)
    monkeypatch.setattr(problem.PlanningProblem, "rollout", no_problem)
    with pytest.raises(ConfigError, match="t_max = 1e\\+06 s .* budget"):
        config.build(planar3_spec(**{"search.t_max": 1e6}))


def test_estimate_counts_population_ticks_and_values():
    cost = budget.estimate(5.0, 1.0, 1000.0, 2, 20, nq=3, nv=3, m=3)
    assert cost["ticks"] == 6001
    assert cost["steps"] == 12002
    assert cost["series"] == 6001 * 20 * budget.values_per_tick(3, 3, 3) * 8
    # An absurd value gives inf, never an OverflowError.
    assert budget.estimate(1e308, 1e308, 1e308, 1, 2, 3, 3, 3)["series"] == float("inf")


def test_default_tasks_are_far_within_budget():
    for name in ("planar3", "ur5", "panda"):
        spec = spec_config.load_toml(spec_config.task_file(name))
        s = {**DEFAULTS, **spec}
        cost = budget.estimate(s["search.t_max"], s["simulation.settle"],
                               s["controller.rate"], s["simulation.substeps"],
                               s["search.population"], 7, 7, 6)
        assert cost["series"] < budget.MAX_SERIES_BYTES / 20
        assert cost["ticks"] < budget.MAX_TICKS / 100


def test_refusal_is_fast_in_a_real_process(tmp_path):
    """The original failure: 60 s and 15.7 GB before a MemoryError. Now exit 2 at once
    (the deadline is generous: this checks the outcome, not the speed)."""
    proc = subprocess.run(
        [sys.executable, "-m", "planner", "--robot", "planar3", "--t-max", "1e6"],
        capture_output=True, text=True, timeout=60, cwd=tmp_path, env=subprocess_env(),
    )
    assert proc.returncode == EXIT_BAD_INPUT
    assert "budget" in proc.stderr and "Traceback" not in proc.stderr


# ------------------------------------------------------------------ workers


def test_workers_are_capped_at_cores_and_population(monkeypatch):
    monkeypatch.setattr(budget, "usable_cores", lambda: 4)
    assert budget.usable_workers(3, 20) == (3, None)
    n, note = budget.usable_workers(64, 20)
    assert n == 4 and "capped at 4" in note and "4 cores" in note
    n, note = budget.usable_workers(8, 2)
    assert n == 2 and "population" in note


def test_cli_notes_the_worker_cap(capsys, monkeypatch):
    monkeypatch.setattr(budget, "usable_cores", lambda: 1)
    code = main(["--robot", "planar3", "--workers", "64", "--population", "4",
                 "--generations", "1", "--elites", "1", "--t-min", "1", "--t-max", "3"])
    err = capsys.readouterr().err
    assert code == 0, err
    assert "note: --workers 64 capped at 1: this machine gives the process 1 core" in err


@pytest.mark.parametrize("bad", [0, -1, 2.5, "2", True])
def test_workers_must_be_a_positive_integer(bad):
    from planner.search.parallel import check_workers

    with pytest.raises(ConfigError, match="workers"):
        check_workers(bad)


# ------------------------------------------------------------------ duplicates


def _brute_self(x, eps):
    with np.errstate(invalid="ignore"):
        dist = np.sqrt((x[:, None] - x[None, :]) ** 2)
    dist[np.triu_indices(len(x))] = np.inf
    dist[np.isnan(dist)] = np.inf
    return np.any(dist <= eps, axis=1)


def _brute(x, y, eps):
    with np.errstate(invalid="ignore"):
        dist = np.sqrt((x[:, None] - y[None, :]) ** 2)
    dist[np.isnan(dist)] = np.inf
    return np.any(dist <= eps, axis=1)


def test_duplicate_test_decides_as_the_distance_matrix():
    """Near-duplicates a few ulps apart, exact copies, NaN and inf: the sorted test gives
    pymoo's decisions for every epsilon."""
    rng = np.random.default_rng(7)
    for trial in range(600):
        n = int(rng.integers(1, 30))
        base = rng.choice([0.2, 0.3, 1.0, 4.9], n) if trial % 2 else rng.uniform(0.2, 5, n)
        x = base.copy()
        for i, k in enumerate(rng.integers(-3, 4, n)):
            for _ in range(abs(int(k))):
                x[i] = np.nextafter(x[i], np.inf if k > 0 else -np.inf)
        if trial % 7 == 0:
            x[rng.integers(0, n)] = np.nan
        if trial % 11 == 0:
            x[rng.integers(0, n)] = np.inf
        eps = (1e-16, 0.0, 1e-15, 0.1)[trial % 4]
        assert np.array_equal(has_earlier_twin(x, eps), _brute_self(x, eps))
        y = x[rng.integers(0, n, int(rng.integers(0, 10)))]
        assert np.array_equal(has_twin(x, y, eps), _brute(x, y, eps))


def test_duplicate_test_of_a_huge_population_needs_no_matrix():
    """100 000 copies of one value: a matrix would be 75 GiB."""
    x = np.full(100_000, 1.0)
    dup = has_earlier_twin(x, 1e-16)
    assert not dup[0] and dup[1:].all()
    assert has_twin(x, np.array([1.0 + 1e-12]), 1e-16).sum() == 0


def _chain_urdf(tmp_path, n: int) -> str:
    inertial = ('<inertial><origin xyz="0.05 0 0"/><mass value="0.1"/><inertia ixx="1e-4" '
                'ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>')
    links = ['<link name="l0"/>'] + [f'<link name="l{i}">{inertial}</link>'
                                     for i in range(1, n + 1)]
    joints = [f'<joint name="j{i}" type="revolute"><parent link="l{i - 1}"/>'
              f'<child link="l{i}"/><origin xyz="0.1 0 0"/><axis xyz="0 0 1"/>'
              '<limit lower="-1" upper="1" velocity="2" effort="5"/></joint>'
              for i in range(1, n + 1)]
    path = tmp_path / f"chain{n}.urdf"
    path.write_text(f'<robot name="c{n}">{"".join(links + joints)}</robot>')
    return str(path)


@pytest.mark.parametrize("n, words", [
    (budget.MAX_PLANNED_DOF + 1, "joints to plan; the planner plans up to 64: pick one arm"),
    (budget.MAX_MODEL_DOF + 1, "degrees of freedom; the planner reads up to 256"),
])
def test_a_long_chain_is_refused_before_any_work(capsys, tmp_path, n, words):
    from planner.cli.plan import main

    assert main(["--urdf", _chain_urdf(tmp_path, n), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]


def test_a_long_chain_plans_one_arm_of_it(tmp_path):
    from planner.model.robot import RobotModel

    robot = RobotModel.from_urdf(_chain_urdf(tmp_path, budget.MAX_PLANNED_DOF + 1),
                                 chain="l0..l6")
    assert robot.nv == 6
