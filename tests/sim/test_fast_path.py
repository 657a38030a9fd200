"""Every simulation backend against the plain per-tick loop of :mod:`planner.sim.oracle`.

The oracle calls Pinocchio's frame Jacobian, frame placement and gravity at every tick,
forms eq. 2 with ``pinocchio.log3`` and integrates with ``pinocchio.integrate``; each
backend must reproduce its q, q_dot and tau, single runs and batches alike. Early
stopping must keep infeasible runs infeasible with a graded violation; a run must not
depend on the batch it is in. Each test runs once per backend (the ``backend`` fixture).
"""

import numpy as np
import pinocchio as pin
import pytest

from planner import build as config
from planner.control.common import gravity_vanishes, rotation_error_batch
from planner.evaluation.constraints import ConstraintLayout
from planner.evaluation.evaluator import Evaluator
from planner.evaluation.problem import PlanningProblem
from planner.model.robot import RobotModel
from planner.sim.oracle import plain_rollout
from planner.sim.simulator import simulate, simulate_batch
from planner.sim.types import EarlyStop
from tests.conftest import Q0_PAPER, planar3_spec, rotated_base_problem, ur5_problem


def assert_same_run(problem, rollout, duration, rtol=1e-10):
    plain = plain_rollout(problem, duration)
    assert not plain.diverged
    assert rollout.n_samples == plain.n_samples
    scale = np.abs(plain.tau).max()
    np.testing.assert_allclose(rollout.q, plain.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rollout.v, plain.v, rtol=0, atol=1e-11)
    np.testing.assert_allclose(rollout.tau, plain.tau, rtol=0, atol=rtol * scale)


