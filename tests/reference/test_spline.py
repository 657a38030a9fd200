"""The joint path's cubic spline against SciPy's not-a-knot ``CubicSpline`` (an
independent implementation), and toppra imported without SciPy's interpolation,
matplotlib or sparse matrices (the start-up they cost, issue 23)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from planner.reference.spline import CubicPath
from tests.conftest import ROOT, subprocess_env


def _knots(n: int, uniform: bool, rng) -> np.ndarray:
    if uniform:
        return np.linspace(0.0, 1.0, n)
    return np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0.05, 0.95, n - 2)]))


@pytest.mark.parametrize(("n", "uniform"), [(4, True), (6, False), (201, True), (1001, True),
                                             (60, False)])
def test_same_spline_as_scipy(n, uniform):
    rng = np.random.default_rng(n)
    x = _knots(n, uniform, rng)
    y = np.column_stack([np.sin(3.0 * x), np.cos(5.0 * x) + x**2, rng.normal(size=n)])
    ours, scipy = CubicPath(x, y), CubicSpline(x, y, bc_type="not-a-knot")
    s = np.concatenate([np.linspace(-0.01, 1.01, 2001), x])  # the ends continue outside
    for order in range(3):
        ref = scipy(s) if order == 0 else scipy.derivative(order)(s)
        scale = max(1.0, float(np.max(np.abs(ref))))
        assert np.max(np.abs(ours(s, order) - ref)) <= 1e-12 * scale, order
        np.testing.assert_allclose(ours(0.3, order), ref[np.argmin(np.abs(s - 0.3))],
                                   atol=1e-3 * scale)
    assert ours(0.3).shape == (3,) and ours(s).shape == (len(s), 3)
    assert ours.dof == 3 and list(ours.path_interval) == [x[0], x[-1]]


def test_interpolates_and_is_twice_continuous():
    x = np.linspace(0.0, 2.0, 9)
    y = np.exp(x)[:, None]
    path = CubicPath(x, y)
    np.testing.assert_allclose(path(x), y, rtol=1e-14)
    eps = 1e-9
    for order in (0, 1, 2):  # no jump at the inner knots
        left, right = path(x[1:-1] - eps, order), path(x[1:-1] + eps, order)
        assert np.max(np.abs(left - right)) < 1e-5


def test_too_few_or_unordered_knots_are_refused():
    with pytest.raises(ValueError, match="at least 4 increasing knots"):
        CubicPath(np.array([0.0, 0.5, 1.0]), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="at least 4 increasing knots"):
        CubicPath(np.array([0.0, 0.6, 0.5, 1.0]), np.zeros((4, 2)))


def test_toppra_loads_without_scipy_interpolate_matplotlib_or_sparse():
    code = ("import sys; import planner.reference.topp; "
            "print(sorted(m for m in ('scipy.interpolate', 'scipy.sparse', 'matplotlib', "
            "'matplotlib.pyplot') if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, timeout=120, env=subprocess_env())
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def test_toppra_s_own_splines_still_work_after_the_deferred_import():
    code = ("import numpy as np; import planner.reference.topp; import toppra; "
            "p = toppra.SplineInterpolator(np.linspace(0, 1, 5), np.arange(10.0).reshape(5, 2));"
            " print(p(0.5).tolist())")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, timeout=120, env=subprocess_env())
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[4.0, 5.0]"


def test_a_poly_plan_loads_neither_scipy_nor_toppra():
    """The default plan (line path, poly timing) from the command line, summary included,
    imports no SciPy and no toppra: the joint image's splines are this module's too
    (``scipy.interpolate`` alone cost 0.3-0.8 s of a 1 s plan, issue 23)."""
    code = ("import runpy, sys\n"
            "sys.argv = ['plan', '--robot', 'planar3', '--quiet']\n"
            "try:\n"
            "    runpy.run_module('planner', run_name='__main__')\n"
            "except SystemExit as exc:\n"
            "    assert not exc.code, exc.code\n"
            "print('LOADED', sorted(m for m in sys.modules\n"
            "                       if m.split('.')[0] in ('scipy', 'toppra', 'matplotlib')))\n")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, timeout=300, env=subprocess_env())
    assert done.returncode == 0, done.stderr
    assert "T_f = " in done.stdout
    assert done.stdout.split("LOADED ")[1].strip() == "[]"
