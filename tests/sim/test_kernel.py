"""The compiled backend against the Python one, its named C++ contract, and the choice
of backend per call.

Both backends must give the same q, q_dot and tau to rounding over whole runs, end
diverging and limit-breaking runs at the same tick, and lead the GA to the same T_f.
Without a built kernel the compiled tests skip, unless PLANNER_REQUIRE_KERNEL is set (CI
sets it), in which case they fail: the kernel was expected.
"""

from dataclasses import replace

import numpy as np
import pytest

from planner import build as config
from planner.control.base import Gains
from planner.core.exceptions import ConfigError
from planner.evaluation.evaluator import Evaluator
from planner.evaluation.problem import PlanningProblem
from planner.run import solve
from planner.sim import kernel as _kernel
from planner.sim.backends import (
    CompiledBackend,
    PythonBackend,
    available_backends,
    resolve_backend,
)
from planner.sim.simulator import simulate, simulate_batch
from planner.sim.types import INTEGRATORS, EarlyStop, SimulationSettings
from tests.conftest import (
    REQUIRE_KERNEL,
    needs_kernel,
    planar3_spec,
    rotated_base_problem,
    ur5_problem,
)


def test_kernel_is_built_when_required():
    if not REQUIRE_KERNEL:
        pytest.skip("PLANNER_REQUIRE_KERNEL is not set")
    assert _kernel.available(), f"the compiled kernel was expected: {_kernel.why_missing()}"
    assert available_backends() == ["python", "compiled"]


def both(run):
    """``run(backend)`` on the Python and on the compiled backend."""
    return run("python"), run("compiled")


def assert_close(py, cc, rtol=1e-9):
    assert cc.n_samples == py.n_samples
    assert cc.diverged == py.diverged
    assert cc.extra.get("early_stop") == py.extra.get("early_stop")
    assert cc.motion_end == py.motion_end
    for name in ("q", "v", "tau", "e_pos", "e_rot"):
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
@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("which", ["planar3_problem", "ur5_problem"])
def test_full_rollouts_agree(which, integrator, request):
    p = request.getfixturevalue(which)
    refs = [p.reference(d) for d in (0.45, 0.9, 1.6)]
    settings = replace(p.settings, integrator=integrator)

    def run(backend):
        return simulate_batch(p.controller, refs, p.q0, settings, backend=backend, record=True)

    for py, cc in zip(*both(run), strict=True):
        assert not py.diverged
        assert_close(py, cc)
        assert cc.final_position_error == pytest.approx(py.final_position_error, abs=1e-12)
        # the kernel measures z itself and rebuilds R_d from the chart coordinates
        np.testing.assert_allclose(cc.z, py.z, rtol=0, atol=1e-9 * np.abs(py.z).max())
        np.testing.assert_array_equal(cc.z_d, py.z_d)


@needs_kernel
@pytest.mark.parametrize("which", ["planar3_problem", "ur5_problem"])
def test_early_stops_at_the_same_tick(which, request):
    p = request.getfixturevalue(which)
    stop = EarlyStop.from_robot(p.robot)
    refs = [p.reference(d) for d in (0.2, 0.35, 0.5, 0.8, 1.2)]

    def run(backend):
        return simulate_batch(p.controller, refs, p.q0, p.settings, stop=stop, backend=backend)

    py_runs, cc_runs = both(run)
    assert any(r.extra.get("early_stop") for r in py_runs)
    for py, cc in zip(py_runs, cc_runs, strict=True):
        assert_close(py, cc)
        np.testing.assert_allclose(p.check(cc).g, p.check(py).g, rtol=0, atol=1e-9)


@needs_kernel
def test_diverging_run_ends_at_the_same_tick(planar3_problem):
    p = planar3_problem
    stiff = Gains.create(4e6, 10.0, p.task.dim)
    problem = PlanningProblem(p.robot, p.task, stiff, p.q0, p.goal, order=5,
                              settings=SimulationSettings(rate=200.0, settle=0.5))

    def run(backend):
        return simulate(problem.controller, problem.reference(1.0), problem.q0,
                        problem.settings, stop=EarlyStop.from_robot(p.robot), backend=backend)

    py, cc = both(run)
    assert py.diverged and py.n_samples < 300
    assert cc.diverged and cc.n_samples == py.n_samples
    k = py.n_samples - 1  # the last sample is the non-finite or blown-up one
    np.testing.assert_allclose(cc.q[:k], py.q[:k], rtol=1e-9, atol=1e-9)


@needs_kernel
@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_base_frame_continuous_joint_gravity_null_damping_substeps(urdf_factory, integrator):
    problem = rotated_base_problem(urdf_factory, "0 0.6 0.8", substeps=3)
    assert not problem.controller.gravity_free and problem.controller._null
    settings = replace(problem.settings, integrator=integrator)

    def run(backend):
        return simulate(problem.controller, problem.reference(0.6), problem.q0,
                        settings, backend=backend)

    py, cc = both(run)
    assert not py.diverged
    assert_close(py, cc)


