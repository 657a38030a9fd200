"""Physics checks of the model and the integrator."""

import numpy as np
import pinocchio as pin
import pytest

from planner.controller import Gains, JtPDController
from planner.problem import PlanningProblem
from planner.simulator import SimulationSettings
from planner.task_space import TaskSpace

from .conftest import Q0_PAPER


def test_rnea_inverts_aba(planar3):
    model, data = planar3.model, planar3.model.createData()
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = planar3.q_from_dofs(rng.uniform(-2, 2, 3))
        v = rng.uniform(-5, 5, 3)
        tau = rng.uniform(-25, 25, 3)
        a = pin.aba(model, data, q, v, tau)
        np.testing.assert_allclose(pin.rnea(model, data, q, v, a), tau, atol=1e-10)


def test_planar3_moves_in_the_horizontal_plane(planar3):
    """Gravity is along -z and every joint turns about z: G(q) is zero everywhere."""
    data = planar3.model.createData()
    for q in ([0, 0, 0], Q0_PAPER, [2.0, -1.0, 0.5]):
        g = pin.computeGeneralizedGravity(planar3.model, data, planar3.q_from_dofs(q))
        np.testing.assert_allclose(g, 0.0, atol=1e-12)


def test_planar3_mass_and_inertia_follow_table1(planar3):
    masses = [planar3.model.inertias[j].mass for j in range(1, 4)]
    np.testing.assert_allclose(masses, [1.5, 1.2, 1.0])
    for j, (m, L) in enumerate([(1.5, 1.0), (1.2, 0.8), (1.0, 0.6)], start=1):
        inertia = planar3.model.inertias[j]
        np.testing.assert_allclose(inertia.lever, [L / 2, 0, 0])
        np.testing.assert_allclose(inertia.inertia[2, 2], m * L**2 / 12)


def _free_motion(model, q, v, h, duration):
    data = model.createData()
    tau = np.zeros(model.nv)

    def energy(q, v):
        return pin.computeKineticEnergy(model, data, q, v) + pin.computePotentialEnergy(
            model, data, q)

    e0, worst = energy(q, v), 0.0
    for _ in range(int(round(duration / h))):
        v = v + h * pin.aba(model, data, q, v, tau)
        q = pin.integrate(model, q, h * v)
        worst = max(worst, abs(energy(q, v) - e0))
    return e0, worst


def test_energy_is_conserved_without_torque(planar3):
    """Zero torque, no damping, 2 s at the default 1 kHz step: the total energy stays
    within 0.5 % of its initial value (symplectic Euler has bounded energy error)."""
    q = planar3.q_from_dofs(Q0_PAPER)
    v = np.array([2.0, -3.0, 4.0])
    e0, worst = _free_motion(planar3.model, q, v, 1e-3, 2.0)
    assert e0 > 1.0
    assert worst < 5e-3 * e0


def test_energy_error_shrinks_with_step_under_gravity(planar3):
    """Vertical plane (gravity along -y): the energy error is first order in the step."""
    model = pin.Model(planar3.model)
    model.gravity.linear = np.array([0.0, -9.81, 0.0])
    q = planar3.q_from_dofs([0.3, 0.5, -0.4])
    errors = [_free_motion(model, q, np.zeros(3), h, 1.0)[1] for h in (2e-3, 1e-3, 5e-4)]
    assert errors[0] > errors[1] > errors[2]
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(1.6 < r < 2.6 for r in ratios), ratios


def test_closed_loop_converges_as_substeps_grow(planar3, backend):
    """The zero-order-hold closed loop converges at first order in the integrator step."""
    q0 = planar3.q_from_dofs(Q0_PAPER)
    start = planar3.frame_pose(q0)
    task = TaskSpace.create(["x", "y", "rz"], start.rotation)
    goal = task.goal_pose([-1.2, 0.78, 2.618], start)

    def final_q(substeps):
        problem = PlanningProblem(
            planar3, task, Gains.create(200, 30, 3), q0, goal, order=5,
            settings=SimulationSettings(rate=500, substeps=substeps, settle=0.0),
            backend=backend,
        )
        return problem.rollout(1.5).q[-1]

    ref = final_q(64)
    err = [np.linalg.norm(final_q(s) - ref) for s in (1, 2, 4)]
    assert err[0] > err[1] > err[2]
    assert 1.5 < err[0] / err[1] < 2.6 and 1.5 < err[1] / err[2] < 2.6, err


def test_controller_torque_matches_eq2_by_hand(planar3):
    """tau = J^T (Kp e - Kd J v) + G computed independently with Pinocchio."""
    q0 = planar3.q_from_dofs(Q0_PAPER)
    start = planar3.frame_pose(q0)
    task = TaskSpace.create(["x", "y", "rz"], start.rotation)
    ctrl = JtPDController(planar3, task, Gains.create([100, 150, 20], [10, 12, 3], 3))
    q = planar3.q_from_dofs([0.4, 0.3, -0.2])
    v = np.array([0.5, -1.0, 2.0])
    target = pin.SE3(pin.exp3(np.array([0, 0, 1.3])), np.array([1.2, 1.0, 0.0]))
    tau = ctrl.compute_torque(q, v, target.translation, target.rotation)
    data = planar3.model.createData()
    pin.framesForwardKinematics(planar3.model, data, q)
    M = data.oMf[planar3.frame_id]
    J6 = pin.computeFrameJacobian(planar3.model, data, q, planar3.frame_id,
                                  pin.LOCAL_WORLD_ALIGNED)
    J = J6[[0, 1, 5]]
    theta = np.arctan2(M.rotation[1, 0], M.rotation[0, 0])
    e = np.array([1.2 - M.translation[0], 1.0 - M.translation[1], 1.3 - theta])
    expected = J.T @ (np.array([100, 150, 20]) * e - np.array([10, 12, 3]) * (J @ v))
    np.testing.assert_allclose(tau, expected, atol=1e-10)


def test_frame_jacobian_matches_finite_differences(planar3):
    q = planar3.q_from_dofs([0.4, 0.3, -0.2])
    J = planar3.frame_jacobian(q)
    p0 = planar3.frame_pose(q)
    h = 1e-7
    for k in range(3):
        dq = np.zeros(3)
        dq[k] = h
        p1 = planar3.frame_pose(pin.integrate(planar3.model, q, dq))
        lin = (p1.translation - p0.translation) / h
        ang = pin.log3(p1.rotation @ p0.rotation.T) / h
        np.testing.assert_allclose(J[:3, k], lin, atol=1e-5)
        np.testing.assert_allclose(J[3:, k], ang, atol=1e-5)


@pytest.mark.parametrize("rate", [1000.0, 500.0])
def test_torque_is_held_between_ticks(planar3, rate, backend):
    q0 = planar3.q_from_dofs(Q0_PAPER)
    start = planar3.frame_pose(q0)
    task = TaskSpace.create(["x", "y", "rz"], start.rotation)
    goal = task.goal_pose([-1.2, 0.78, 2.618], start)
    problem = PlanningProblem(planar3, task, Gains.create(200, 30, 3), q0, goal,
                              settings=SimulationSettings(rate=rate, settle=0.2), backend=backend)
    ro = problem.rollout(1.5)
    np.testing.assert_allclose(np.diff(ro.t), 1.0 / rate)
    assert len(ro.t) == int(round(1.7 * rate)) + 1
