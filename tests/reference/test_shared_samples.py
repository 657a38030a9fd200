"""A run's chart and rates of a ``topp`` reference share one evaluation of the timing law
(``PoseReference._law_rows``), and the task error norms skip the concatenated error
vector: both must give the numbers of the plain evaluations bit for bit."""

import numpy as np
import pinocchio as pin
import pytest

from planner import build as config
from planner.model.task_space import TaskSpace
from tests.conftest import planar3_spec


@pytest.fixture(scope="module")
def problem():
    return config.build(planar3_spec(**{"task.timing": "topp"})).problem


@pytest.mark.parametrize(("duration", "smoothing", "n"), [
    (0.9, 0.02, None), (2.5, 0.3, None), (0.25, 0.005, None), (1.3, 0.1, 700),
    (1.3, 0.1, 1)])
def test_chart_and_rates_equal_the_laws_own_evaluations(problem, duration, smoothing, n):
    dt = problem.settings.dt
    n = n or problem.settings.n_ticks(duration) + 1
    ref = problem.reference(duration, (smoothing,))
    chart = ref.chart(dt, n)
    vel, acc = ref.rates(dt, n)
    line, idx = ref.line, ref.task.indices
    t = np.arange(min(int(np.ceil(duration / dt)) + 2, n)) * dt
    k = min(int(np.searchsorted(t, duration)) + 1, n)
    assert chart.tobytes() == line.evaluate(t[:k]).tobytes()
    t = np.arange(n) * dt
    k = min(int(np.searchsorted(t, duration)), n)
    assert vel[:k].tobytes() == line.evaluate(t[:k], 1)[:, idx].tobytes()
    assert acc[:k].tobytes() == line.evaluate(t[:k], 2)[:, idx].tobytes()
    assert not vel[k:].any() and not acc[k:].any()


def test_evaluate_all_is_each_derivative_bit_for_bit(problem):
    law = problem.reference(1.1, (0.05,)).line.timing
    t = np.random.default_rng(0).uniform(-0.5, 1.6, 999)
    for d, values in enumerate(law.evaluate_all(t)):
        assert values.tobytes() == law.evaluate(t, d).tobytes()


@pytest.mark.parametrize("components", [("x", "y", "rz"), ("x", "y", "z"), ("rz", "x"),
                                        ("x", "y", "z", "rx", "ry", "rz"), ("ry",)])
def test_split_error_is_the_norms_of_the_error_rows(components):
    task = TaskSpace(components, np.eye(3), np.zeros(3))
    rows = np.array([("x", "y", "z", "rx", "ry", "rz").index(c) for c in components])
    for _ in range(50):
        a, b = pin.SE3.Random(), pin.SE3.Random()
        e = task.error(a, b)
        pos = rows < 3
        expected = (float(np.linalg.norm(e[pos])), float(np.linalg.norm(e[~pos])))
        assert [x.hex() for x in task.split_error(a, b)] == [x.hex() for x in expected]
