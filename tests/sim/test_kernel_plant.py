"""The compiled kernel on a perturbed plant (planner/sim/plant.py, issue 25 item 4): the
kernel against the Python lockstep loop under the same plants for every law and
integrator, to the tolerance the other kernel-vs-Python tests use (``assert_close`` of
tests/sim/test_kernel.py: every sample of q, q̇, τ and the task-error norms within 1e-9
of the run's largest magnitude, the same end tick); a zero perturbation with delay 0
equal to the nominal kernel run bit for bit; the kernel's friction torque against the
stated law on a hand-computed case; the kernel's named run buffers; the robust search
on the compiled backend, with its fallback and the same robust T_f as on Python.
"""

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from planner import build as config
from planner.core.exceptions import ConfigError
from planner.evaluation.uncertainty import Uncertainty
from planner.search.robust import robust_search, sample_backend, sample_runner
from planner.sim import kernel as _kernel
from planner.sim.backends import CompiledBackend, PythonBackend, plant_backend
from planner.sim.plant import COULOMB_VELOCITY, Plant, perturbed_model
from planner.sim.simulator import simulate_batch
from planner.sim.types import INTEGRATORS, EarlyStop, motion_ticks
from planner.spec.laws import CONTROLLERS
from tests.conftest import needs_kernel, planar3_spec, rotated_base_problem
from tests.control.test_laws import with_law
from tests.sim.test_kernel import assert_close


@pytest.fixture(scope="module")
def planar3_problem():
    return config.build(planar3_spec(**{"simulation.settle": 0.3})).problem


def plants_of(robot):
    """Three plants: everything at once (payload, link errors, friction, delay, noise),
    friction and noise on the nominal model, and a heavier model with a one-tick delay."""
    model, frame, nv = robot.model, robot.frame_id, robot.nv
    nj = model.njoints - 1
    heavy = perturbed_model(model, frame, 0.3, np.array([0.02, 0.0, 0.0]),
                            np.array([1e-3, 1e-3, 2e-3]), np.linspace(1.1, 0.9, nj),
                            np.linspace(1.05, 0.95, nj), np.linspace(0.9, 1.1, nj))
    lighter = perturbed_model(model, frame, 0.0, mass_scale=np.full(nj, 0.92))
    return [
        Plant(heavy, np.full(nv, 0.3), np.linspace(0.2, 0.5, nv), delay=2, noise_q=2e-4,
              noise_v=2e-3, seed=11, label="all"),
        Plant(model, np.full(nv, 0.5), np.zeros(nv), noise_v=1e-3, seed=4, label="rub",
              nominal_model=True),
        Plant(lighter, np.zeros(nv), np.full(nv, 0.6), delay=1, label="light"),
    ]


@needs_kernel
@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("law", CONTROLLERS)
def test_kernel_matches_python_on_perturbed_plants(planar3_problem, law, integrator):
    p = with_law(planar3_problem, law)
    settings = replace(p.settings, integrator=integrator)
    plants = plants_of(p.robot)
    refs = [p.reference(d) for d in (0.9, 0.7, 0.8)]

    def run(backend):
        return simulate_batch(p.controller, refs, p.q0, settings, backend=backend,
                              plants=plants, record=True)

    nominal = simulate_batch(p.controller, refs[:1], p.q0, settings, backend="compiled")[0]
    for py, cc in zip(run(PythonBackend()), run(CompiledBackend()), strict=True):
        assert not py.diverged
        assert_close(py, cc)
        np.testing.assert_allclose(cc.z, py.z, rtol=0, atol=1e-9 * np.abs(py.z).max())
    # the plants matter: the first one's torques are far from the nominal run's
    first = run(CompiledBackend())[0]
    n = min(first.n_samples, nominal.n_samples)
    assert np.abs(first.tau[:n] - nominal.tau[:n]).max() > 1e-3 * np.abs(nominal.tau).max()


@needs_kernel
def test_kernel_matches_python_on_a_rotated_base_with_a_continuous_joint(urdf_factory):
    """nq != nv (the noisy measurement is q (+) n_q by pinocchio.integrate), gravity along
    a rotated mount, a redundant task with null-space damping, two substeps."""
    p = rotated_base_problem(urdf_factory, "0 0.6 0.8", substeps=2)
    assert p.robot.model.nq != p.robot.nv
    plants = plants_of(p.robot)
    refs = [p.reference(d) for d in (0.6, 0.5, 0.55)]
    runs = [simulate_batch(p.controller, refs, p.q0, p.settings, backend=b, plants=plants)
            for b in (PythonBackend(), CompiledBackend())]
    for py, cc in zip(*runs, strict=True):
        assert not py.diverged
        assert_close(py, cc)


