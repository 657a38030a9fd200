"""The ros2_control joint_trajectory_controller effort law (``jtc``, docs/modelling.md):
the integral term against a two-tick example worked by hand, once per tick in every
backend (the held and the per-stage torque readings, the kernel), the gravity-loaded arm
whose integral removes the steady error that stays G/Kp without it (and (G - i_clamp)/Kp
with a tight clamp), jpd's torque when Ki = f = 0 on a gravity-free arm, its automatic
gains, the kernel on a continuous joint with perturbed plants, and plans on planar3
and UR5 from the command line.
"""

import json
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from planner import build as config
from planner.cli.plan import main as plan_main
from planner.control.base import Gains
from planner.control.joint_gains import INTEGRAL_SLOWDOWN, joint_gains
from planner.core.exceptions import ConfigError
from planner.evaluation.problem import PlanningProblem
from planner.model.robot import RobotModel
from planner.model.task_space import TaskSpace
from planner.sim.backends import CompiledBackend, PythonBackend
from planner.sim.oracle import plain_rollout
from planner.sim.simulator import simulate_batch
from planner.sim.types import SimulationSettings
from tests.conftest import PLANAR3, needs_kernel, planar3_spec, rotated_base_problem
from tests.control.test_laws import with_law
from tests.sim.test_kernel import assert_close
from tests.sim.test_kernel_plant import plants_of


@pytest.fixture(scope="module")
def planar3_problem():
    return config.build(planar3_spec(**{"simulation.settle": 0.3})).problem


def pid(problem, kp, kd, ki, i_clamp, ff):
    """``problem`` under jtc with these gains."""
    gains = Gains.create(kp, kd, problem.robot.nv).with_integral(ki, i_clamp, ff)
    return replace(problem, gains=gains, controller_law="jtc", backend="auto")


def test_the_integral_over_two_ticks_by_hand(planar3_problem):
    """Kp 100, Kd 10, Ki 50, f 2, i_clamp (0.06, 10, 10), dt 0.01 s, on the reference
    velocity (no velocity error):
    tick 0: e = (0.1, -0.2, 0.3), I = 0: tau = 100 e = (10, -20, 30);
            I <- 0 + 0.01 * 50 e = (0.05, -0.1, 0.15) (inside the clamp).
    tick 1: e = (0.1, 0.1, -0.1), qd_ff = (1, 0, -1): tau = 2 qd_ff + 100 e + I
            = (12.05, 9.9, -11.85); I <- I + 0.5 e = (0.1, -0.05, 0.1), clamped to
            (0.06, -0.05, 0.1)."""
    p = pid(planar3_problem, 100.0, 10.0, 50.0, [0.06, 10.0, 10.0], 2.0)
    c = p.controller
    assert c.state_size == 3 and np.array_equal(c.initial_state(), np.zeros(3))
    q_d = np.array([[0.4, -0.3, 0.8]])
    qd_d = np.array([[0.2, 0.1, -0.3]])
    P_d, R_d = np.zeros((1, 3)), np.eye(3)[None]
    ticks = [(np.array([0.1, -0.2, 0.3]), np.zeros(3), [10.0, -20.0, 30.0],
              [0.05, -0.1, 0.15]),
             (np.array([0.1, 0.1, -0.1]), np.array([1.0, 0.0, -1.0]), [12.05, 9.9, -11.85],
              [0.06, -0.05, 0.1])]
    state = c.initial_state()[None]
    for e, ff, tau_want, state_want in ticks:
        feed = {"q_d": q_d, "qd_d": qd_d, "qd_ff": ff[None]}
        nxt = np.empty((1, 3))
        tau = c.batch_torque(q_d - e, qd_d, P_d, R_d, None, feed, state=state,
                             next_state=nxt, dt=0.01)
        np.testing.assert_allclose(tau[0], tau_want, rtol=0, atol=1e-12)
        np.testing.assert_allclose(nxt[0], state_want, rtol=0, atol=1e-12)
        # the oracle's plain writing of the same tick
        model, data = p.robot.model, p.robot.model.createData()
        row = {k: x[0] for k, x in feed.items()}
        np.testing.assert_allclose(
            c.oracle_torque(model, data, (q_d - e)[0], qd_d[0], P_d[0], R_d[0], row,
                            state=state[0]), tau_want, rtol=0, atol=1e-12)
        np.testing.assert_allclose(
            c.oracle_next_state(model, data, (q_d - e)[0], qd_d[0], row, state[0], 0.01),
            state_want, rtol=0, atol=1e-12)
        state = nxt