@needs_kernel
def test_ga_finds_the_same_plan():
    """planar3, order 5, the paper's GA settings: the same T_f and active constraint."""

    def run(backend):
        return solve(config.build(planar3_spec(**{"task.order": 5,
                                                  "simulation.backend": backend})))

    py, cc = both(run)
    assert (py.backend, cc.backend) == ("python", "compiled")
    assert abs(cc.t_f - py.t_f) <= 1e-4
    assert (cc.active.joint, cc.active.quantity) == (py.active.joint, py.active.quantity)
    np.testing.assert_allclose(cc.feasibility.g, py.feasibility.g, rtol=0, atol=1e-8)


@needs_kernel
def test_kernel_parameters_are_named_and_checked(planar3_problem):
    """Every parameter reaches C++ by name; a missing, mistyped or missized one is a
    ValueError naming it, never a shifted argument."""
    c, s = planar3_problem.controller, planar3_problem.settings
    params = _kernel.parameters(c, s.rate, s.substeps, None)
    make = _kernel._load().make
    make(dict(reversed(params.items())))  # the complete set builds, in any order
    for name, broken, message in [
        ("kp", None, "missing"),
        ("kp", np.ones(7), "has 7 values, expected 3"),
        ("armature", np.ones(3, dtype=np.float32), "not float64"),
        ("task_rows", np.array([0.0, 1.0, 5.0]), "not int64"),
        ("task_rows", np.array([1, 0, 5], dtype=np.int64), "not increasing"),
        ("substeps", 1.5, "not an integer"),
        ("integrator", 3, "unknown integrator"),
        ("world_base", 1, "not a bool"),
        ("joint_placements", np.ones((2, 12)), "has 24 values, expected 36"),
    ]:
        bad = dict(params)
        if broken is None:
            del bad[name]
        else:
            bad[name] = broken
        with pytest.raises(ValueError, match=f"kernel parameter '{name}': {message}"):
            make(bad)


def test_backend_is_chosen_per_call_and_per_problem(planar3_problem):
    p = planar3_problem
    with pytest.raises(ConfigError, match="backend 'fast': choose one of auto, python, compiled"):
        resolve_backend("fast", p.controller)
    python = PlanningProblem(p.robot, p.task, p.gains, p.q0, p.goal, backend="python")
    auto = PlanningProblem(p.robot, p.task, p.gains, p.q0, p.goal)
    assert python.backend == python.backend_name == "python"
    assert isinstance(Evaluator(python).backend, PythonBackend)
    assert auto.backend_name == ("compiled" if _kernel.available() else "python")
    a, b = Evaluator(python).evaluate(1.6), Evaluator(auto).evaluate(1.6)  # one process
    assert a.feasible == b.feasible
    np.testing.assert_allclose(a.feasibility.g, b.feasibility.g, rtol=0, atol=1e-9)
    assert python.backend_name == "python"  # the other problem changed nothing
    same = PythonBackend()
    assert resolve_backend(same, p.controller) is same


@needs_kernel
def test_compiled_refuses_joints_it_lacks_and_auto_falls_back(planar3_problem, monkeypatch):
    p = planar3_problem
    monkeypatch.setattr(_kernel, "JOINT_KINDS", ("JointModelRX",))  # planar3 has RZ joints
    assert resolve_backend("auto", p.controller).name == "python"
    msg = (r"^backend 'compiled': the compiled kernel supports revolute and prismatic joints "
           r"only \(robot '.*' has JointModelRZ\); choose backend 'python'$")
    with pytest.raises(ConfigError, match=msg):
        resolve_backend("compiled", p.controller)
    with pytest.raises(ConfigError, match=msg):
        CompiledBackend().run(p.controller, [p.reference(1.0)], p.q0, p.settings)


def test_compiled_without_the_kernel_is_a_one_line_error(planar3_problem, monkeypatch):
    p = planar3_problem
    monkeypatch.setattr(_kernel, "available", lambda: False)
    monkeypatch.setattr(_kernel, "why_missing", lambda: "not built (no compiler)")
    assert available_backends() == ["python"]
    with pytest.raises(ConfigError) as err:
        PlanningProblem(p.robot, p.task, p.gains, p.q0, p.goal, backend="compiled")
    assert str(err.value) == (
        "backend 'compiled': the compiled rollout kernel is not built (no compiler); "
        "reinstall with a C++ compiler or choose backend 'python'"
    )
    assert "--" not in str(err.value)


@needs_kernel
@pytest.mark.parametrize("which", ["planar3_problem", "ur5_problem"])
def test_both_forward_dynamics_give_the_same_run(which, request):
    """ABA and CRBA + RNEA + Cholesky: the same accelerations to rounding over a run."""
    from planner.sim.types import motion_ticks

    p = request.getfixturevalue(which)
    s = p.settings
    ref = p.reference(1.2)
    n = s.n_ticks(ref.duration) + 1
    runs = {}
    for dynamics in _kernel.DYNAMICS:
        k = _kernel.Kernel(p.controller, s.rate, s.substeps, None, s.integrator, dynamics)
        runs[dynamics] = k.run(ref.chart(s.dt, n), n, p.q0, motion_ticks(ref.duration, s.rate))
    aba, crba = runs["aba"], runs["crba"]
    assert len(aba[0]) == len(crba[0]) == n
    for a, b in zip(aba[:3], crba[:3], strict=True):  # q, v, tau
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-9 * np.abs(a).max())
    assert _kernel.forward_dynamics(p.robot.nv) == "crba"
    assert _kernel.forward_dynamics(_kernel.CRBA_MAX_NV + 1) == "aba"