@needs_kernel
@pytest.mark.parametrize("law", CONTROLLERS)
def test_zero_perturbation_and_delay_zero_are_the_nominal_kernel_run(planar3_problem, law):
    p = with_law(planar3_problem, law)
    r, nv = p.robot, p.robot.nv
    refs = [p.reference(d) for d in (0.9, 0.6)]
    stop = EarlyStop.from_robot(r)
    unchanged = perturbed_model(r.model, r.frame_id, 0.0, None, None, np.ones(nv),
                                np.ones(nv), np.ones(nv))
    plants = [
        Plant(unchanged, np.zeros(nv), np.zeros(nv), delay=0, nominal_model=True),
        # a copy with the same numbers: the kernel integrates its own plant model
        Plant(r.model.copy(), np.zeros(nv), np.zeros(nv), delay=0, label="copy"),
    ]
    assert "plant_inertias" in _kernel.plant_buffers(plants[1], 10, nv, COULOMB_VELOCITY)
    assert _kernel.plant_buffers(plants[0], 10, nv, COULOMB_VELOCITY) == {}
    for plant in plants:
        a = simulate_batch(p.controller, refs, p.q0, p.settings, backend="compiled", stop=stop)
        b = simulate_batch(p.controller, refs, p.q0, p.settings, backend="compiled", stop=stop,
                           plants=[plant] * len(refs))
        for x, y in zip(a, b, strict=True):
            for name in ("q", "v", "tau", "e_pos", "e_rot"):
                assert np.array_equal(getattr(x, name), getattr(y, name)), (plant.label, name)