def replayed_torques(problem, rollout):
    """The torques the law gives along a recorded run when its integral takes each tick's
    error once: I_{k+1} = clamp(I_k + dt Ki e_k) from the recorded q_k."""
    c, s = problem.controller, problem.settings
    n = rollout.n_samples
    feed = c.feed(problem.reference(rollout.duration), s.dt, n)
    Q = problem.robot.q_from_dofs(rollout.q) if problem.robot.nq != problem.robot.nv \
        else rollout.q
    model, data = problem.robot.model, problem.robot.model.createData()
    state, out = c.initial_state(), np.empty((n, problem.robot.nv))
    for k in range(n):
        row = {name: x[k] for name, x in feed.items()}
        out[k] = c.oracle_torque(model, data, Q[k], rollout.v[k], None, None, row, state=state)
        state = c.oracle_next_state(model, data, Q[k], rollout.v[k], row, state, s.dt)
    return out


@pytest.mark.parametrize("reading", ["hold", "stage"])
def test_the_integral_advances_once_per_tick_in_the_python_backend(planar3_problem, reading):
    """Under the per-stage reading the law is evaluated four times per step (rk4, two
    substeps), yet the recorded tick torques are those of an integral that took each
    tick's error once."""
    p = with_law(planar3_problem, "jtc")
    p = replace(p, settings=replace(p.settings, integrator="rk4", substeps=2))
    ro = PythonBackend(torque=reading).run(p.controller, [p.reference(0.7)], p.q0,
                                           p.settings)[0]
    want = replayed_torques(p, ro)
    assert np.abs(ro.tau).max() > 1.0
    np.testing.assert_allclose(ro.tau, want, rtol=0, atol=1e-9 * np.abs(want).max())


@needs_kernel
def test_the_integral_advances_once_per_tick_in_the_kernel(planar3_problem):
    p = with_law(planar3_problem, "jtc")
    ro = CompiledBackend().run(p.controller, [p.reference(0.7)], p.q0, p.settings)[0]
    want = replayed_torques(p, ro)
    np.testing.assert_allclose(ro.tau, want, rtol=0, atol=1e-9 * np.abs(want).max())


