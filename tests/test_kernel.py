"""The compiled rollout kernel (planner/_kernel) against the Python simulation path.

Both paths must give the same q, q_dot and tau to rounding over whole runs, end
diverging and limit-breaking runs at the same tick, and lead the GA to the same T_f.
Without a built kernel these tests skip, unless PLANNER_REQUIRE_KERNEL is set (CI sets
it), in which case the first test fails: the kernel was expected.
"""

import os

import numpy as np
import pytest

from planner import _kernel, config
from planner.controller import Gains
from planner.problem import PlanningProblem
from planner.simulator import EarlyStop, SimulationSettings, simulate, simulate_batch
from planner.solve import solve

from .conftest import planar3_spec, rotated_base_problem, ur5_problem

needs_kernel = pytest.mark.skipif(
    not _kernel.available(), reason=f"compiled rollout kernel: {_kernel.why_missing()}"
)


def test_kernel_is_built_when_required():
    if not os.environ.get("PLANNER_REQUIRE_KERNEL"):
        pytest.skip("PLANNER_REQUIRE_KERNEL is not set")
    assert _kernel.available(), f"the compiled kernel was expected: {_kernel.why_missing()}"


@pytest.fixture
def backend():
    """Switch the simulation backend inside a test; restored afterwards."""
    before = _kernel._choice
    yield _kernel.set_backend
    _kernel._choice = before


def both(backend, run):
    """``run()`` on the Python path and on the compiled path."""
    backend("python")
    py = run()
    backend("compiled")
    return py, run()


def assert_close(py, cc, rtol=1e-9):
    assert cc.n_samples == py.n_samples
    assert cc.diverged == py.diverged
    assert cc.extra.get("early_stop") == py.extra.get("early_stop")
    for name in ("q", "v", "tau"):
        a, b = getattr(py, name), getattr(cc, name)
        scale = np.abs(a).max() if np.isfinite(a).all() else 1.0
        np.testing.assert_allclose(b, a, rtol=0, atol=rtol * max(scale, 1e-300), err_msg=name)


@pytest.fixture(scope="module")
def planar3_problem():
    return config.build(planar3_spec()).problem


@pytest.fixture(scope="module", name="ur5_problem")
def _ur5_problem():
    return ur5_problem()


@needs_kernel
@pytest.mark.parametrize("which", ["planar3_problem", "ur5_problem"])
def test_full_rollouts_agree(which, request, backend):
    p = request.getfixturevalue(which)
    durations = [0.45, 0.9, 1.6]

    def run():
        refs = [p.reference(d) for d in durations]
        return simulate_batch(p.controller, refs, p.q0, p.settings)

    for py, cc in zip(*both(backend, run), strict=True):
        assert not py.diverged
        assert_close(py, cc)
        assert cc.final_position_error == pytest.approx(py.final_position_error, abs=1e-12)


@needs_kernel
@pytest.mark.parametrize("which", ["planar3_problem", "ur5_problem"])
def test_early_stops_at_the_same_tick(which, request, backend):
    p = request.getfixturevalue(which)
    stop = EarlyStop.from_robot(p.robot)
    durations = [0.2, 0.35, 0.5, 0.8, 1.2]

    def run():
        refs = [p.reference(d) for d in durations]
        return simulate_batch(p.controller, refs, p.q0, p.settings, stop=stop)

    py_runs, cc_runs = both(backend, run)
    assert any(r.extra.get("early_stop") for r in py_runs)
    for py, cc in zip(py_runs, cc_runs, strict=True):
        assert_close(py, cc)
        np.testing.assert_allclose(p.check(cc).g, p.check(py).g, rtol=0, atol=1e-9)


@needs_kernel
def test_diverging_run_ends_at_the_same_tick(planar3_problem, backend):
    p = planar3_problem
    stiff = Gains.create(4e6, 10.0, p.task.dim)
    problem = PlanningProblem(p.robot, p.task, stiff, p.q0, p.goal, order=5,
                              settings=SimulationSettings(rate=200.0, settle=0.5))

    def run():
        return simulate(problem.controller, problem.reference(1.0), problem.q0,
                        problem.settings, stop=EarlyStop.from_robot(p.robot))

    py, cc = both(backend, run)
    assert py.diverged and py.n_samples < 300
    assert cc.diverged and cc.n_samples == py.n_samples
    k = py.n_samples - 1  # the last sample is the non-finite or blown-up one
    np.testing.assert_allclose(cc.q[:k], py.q[:k], rtol=1e-9, atol=1e-9)


@needs_kernel
def test_base_frame_continuous_joint_gravity_null_damping_substeps(urdf_factory, backend):
    problem = rotated_base_problem(urdf_factory, "0 0.6 0.8", substeps=3)
    q0 = problem.q0
    assert not problem.controller.gravity_free and problem.controller._null

    def run():
        return simulate_batch(problem.controller, [problem.reference(0.6)], q0,
                              problem.settings)[0]

    py, cc = both(backend, run)
    assert not py.diverged
    assert_close(py, cc)


@needs_kernel
def test_ga_finds_the_same_plan(backend):
    """planar3, order 5, the paper's GA settings: the same T_f and active constraint."""
    spec = planar3_spec(**{"task.order": 5})

    def run():
        return solve(config.build(spec))

    py, cc = both(backend, run)
    assert abs(cc.t_f - py.t_f) <= 1e-4
    assert (cc.active.joint, cc.active.quantity) == (py.active.joint, py.active.quantity)
    np.testing.assert_allclose(cc.feasibility.g, py.feasibility.g, rtol=0, atol=1e-8)


def test_backend_choice_is_checked(backend):
    with pytest.raises(Exception, match="choose one of auto, python, compiled"):
        backend("fast")
    backend("python")
    p = config.build(planar3_spec()).problem
    assert _kernel.backend_name(p.controller) == "python"
    backend("auto")
    expected = "compiled" if _kernel.available() else "python"
    assert _kernel.backend_name(p.controller) == expected