@needs_kernel
def test_kernel_friction_torque_is_the_stated_law(planar3_problem):
    """Semi-implicit Euler, one step per tick: the torque the plant lost to friction,
    tau[k] - RNEA(q, v, (v[k+1] - v[k]) / h), is b v + c tanh(v / 0.01) with
    b = (0.7, 0, 0.2) N·m·s/rad and c = (0.4, 0.3, 0) N·m; where every joint moves faster
    than 0.2 rad/s, tanh(v / 0.01) is its sign to double precision, so by hand
    (0.7 v1 + 0.4 sign v1, 0.3 sign v2, 0.2 v3)."""
    p = planar3_problem
    settings = replace(p.settings, integrator="euler", substeps=1)
    plant = Plant(p.robot.model, np.array([0.7, 0.0, 0.2]), np.array([0.4, 0.3, 0.0]),
                  nominal_model=True)
    ro = simulate_batch(p.controller, [p.reference(0.9)], p.q0, settings, backend="compiled",
                        plants=[plant])[0]
    model, data, h = p.robot.model, p.robot.model.createData(), settings.h

    def lost(k):
        q, v = p.robot.q_from_dofs(ro.q[k]), ro.v[k]
        return ro.tau[k] - pin.rnea(model, data, q, v, (ro.v[k + 1] - v) / h)

    fast = np.flatnonzero((np.abs(ro.v[:-1]) > 0.2).all(axis=1))
    assert fast.size > 50
    for k in fast[:: max(1, fast.size // 5)]:
        v = ro.v[k]
        by_hand = [0.7 * v[0] + 0.4 * np.sign(v[0]), 0.3 * np.sign(v[1]), 0.2 * v[2]]
        np.testing.assert_allclose(lost(k), by_hand, rtol=0, atol=1e-9)
    for k in (1, 2, 3):  # starting from rest: inside the smooth sign
        v = ro.v[k]
        assert np.abs(v).max() < 0.05
        law = [0.7 * v[0] + 0.4 * np.tanh(v[0] / 0.01), 0.3 * np.tanh(v[1] / 0.01), 0.2 * v[2]]
        np.testing.assert_allclose(lost(k), law, rtol=0, atol=1e-9)
        assert np.all(lost(k) * v >= 0)  # it opposes the motion


@needs_kernel
def test_delay_holds_the_first_command_on_the_kernel(planar3_problem):
    p = planar3_problem
    nv = p.robot.nv
    ref = p.reference(0.9)
    free = simulate_batch(p.controller, [ref], p.q0, p.settings, backend="compiled")[0]
    late = simulate_batch(p.controller, [ref], p.q0, p.settings, backend="compiled",
                          plants=[Plant(p.robot.model, np.zeros(nv), np.zeros(nv), delay=3,
                                        nominal_model=True)])[0]
    assert np.array_equal(late.tau[:4], np.tile(free.tau[0], (4, 1)))
    assert not np.array_equal(late.tau, free.tau)


@needs_kernel
def test_plant_run_buffers_are_named_and_checked(planar3_problem):
    p, s = planar3_problem, planar3_problem.settings
    kernel = _kernel.Kernel(p.controller, s.rate, s.substeps, None, s.integrator)
    ref = p.reference(0.5)
    n = s.n_ticks(ref.duration) + 1
    plant = plants_of(p.robot)[0]
    good = _kernel.plant_buffers(plant, n, 3, COULOMB_VELOCITY)
    kernel.run(ref.chart(s.dt, n), n, p.q0, motion_ticks(ref.duration, s.rate), plant=good)
    for name, broken, message in [
        ("coulomb", None, "missing"),
        ("noise_v", None, "missing"),
        ("plant_gravity", None, "missing"),
        ("noise_q", np.zeros((n - 1, 3)), f"has {3 * (n - 1)} values, expected {3 * n}"),
        ("plant_inertias", np.zeros((3, 12)), "has 36 values, expected 39"),
        ("viscous", np.zeros(3, dtype=np.float32), "not float64"),
        ("delay", -1, "must be >= 0"),
        ("delay", 1.0, "not an integer"),
        ("coulomb_velocity", 0.0, "must be > 0"),
    ]:
        bad = dict(good)
        if broken is None:
            del bad[name]
        else:
            bad[name] = broken
        with pytest.raises(ValueError, match=f"kernel parameter '{name}': {message}"):
            kernel.run(ref.chart(s.dt, n), n, p.q0, motion_ticks(ref.duration, s.rate),
                       plant=bad)


@needs_kernel
def test_a_plant_with_other_joints_falls_back_to_python(planar3_problem):
    p = planar3_problem
    other = Plant(pin.Model(), np.zeros(3), np.zeros(3), label="odd")
    backend, why = plant_backend("compiled", p.controller, [None, other])
    assert backend.name == "python"
    assert why == "plant odd has other joints than the controller's model"
    with pytest.raises(ConfigError, match="^backend 'compiled': plant odd has other joints"):
        CompiledBackend().run(p.controller, [p.reference(0.5)], p.q0, p.settings,
                              plants=[other])
    fine = plants_of(p.robot)
    assert plant_backend("compiled", p.controller, fine)[1] is None
    backend, why = plant_backend("python", p.controller, fine)
    assert (backend.name, why) == ("python", "backend 'python' chosen")


@needs_kernel
def test_robust_search_runs_on_the_kernel_with_the_same_t_f():
    plan = config.build(planar3_spec(**{"task.order": 5, "robust.payload": "0..0.4",
                                        "robust.mass_error": 0.1, "robust.delay": 1,
                                        "robust.viscous": "0..0.2", "robust.coulomb": 0.05,
                                        "robust.noise_v": 1e-3, "robust.samples": 3}))
    p = plan.problem
    samples = Uncertainty.from_spec(plan.spec, 1).draw(p.robot)
    assert all(s.plant.has_friction and s.plant.delay == 1 for s in samples)
    backend, why = sample_backend(p, samples)
    assert (backend.name, why) == ("compiled", None)
    compiled = sample_runner(p, samples)
    assert compiled.backend == "compiled" and compiled.backend_note is None
    python = sample_runner(p, samples, backend=PythonBackend())
    start = 1.59
    a = robust_search(p, samples, start, 1e-3, 4.0, runner=compiled)
    b = robust_search(p, samples, start, 1e-3, 4.0, runner=python)
    assert (a.backend, b.backend) == ("compiled", "python")
    assert a.t_f > start  # the uncertainty costs time, so the search moved
    assert a.t_f == b.t_f and a.trail == b.trail
    for x, y in zip(a.evaluations, b.evaluations, strict=True):
        np.testing.assert_allclose(x.feasibility.g, y.feasibility.g, rtol=0, atol=1e-8)


@needs_kernel
@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_the_robust_plan_says_where_its_samples_ran(backend):
    from planner.api import build_plan
    from planner.run import solve_robust

    result = solve_robust(build_plan("planar3", payload="0..0.2", samples=1, backend=backend,
                                     order=5, population=8, generations=4, seed=3))
    note = None if backend == "compiled" else "backend 'python' chosen"
    assert (result.outcome.backend, result.outcome.backend_note) == (backend, note)
    assert result.to_dict()["robust"]["backend"] == backend
    line = next(x for x in result.summary().splitlines() if x.startswith("robust search:"))
    assert f"({backend} backend{': ' + note if note else ''})" in line