def assert_identical(a, b):
    for name in ("q", "v", "tau"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.final_position_error == b.final_position_error
    assert a.extra == b.extra


@pytest.fixture(scope="module")
def planar3_problem():
    spec = planar3_spec(**{"simulation.settle": 0.3})
    return config.build(spec).problem


@pytest.fixture(scope="module", name="ur5_problem")
def _ur5_problem():
    return ur5_problem(settle=0.3)


@pytest.mark.parametrize("which", ["planar3_problem", "ur5_problem"])
def test_single_run_matches_the_plain_loop(which, request, backend):
    p = request.getfixturevalue(which)
    rollout = simulate(p.controller, p.reference(0.9), p.q0, p.settings, backend=backend)
    assert not rollout.diverged
    assert_same_run(p, rollout, 0.9)


@pytest.mark.parametrize("which", ["planar3_problem", "ur5_problem"])
def test_batch_matches_the_plain_loop(which, request, backend):
    p = request.getfixturevalue(which)
    durations = [0.9, 0.5, 1.3]
    rollouts = simulate_batch(
        p.controller, [p.reference(d) for d in durations], p.q0, p.settings, backend=backend
    )
    for d, ro in zip(durations, rollouts, strict=True):
        assert ro.duration == d
        assert_same_run(p, ro, d)


def test_a_single_run_is_a_batch_of_one_and_any_batch_row(planar3_problem, backend):
    """Bit for bit: the same T_f alone (simulate), as a batch of one, first, last or
    among others gives the same run (this is what makes parallel runs identical to
    serial ones, and the polish's single runs identical to the GA's batches)."""
    p = planar3_problem
    stop = EarlyStop.from_robot(p.robot)

    def run(durations):
        refs = [p.reference(d) for d in durations]
        return simulate_batch(p.controller, refs, p.q0, p.settings, stop=stop, backend=backend)

    alone = simulate(p.controller, p.reference(1.2), p.q0, p.settings, stop=stop,
                     backend=backend)
    assert_identical(run([1.2])[0], alone)
    for company in ([1.2, 0.4, 2.0], [0.7, 1.9, 1.2], [1.25, 1.2]):
        assert_identical(run(company)[company.index(1.2)], alone)


def test_one_torque_law_for_one_state_and_a_batch(ur5_problem):
    """compute_torque is batch_torque on a batch of one, row for row bit for bit."""
    c = ur5_problem.controller
    rng = np.random.default_rng(5)
    Q = np.array([ur5_problem.robot.q_from_dofs(x) for x in rng.uniform(-2, 2, (4, 6))])
    V = rng.normal(size=(4, 6))
    P = rng.normal(size=(4, 3))
    R = np.array([pin.exp3(w) for w in rng.normal(size=(4, 3))])
    batch = c.batch_torque(Q, V, P, R)
    for b in range(4):
        assert np.array_equal(c.compute_torque(Q[b], V[b], P[b], R[b]), batch[b])


def test_base_frame_continuous_joint_and_null_damping(urdf_factory, backend):
    """Non-world base frame, a continuous joint (nq != nv) and a redundant arm with
    null-space damping, with substeps: single runs and batches follow the plain loop."""
    problem = rotated_base_problem(urdf_factory, "0 1 0", substeps=2, backend=backend)
    robot, q0 = problem.robot, problem.q0
    assert robot.nq == robot.nv + 1
    assert not problem.controller.gravity_free
    assert problem.backend_name == backend
    assert_same_run(problem, problem.rollout(0.6), 0.6)
    batch = simulate_batch(
        problem.controller, [problem.reference(0.6), problem.reference(0.3)], q0,
        problem.settings, backend=problem.new_backend(),
    )
    assert_same_run(problem, batch[0], 0.6)
    assert_same_run(problem, batch[1], 0.3)


def test_rotation_error_batch_equals_log3():
    rng = np.random.default_rng(3)
    angles = np.concatenate([[0.0, 1e-9, 1e-5], rng.uniform(0, np.pi - 1e-6, 200),
                             [np.pi - 1e-4, np.pi - 1e-9]])
    axes = rng.normal(size=(len(angles), 3))
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    R = np.array([pin.exp3(rng.normal(size=3)) for _ in angles])
    R_d = np.array([pin.exp3(a * u) @ r for a, u, r in zip(angles, axes, R, strict=True)])
    expected = np.array([pin.log3(a @ b.T) for a, b in zip(R_d, R, strict=True)])
    np.testing.assert_allclose(rotation_error_batch(R_d, R), expected, rtol=0, atol=1e-9)


def test_gravity_vanishes_only_when_it_provably_does(planar3, urdf_factory):
    assert gravity_vanishes(planar3)
    data = planar3.model.createData()
    for q in np.random.default_rng(1).uniform(-3, 3, (5, 3)):
        g = pin.computeGeneralizedGravity(planar3.model, data, planar3.q_from_dofs(q))
        assert np.abs(g).max() < 1e-12
    vertical = RobotModel.from_urdf(planar3.urdf_path)
    vertical.model.gravity.linear = np.array([0.0, -9.81, 0.0])
    assert not gravity_vanishes(vertical)
    lift = RobotModel.from_urdf(urdf_factory(
        [{"axis": "0 0 1"}, {"type": "prismatic", "axis": "0 0 1"}], name="lift"))
    assert not gravity_vanishes(lift)
    slide = RobotModel.from_urdf(urdf_factory(
        [{"axis": "0 0 1"}, {"type": "prismatic", "axis": "1 0 0"}], name="slide"))
    assert gravity_vanishes(slide)
    g = pin.computeGeneralizedGravity(slide.model, slide.model.createData(),
                                      slide.q_from_dofs([0.7, 0.3]))
    assert np.abs(g).max() < 1e-12


def test_early_stop_keeps_verdicts_and_grades_violations(planar3_problem, backend):
    """Early-stopped runs are still infeasible with g > 0; feasible runs are never
    stopped; the limit g of a stopped run is the full run's over the motion phase."""
    p = planar3_problem
    stop = EarlyStop.from_robot(p.robot)
    layout = ConstraintLayout(p.robot.nv)
    durations = [0.5, 0.9, 1.3, 1.7, 2.2]
    refs = [p.reference(d) for d in durations]
    fulls = simulate_batch(p.controller, refs, p.q0, p.settings, backend=backend)
    fasts = simulate_batch(p.controller, refs, p.q0, p.settings, stop=stop, backend=backend)
    stopped_any = False
    for d, full, fast in zip(durations, fulls, fasts, strict=True):
        f_full, f_fast = p.check(full), p.check(fast)
        assert f_full.feasible == f_fast.feasible
        if not fast.extra.get("early_stop"):
            assert fast.n_samples == full.n_samples
            np.testing.assert_array_equal(f_fast.g, f_full.g)
            continue
        stopped_any = True
        assert fast.n_samples < full.n_samples
        assert fast.t[-1] >= d - 1e-9  # the whole reference motion was observed
        assert np.max(f_fast.g[layout.limits]) > 0.0
        np.testing.assert_array_equal(f_fast.g[layout.arrival], 0.0)  # arrival not judged
        np.testing.assert_array_equal(fast.tau, full.tau[: fast.n_samples])
        assert np.all(f_fast.g[layout.limits] <= f_full.g[layout.limits])
        assert np.sum(np.maximum(f_fast.g, 0)) > 0.0
    assert stopped_any


def test_evaluate_many_caches_and_record_reuses_the_best_rollout(
    planar3_problem, monkeypatch, backend
):
    p = PlanningProblem(
        planar3_problem.robot, planar3_problem.task, planar3_problem.gains,
        planar3_problem.q0, planar3_problem.goal, order=5, backend=backend,
    )
    ev = Evaluator(p)
    evs = ev.evaluate_many([2.0, 1.8, 2.0, 0.5])
    assert ev.simulations == ev.evaluated == 3
    assert [e.duration for e in evs] == [2.0, 1.8, 2.0, 0.5]
    assert evs[0].feasible and evs[1].feasible and not evs[3].feasible
    assert evs[3].early_stop
    fresh = simulate(p.controller, p.reference(1.8), p.q0, p.settings, record=True,
                     backend=backend)
    import planner.evaluation.problem as problem_module

    def fail(*args, **kwargs):
        raise AssertionError("the best feasible T_f was simulated again")

    stored = ev.rollout(1.8)
    if backend == "python":  # the compiled backend reruns it: it measures z in C++
        monkeypatch.setattr(problem_module, "simulate", fail)
    rec = ev.rollout(1.8, record=True)
    np.testing.assert_array_equal(rec.q, stored.q)
    np.testing.assert_allclose(rec.z, fresh.z, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(rec.z_d, fresh.z_d)
    np.testing.assert_array_equal(rec.tau, fresh.tau)


def test_paper_start_is_unchanged_by_the_lean_reference():
    """The vectorised reference rotation equals pinocchio.exp3 to rounding."""
    spec = planar3_spec()
    problem = config.build(spec).problem
    ref = problem.reference(1.3)
    _, R, z = ref.sample(1e-3, 1400)
    for k in (0, 400, 900, 1399):
        expected = pin.exp3(np.array([0.0, 0.0, z[k, 2]]) - ref.task.rho0) @ ref.task.R0
        np.testing.assert_allclose(R[k], expected, rtol=0, atol=1e-15)
    assert np.isclose(z[0, 2], np.pi / 6 + np.pi / 12 + np.pi / 12)
    assert Q0_PAPER[0] == pytest.approx(np.pi / 6)
