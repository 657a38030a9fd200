"""The GA finds the known optimum of synthetic 1-D problems."""

import numpy as np
import pytest

from planner.core.exceptions import ConfigError
from planner.search.ga import GASettings, search


def _threshold(t_star):
    def evaluate(durations):
        return [(d, np.array([(t_star - d) / t_star, -1.0])) for d in durations]

    return evaluate


@pytest.mark.parametrize("t_star, seed", [(1.2345, 1), (0.731, 7), (3.9, 3)])
def test_finds_threshold_optimum(t_star, seed):
    res = search(GASettings(t_min=0.2, t_max=5.0, seed=seed), 2, _threshold(t_star))
    assert res.feasible
    assert t_star <= res.best_duration <= t_star + 1e-4
    assert res.ga_best_duration >= res.best_duration
    assert res.history[-1].generation <= 20


def test_pure_ga_without_polish_gets_close():
    res = search(GASettings(seed=2, polish_resolution=0.0), 2, _threshold(1.2345))
    assert res.polish_steps == 0
    assert 1.2345 <= res.best_duration < 1.2345 * 1.05


def test_non_monotone_feasibility_finds_the_first_window():
    """Feasible on [0.9, 1.15] and [1.4, inf): the GA must find 0.9, not 1.4."""

    def evaluate(durations):
        out = []
        for d in durations:
            g = -min(d - 0.9, 1.15 - d) if d < 1.275 else 1.4 - d
            out.append((d, np.array([g])))
        return out

    res = search(GASettings(t_min=0.5, t_max=3.0, seed=4), 1, evaluate)
    assert 0.9 <= res.best_duration < 0.91


def test_same_seed_same_result_different_seed_different_path():
    a = search(GASettings(seed=5), 2, _threshold(2.0))
    b = search(GASettings(seed=5), 2, _threshold(2.0))
    c = search(GASettings(seed=6), 2, _threshold(2.0))
    assert a.best_duration == b.best_duration
    assert a.evaluated == b.evaluated
    assert a.evaluated != c.evaluated


def test_paper_defaults():
    s = GASettings()
    assert (s.population, s.generations, s.elites, s.tolerance) == (20, 20, 5, 1e-8)


def test_infeasible_everywhere_reports_least_violation():
    res = search(GASettings(t_min=0.2, t_max=1.0, seed=1), 2, _threshold(2.0))
    assert not res.feasible
    assert res.best_duration > 0.9  # the least violating is near t_max


@pytest.mark.parametrize(
    "kwargs", [{"t_min": 2.0, "t_max": 1.0}, {"t_min": -1.0}, {"t_min": 0.0},
               {"t_max": float("nan")}, {"elites": 20}, {"population": 1}],
)
def test_bad_settings_are_rejected(kwargs):
    with pytest.raises(ConfigError):
        GASettings(**kwargs)


def test_duplicate_test_matches_pymoos():
    """The NumPy duplicate test makes pymoo's decisions (distance <= 1e-16)."""
    from pymoo.core.duplicate import DefaultDuplicateElimination
    from pymoo.core.population import Population

    from planner.search.ga import NumpyDuplicateElimination

    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(0.2, 5.0, 30), [1.0, 1.0, np.nextafter(1.0, 2.0), 0.2,
                                                     np.nextafter(0.2, 1.0)]])
    pop = Population.new(X=x[:, None])
    other = Population.new(X=np.concatenate([x[:5], [7.0]])[:, None])
    for args in ((pop,), (pop, other)):
        ours = NumpyDuplicateElimination().calc_dist(*args)
        theirs = DefaultDuplicateElimination().calc_dist(*args)
        np.testing.assert_array_equal(ours <= 1e-16, theirs <= 1e-16)
        np.testing.assert_allclose(ours, theirs, rtol=1e-15)


def test_pymoo_gets_moocore_only_when_it_calls_it():
    """Neither the GA's import nor a whole plan loads moocore (about 40 ms of imports);
    pymoo's hypervolume still works, loading the real module at its first call, and a
    later ``import moocore`` gets the real module."""
    from tests.conftest import python_output

    code = (
        "import sys\n"
        "import numpy as np\n"
        "import planner\n"
        "from planner.run import solve\n"
        "solve(planner.build_plan('planar3'))\n"
        "assert 'moocore' not in sys.modules, 'moocore was imported'\n"
        "from pymoo.indicators.hv import HV\n"
        "hv = HV(ref_point=np.array([3.0, 3.0]))(np.array([[1.0, 2.0], [2.0, 1.0]]))\n"
        "import moocore\n"
        "real = moocore.hypervolume([[1.0, 1.0]], ref=[2.0, 2.0])\n"
        "print(hv, hasattr(moocore, '__file__'), real)\n"
    )
    assert python_output(code) == ["3.0", "True", "1.0"]