def test_with_ki_and_f_zero_it_is_jpd_on_a_gravity_free_arm(planar3_problem, backend):
    p = planar3_problem
    assert p.controller.gravity_free  # planar3 moves in the horizontal plane
    jpd = with_law(p, "jpd")
    jtc = pid(p, jpd.gains.kp, jpd.gains.kd, 0.0, 5.0, 0.0)
    refs = [p.reference(0.8)]
    a = simulate_batch(jpd.controller, refs, p.q0, p.settings, backend=backend)[0]
    b = simulate_batch(jtc.controller, refs, p.q0, p.settings, backend=backend)[0]
    for name in ("q", "v", "tau"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def hanging_arm(urdf_factory, ki, i_clamp):
    """Two links turning about y under gravity (-z), x and z controlled, a short move
    and a long settle, under jtc with Kp 200, Kd 20 N·m·s/rad."""
    path = urdf_factory([{"axis": "0 1 0"}, {"axis": "0 1 0"}], name="hanging")
    robot = RobotModel.from_urdf(path)
    q0 = robot.q_from_dofs([0.3, -1.2])
    start = robot.frame_pose(q0)
    task = TaskSpace.create(["x", "z"], start.rotation)
    goal = pin.SE3(start.rotation, start.translation + np.array([-0.04, 0.0, -0.03]))
    gains = Gains.create(200.0, 20.0, 2).with_integral(ki, i_clamp, 0.0)
    return PlanningProblem(robot, task, gains, q0, goal, order=5, controller_law="jtc",
                           settings=SimulationSettings(rate=1000, substeps=1, settle=3.0))


def steady_error(problem, load):
    """e with Kp e = load(q_d - e) at rest (the fixed point, by iteration)."""
    robot = problem.robot
    q_d = np.asarray(problem.controller.path(1.0, 0)).reshape(-1)
    data = robot.model.createData()
    e = np.zeros(robot.nv)
    for _ in range(100):
        G = pin.computeGeneralizedGravity(robot.model, data, robot.q_from_dofs(q_d - e))
        e = load(G) / problem.gains.kp
    return e


def final_error(problem, backend):
    ro = simulate_batch(problem.controller, [problem.reference(0.3)], problem.q0,
                        problem.settings, backend=backend)[0]
    q_d = np.asarray(problem.controller.path(1.0, 0)).reshape(-1)
    assert np.abs(ro.v[-1]).max() < 1e-5  # at rest
    return q_d - ro.q[-1]


def test_without_ki_the_gravity_sag_stays_g_over_kp(urdf_factory, backend):
    p = hanging_arm(urdf_factory, 0.0, 50.0)
    want = steady_error(p, lambda G: G)
    assert np.abs(want).max() > 5e-3  # a visible sag [rad]
    np.testing.assert_allclose(final_error(p, backend), want, rtol=1e-4)


def test_the_integral_removes_the_gravity_sag(urdf_factory, backend):
    p = hanging_arm(urdf_factory, 2000.0, 50.0)
    sag = np.abs(steady_error(p, lambda G: G)).max()
    assert np.abs(final_error(p, backend)).max() < 1e-4 * sag


def test_a_tight_clamp_leaves_the_part_of_gravity_it_cannot_hold(urdf_factory, backend):
    """i_clamp 0.5 N·m below the gravity torque: at rest Kp e = G - 0.5 sign(G)."""
    p = hanging_arm(urdf_factory, 2000.0, 0.5)
    want = steady_error(p, lambda G: G - 0.5 * np.sign(G))
    assert np.all(np.abs(steady_error(p, lambda G: G)) * 200.0 > 0.5)  # G beyond the clamp
    np.testing.assert_allclose(final_error(p, backend), want, rtol=1e-4)


def test_the_oracle_carries_the_integral_on_the_hanging_arm(urdf_factory, backend):
    p = replace(hanging_arm(urdf_factory, 2000.0, 50.0), backend=backend)
    p = replace(p, settings=replace(p.settings, settle=0.3))
    plain = plain_rollout(p, 0.3)
    ro = simulate_batch(p.controller, [p.reference(0.3)], p.q0, p.settings,
                        backend=backend)[0]
    assert ro.n_samples == plain.n_samples
    np.testing.assert_allclose(ro.tau, plain.tau, rtol=0, atol=1e-10 * np.abs(plain.tau).max())
    assert np.abs(plain.tau).max() > 1.0


def test_automatic_gains_put_the_integral_five_times_below_the_pd(planar3_problem):
    p = planar3_problem
    q0 = p.robot.dofs_from_q(p.q0[None])[0]
    goal = q0 + 0.3
    jpd = joint_gains("jpd", p.robot, q0, goal, 1000.0)
    jtc = joint_gains("jtc", p.robot, q0, goal, 1000.0)
    assert np.array_equal(jpd.kp, jtc.kp) and np.array_equal(jpd.kd, jtc.kd)
    assert jpd.ki is None and INTEGRAL_SLOWDOWN == 5.0
    np.testing.assert_allclose(jtc.ki, jtc.kp * jtc.omega / 5.0, rtol=0.05)  # 2 digits
    m = jtc.inertia
    assert np.all(jtc.ki < jtc.kd * jtc.kp / m)  # Routh: m s^3 + Kd s^2 + Kp s + Ki


def test_jtc_needs_its_integral_gains(planar3_problem):
    with pytest.raises(ConfigError, match="jtc needs its integral gain"):
        replace(planar3_problem, controller_law="jtc").controller  # noqa: B018
    with pytest.raises(ConfigError, match="Ki"):
        Gains.create(1.0, 1.0, 3).with_integral(-1.0, 1.0, 0.0)


@needs_kernel
def test_kernel_matches_python_with_a_continuous_joint_and_perturbed_plants(urdf_factory):
    """nq != nv (pinocchio.difference in the error), gravity on a rotated mount, the
    plants' payload, friction, delay and noise: the integral taken on the measured
    state in both."""
    p = rotated_base_problem(urdf_factory, "0 0.6 0.8", substeps=2)
    near = p.start.translation + 0.4 * (p.goal.translation - p.start.translation)
    p = with_law(replace(p, goal=pin.SE3(p.goal.rotation, near)), "jtc")  # before a singularity
    assert p.robot.model.nq != p.robot.nv
    refs = [p.reference(d) for d in (0.6, 0.5, 0.55)]
    for plants in (None, plants_of(p.robot)):
        runs = [simulate_batch(p.controller, refs, p.q0, p.settings, backend=b, plants=plants)
                for b in (PythonBackend(), CompiledBackend())]
        for py, cc in zip(*runs, strict=True):
            assert not py.diverged
            assert_close(py, cc)


def _plan(capsys, tmp_path, argv):
    out = tmp_path / "plan.json"
    code = plan_main([*argv, "--controller", "jtc", "--population", "6", "--generations",
                      "3", "--elites", "1", "--workers", "1", "--json", str(out)])
    text = capsys.readouterr()
    assert code == 0, text.err
    return json.loads(out.read_text()), text.out


@pytest.mark.parametrize("robot", [["--urdf", str(PLANAR3), "--q0", "0.5", "0.3", "0.2",
                                    "--goal", "-1.2", "0.78", "2.618"],
                                   ["--robot", "ur5"]])
def test_plans_under_jtc_name_the_law_and_its_gains(capsys, tmp_path, robot):
    data, out = _plan(capsys, tmp_path, robot)
    controller = data["inputs"]["controller"]
    assert controller["name"] == "jtc" and "Ki" in controller["law"]
    nv = len(controller["kp"])
    assert len(controller["ki"]) == nv and all(k > 0 for k in controller["ki"])
    assert controller["ff_velocity_scale"] == [0.0] * nv
    assert "N·m/(rad·s)" in out and "i_clamp" in out
    assert data["result"]["feasible"]


def test_the_feed_forward_velocity_is_the_reference_one_period_ahead(planar3_problem):
    p = with_law(planar3_problem, "jtc")
    dt, ref = p.settings.dt, p.reference(0.8)
    f = p.controller.feed(ref, dt, 900)
    assert np.array_equal(f["qd_ff"][:-1], f["qd_d"][1:])
    assert np.abs(f["qd_ff"][:-1] - f["qd_d"][:-1]).max() > 1e-4  # they differ
    longer = p.controller.feed(ref, dt, 901)
    assert np.array_equal(f["qd_ff"][-1], longer["qd_d"][-1])


@pytest.mark.parametrize("integrator", ["euler", "heun", "rk4"])
def test_every_backend_matches_the_oracle_under_every_integrator(planar3_problem, integrator,
                                                                backend):
    p = with_law(planar3_problem, "jtc")
    p = replace(p, settings=replace(p.settings, integrator=integrator, substeps=2))
    plain = plain_rollout(p, 0.8)
    ro = simulate_batch(p.controller, [p.reference(0.8)], p.q0, p.settings,
                        backend=backend)[0]
    assert not plain.diverged and ro.n_samples == plain.n_samples
    np.testing.assert_allclose(ro.q, plain.q, rtol=0, atol=1e-11)
    np.testing.assert_allclose(ro.tau, plain.tau, rtol=0, atol=1e-10 * np.abs(plain.tau).max())
