"""Every controller law through the one interface: the registry, each law's backends
against its plain oracle (:mod:`planner.sim.oracle`), the torque laws checked by their
defining properties, the joint reference against the Cartesian line, and a planar3 plan
per law that ends on a limit."""

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from planner import build as config
from planner.control.base import Controller, Gains
from planner.control.joint_gains import joint_gains
from planner.control.osc_gains import osc_gains
from planner.control.registry import law_class
from planner.sim.kernel import available as kernel_available
from planner.sim.oracle import plain_rollout
from planner.sim.simulator import simulate, simulate_batch
from planner.spec.laws import CONTROLLERS, LAWS
from planner.spec.options import OPTIONS
from tests.conftest import every_joint_kind_problem, planar3_spec, rotated_base_problem


def with_law(problem, law: str):
    """``problem`` under ``law`` with that law's automatic gains (jtpd keeps its own)."""
    if law == "jtpd":
        return replace(problem, controller_law=law, backend="auto")
    robot, rate = problem.robot, problem.settings.rate
    if law == "osc":
        t = osc_gains(problem.task, rate, omega=[40.0] * problem.task.dim)
        gains = Gains.create(t.kp, t.kd, problem.task.dim,
                             5.0 if robot.nv > problem.task.dim else 0.0)
    else:
        from planner.reference.topp import joint_path

        q0 = robot.dofs_from_q(problem.q0[None])[0]
        goal = joint_path(problem, 101).q[-1]  # the goal configuration: the IK path's end
        t = joint_gains(law, robot, q0, goal, rate)
        gains = Gains.create(t.kp, t.kd, robot.nv)
        if law == "jtc":  # a feed-forward too, so that the oracle checks every term
            gains = gains.with_integral(t.ki, 0.5 * robot.limits.effort, 0.3)
    return replace(problem, gains=gains, controller_law=law, backend="auto")


@pytest.fixture(scope="module")
def planar3_problem():
    return config.build(planar3_spec(**{"simulation.settle": 0.3})).problem


@pytest.fixture
def rotated_problem(urdf_factory):
    """A 4-DOF arm on a rotated mount with a continuous joint (nq != nv), gravity and a
    redundant task (x, y, z); the move shortened to 40 % (the full line passes a
    singularity at 57 %)."""
    p = rotated_base_problem(urdf_factory, "0 1 0", substeps=2)
    start, goal = p.start, p.goal
    near = pin.SE3(goal.rotation, start.translation + 0.4 * (goal.translation - start.translation))
    return replace(p, goal=near)


@pytest.fixture
def every_kind_problem(urdf_factory):
    """Every joint kind of the compiled kernel in one tree (tests.conftest)."""
    return every_joint_kind_problem(urdf_factory)


_ORACLE: dict = {}


def oracle(name, problem, law, duration):
    key = (name, law, duration)
    if key not in _ORACLE:
        _ORACLE[key] = plain_rollout(problem, duration)
    return _ORACLE[key]


def deviations(rollout, plain):
    """Largest |q - q_oracle|, |v - v_oracle| and |tau - tau_oracle| / max |tau|."""
    scale = np.abs(plain.tau).max()
    return (np.abs(rollout.q - plain.q).max(), np.abs(rollout.v - plain.v).max(),
            np.abs(rollout.tau - plain.tau).max() / scale)


def test_the_registry_names_every_law_and_the_option_offers_them():
    option = next(o for o in OPTIONS if o.name == "controller")
    assert option.choices == CONTROLLERS == tuple(LAWS)
    for law in CONTROLLERS:
        cls = law_class(law)
        assert issubclass(cls, Controller) and cls.law == law and cls.space == LAWS[law].space
        assert len(cls.units) == 2 and cls.formula


@pytest.mark.parametrize("law", CONTROLLERS)
@pytest.mark.parametrize("which", ["planar3_problem", "rotated_problem", "every_kind_problem"])
def test_each_backend_matches_the_oracle_of_each_law(which, law, request, backend):
    p = with_law(request.getfixturevalue(which), law)
    durations = [0.9, 0.6]
    rollouts = simulate_batch(p.controller, [p.reference(d) for d in durations], p.q0,
                              p.settings, backend=backend)
    for d, ro in zip(durations, rollouts, strict=True):
        plain = oracle(which, p, law, d)
        assert not plain.diverged and not ro.diverged
        assert ro.n_samples == plain.n_samples
        dq, dv, dtau = deviations(ro, plain)
        assert dq < 1e-11 and dv < 1e-10 and dtau < 1e-10, (dq, dv, dtau)


@pytest.mark.parametrize("law", CONTROLLERS)
def test_a_run_alone_equals_its_batch_row(planar3_problem, law, backend):
    p = with_law(planar3_problem, law)
    alone = simulate(p.controller, p.reference(0.7), p.q0, p.settings, backend=backend)
    batch = simulate_batch(p.controller, [p.reference(0.5), p.reference(0.7)], p.q0,
                           p.settings, backend=backend)[1]
    for name in ("q", "v", "tau"):
        assert np.array_equal(getattr(alone, name), getattr(batch, name)), name


def _state(problem, seed=0):
    rng = np.random.default_rng(seed)
    robot = problem.robot
    q = robot.q_from_dofs(robot.dofs_from_q(problem.q0[None])[0] + 0.1 * rng.normal(size=robot.nv))
    return q, rng.normal(size=robot.nv)


@pytest.mark.parametrize("which", ["planar3_problem", "rotated_problem"])
def test_jpd_torque_is_the_joint_pd_plus_gravity(which, request):
    p = with_law(request.getfixturevalue(which), "jpd")
    c, robot = p.controller, p.robot
    ref = p.reference(0.8)
    feed = {k: x[300] for k, x in c.feed(ref, p.settings.dt, 600).items()}
    q, v = _state(p)
    p_d, R_d, _ = ref.sample(p.settings.dt, 600)
    tau = c.compute_torque(q, v, p_d[300], R_d[300], feed)
    e = pin.difference(robot.model, q, feed["q_d"])
    G = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q)
    np.testing.assert_allclose(tau, c.gains.kp * e + c.gains.kd * (feed["qd_d"] - v) + G,
                               rtol=1e-12, atol=1e-9)
    # on the reference (q = q_d, v = qd_d) the law holds gravity only
    on = c.compute_torque(feed["q_d"], feed["qd_d"], p_d[300], R_d[300], feed)
    G_d = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), feed["q_d"])
    np.testing.assert_allclose(on, G_d, atol=1e-9)


@pytest.mark.parametrize("which", ["planar3_problem", "rotated_problem"])
def test_ctc_torque_gives_the_commanded_acceleration(which, request):
    """The defining property of computed torque: forward dynamics (ABA) of its torque is
    qdd_d + Kd e_dot + Kp e, so the joint error obeys e_ddot + Kd e_dot + Kp e = 0."""
    p = with_law(request.getfixturevalue(which), "ctc")
    c, robot = p.controller, p.robot
    ref = p.reference(0.8)
    feed = {k: x[250] for k, x in c.feed(ref, p.settings.dt, 600).items()}
    q, v = _state(p, 1)
    p_d, R_d, _ = ref.sample(p.settings.dt, 600)
    tau = c.compute_torque(q, v, p_d[250], R_d[250], feed)
    a = pin.aba(robot.model, robot.model.createData(), q, v, tau)
    e = pin.difference(robot.model, q, feed["q_d"])
    want = feed["qdd_d"] + c.gains.kd * (feed["qd_d"] - v) + c.gains.kp * e
    np.testing.assert_allclose(a, want, rtol=1e-9, atol=1e-6 * np.abs(want).max())


@pytest.mark.parametrize("timing", ["poly", "topp"])
def test_the_joint_reference_follows_the_line_and_its_rates_are_its_derivatives(timing):
    spec = planar3_spec(**{"simulation.settle": 0.3, "controller.law": "ctc",
                           "task.timing": timing})
    p = config.build(spec).problem
    c, robot, dt = p.controller, p.robot, p.settings.dt
    ref = p.reference(1.0, (0.1,) if timing == "topp" else ())
    n = 1100
    f = c.feed(ref, dt, n)
    p_d, R_d, _ = ref.sample(dt, n)
    for k in range(0, n, 50):  # FK of q_d(t) is the Cartesian reference z_d(t)
        e = p.task.error(robot.frame_pose(f["q_d"][k]), pin.SE3(R_d[k], p_d[k]))
        assert np.linalg.norm(e) < 1e-6, (k, e)
    # central differences of q_d and qd_d over the motion
    q = robot.dofs_from_q(f["q_d"])
    k = slice(5, 995)
    fd_v = (q[6:996] - q[4:994]) / (2 * dt)
    fd_a = (f["qd_d"][6:996] - f["qd_d"][4:994]) / (2 * dt)
    np.testing.assert_allclose(f["qd_d"][k], fd_v, atol=2e-3 * np.abs(fd_v).max())
    np.testing.assert_allclose(f["qdd_d"][k], fd_a, atol=2e-2 * np.abs(fd_a).max())
    assert np.all(f["qd_d"][1001:] == 0.0) and np.all(f["qdd_d"][1001:] == 0.0)


@pytest.mark.parametrize("law", ["jpd", "ctc", "jtc"])
def test_a_planar3_plan_with_each_joint_law_is_limit_bound(law):
    import planner

    backend = "compiled" if kernel_available() and "jpd" in _kernel_laws() else "python"
    r = planner.plan("planar3", controller=law, backend=backend, workers=1, seed=1,
                     population=10, generations=8, elites=2)
    assert r.active.quantity in ("position", "velocity", "effort")
    assert r.active.margin < 0.01, (r.active.joint, r.active.quantity, r.active.margin)
    try:  # the same law in an independent engine, when it is installed
        import mujoco  # noqa: F401
    except ImportError:
        return
    from planner.output.crosscheck import cross_check

    check = cross_check(r)
    assert check.agrees, check.summary()
    assert abs(check.worst.difference) < 0.01, check.summary()  # [% of the limit]


def _kernel_laws():
    from planner.sim import kernel

    return kernel.laws() if kernel.available() else ()
