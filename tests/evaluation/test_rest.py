"""The rest test of ``--arrival-band scaled`` (issue 23 item 1): the end effector's own
speed |J(q) qd| at every tick from the arrival on, judged against an oracle that does
not use the planner's Jacobian (Pinocchio's frame velocity after forward kinematics of
(q, qd)), over the recorded series, brute force."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

import planner
from planner.evaluation import objectives
from planner.evaluation.constraints import ARRIVAL, ArrivalTolerance
from planner.evaluation.rest import RestTest
from planner.evaluation.settling import lever_bounds
from planner.evaluation.tracking import arrival_time, measure


@pytest.fixture(scope="module")
def scaled():
    return planner.plan("planar3", arrival_band="scaled", seed=1)


def frame_speeds(robot, q_dofs, v):
    """Oracle: |v|, |w| of the end-effector frame from forward kinematics of (q, qd)."""
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, robot.q_from_dofs(q_dofs), np.asarray(v, float))
    pin.updateFramePlacements(model, data)
    nu = pin.getFrameVelocity(model, data, robot.frame_id, pin.LOCAL_WORLD_ALIGNED)
    return float(np.linalg.norm(nu.linear)), float(np.linalg.norm(nu.angular))


def brute_force_arrival(problem, rollout, rest_ok):
    """First tick from which every tick is within the position and orientation band and
    ``rest_ok(k)``, to the last (None if the last is not)."""
    robot, tol = problem.robot, problem.arrival
    ok = []
    for k in range(rollout.n_samples):
        pose = robot.frame_pose(robot.q_from_dofs(rollout.q[k]))
        e_p, e_r = problem.task.split_error(pose, problem.goal)
        ok.append(e_p <= tol.position and e_r <= tol.orientation and rest_ok(k))
    ok = np.array(ok)
    if not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return 0 if bad.size == 0 else int(bad[-1]) + 1


def test_the_arrival_is_the_first_tick_from_which_the_end_effector_is_at_rest(scaled):
    p, ro = scaled.plan.problem, scaled.rollout
    tol = p.arrival
    robot = p.robot

    def at_rest(k):
        lin, ang = frame_speeds(robot, ro.q[k], ro.v[k])
        return lin <= tol.speed and ang <= tol.angular_speed

    k = brute_force_arrival(p, ro, at_rest)
    assert k is not None and scaled.arrival_time == float(ro.t[k])
    for j in range(k, ro.n_samples):  # at rest in the standard's sense from it on
        lin, ang = frame_speeds(robot, ro.q[j], ro.v[j])
        assert lin <= tol.speed and ang <= tol.angular_speed
    # the three readings of the rule agree: stored norms, forward kinematics, criteria
    assert arrival_time(p, ro) == measure(p, ro).arrival_time == float(ro.t[k])
    assert objectives.measure(p, ro).arrival == float(ro.t[k])
    # the joint-speed bound alone arrives later on the same motion, if at all
    lin_bound = np.asarray(tol.lever)
    late = brute_force_arrival(p, ro, lambda j: np.abs(ro.v[j]).max() <= tol.velocity
                               and np.abs(ro.v[j]) @ lin_bound <= tol.speed)
    assert late is None or late > k  # (it does not arrive within this horizon)


def test_planar3_arrives_earlier_than_with_the_joint_speed_bound(scaled):
    # the joint-speed rule gave T_f 2.0821 s, arrival 3.015 s (quintic, seed 1)
    assert scaled.arrival_time < 3.015 and scaled.t_f < 2.0821
    assert scaled.is_feasible()


def _planar3():
    plan = planner.build_plan("planar3", arrival_band="scaled")
    return plan.problem


def test_a_folded_arm_fails_the_pretest_and_passes_the_exact_test():
    p = _planar3()
    tol, robot = p.arrival, p.robot
    rest = RestTest.of(p)
    q = np.array([0.3, 0.9, -0.4])
    w = 0.9 * tol.speed  # the first joint turns, the second undoes its turn: |v| = L1 w
    v = np.array([w, -w, 0.0]) / robot_first_link(robot, q)
    lin, ang = frame_speeds(robot, q, v)
    assert lin == pytest.approx(0.9 * tol.speed, rel=1e-9) and ang == pytest.approx(0.0, abs=1e-12)
    assert not rest.pretest(v[None])[0]  # sum_i lever_i |qd_i| is far above the rest speed
    assert rest.exact(q, v) and rest.at(q, v)
    assert rest.ratio(q, v) == pytest.approx((lin, tol.speed), rel=1e-9)
    # on a series of such ticks the arrival is where the exact test first holds
    speeds = [3.0, 2.0, 1.0, 1.0, 0.5, 0.0]
    vs = np.array([s * v for s in speeds])
    qs = np.tile(q, (len(vs), 1))
    pose_ok = np.ones(len(vs), dtype=bool)
    exact = [frame_speeds(robot, qs[k], vs[k])[0] <= tol.speed for k in range(len(vs))]
    assert exact == [False, False, True, True, True, True]
    assert rest.first_arrived(pose_ok, qs, vs) == 2
    assert list(rest.mask(qs, vs)) == exact
    assert int(np.flatnonzero(~rest.pretest(vs))[-1]) + 1 == 5  # the pre-test alone: later


def robot_first_link(robot, q):
    """|p_2 - p_1| [m]: the distance from the first joint to the second."""
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, robot.q_from_dofs(q))
    return float(np.linalg.norm(data.oMi[2].translation - data.oMi[1].translation))


@pytest.mark.parametrize("name", ["planar3", "ur5"])
def test_the_pretest_never_accepts_a_tick_the_exact_test_rejects(name):
    p = planner.build_plan(name, arrival_band="scaled").problem
    robot, tol = p.robot, p.arrival
    rest = RestTest.of(p)
    lin, ang = lever_bounds(robot)
    rng = np.random.default_rng(3)
    model = robot.model
    accepted = 0
    for _ in range(300):
        q = pin.randomConfiguration(model, np.full(robot.nq, -np.pi), np.full(robot.nq, np.pi))
        v = rng.normal(size=robot.nv)
        scale = tol.speed / (np.abs(v) @ lin)  # about the pre-test's boundary
        if tol.angular_speed > 0.0:
            scale = min(scale, tol.angular_speed / (np.abs(v) @ ang))
        v *= rng.uniform(0.5, 1.5) * scale
        if rest.pretest(v[None])[0]:
            accepted += 1
            s, w = frame_speeds(robot, q, v)
            assert s <= tol.speed and (tol.angular_speed == 0.0 or w <= tol.angular_speed)
            assert rest.exact(q, v)
    assert accepted > 50
    # a stretched arm reaches the lever bound: the pre-test's margin keeps it sufficient
    q0 = pin.neutral(model)
    i = int(np.argmax(lin))  # the stretched arm's first joint: |v| = lin_i |qd_i|
    for factor, sure in ((1.0 - 1e-7, True), (1.0, False), (1.0 + 1e-6, False),
                         (1.003, False)):
        v = np.zeros(robot.nv)
        v[i] = factor * tol.speed / lin[i]
        assert bool(rest.pretest(v[None])[0]) == sure
        if frame_speeds(robot, q0, v)[0] > tol.speed:
            assert not rest.at(q0, v)


def test_fixed_keeps_the_joint_speed_test():
    p = planner.build_plan("planar3").problem
    rest = RestTest.of(p)
    v = np.array([[0.049, 0.0, 0.0], [0.051, 0.0, 0.0]])
    assert not rest.scaled and list(rest.pretest(v)) == [True, False]
    assert rest.ratio(np.zeros(3), v[1]) == (0.051, p.arrival.velocity)


def test_the_final_rest_constraint_is_the_end_effector_speed(scaled):
    p, ro = scaled.plan.problem, scaled.rollout
    m = {x.quantity: x for x in scaled.feasibility.margins}[ARRIVAL[2]]
    lin, ang = frame_speeds(p.robot, ro.q[-1], ro.v[-1])
    worse = max((lin, p.arrival.speed), (ang, p.arrival.angular_speed),
                key=lambda pair: pair[0] / pair[1])
    assert (m.peak, m.limit) == pytest.approx(worse, rel=1e-9)
    # one tick before the end of a truncated run that is still moving: g > 0
    from planner.evaluation.constraints import evaluate
    from planner.sim.types import Rollout

    k = int(np.argmax(np.abs(ro.v).max(axis=1)))
    cut = Rollout(ro.t[:k + 1], ro.q[:k + 1], ro.v[:k + 1], ro.tau[:k + 1], ro.duration,
                  False, 0.0, 0.0)
    f = evaluate(cut, p.robot.limits, p.arrival, True, p.robot)
    rest = {x.quantity: x for x in f.margins}[ARRIVAL[2]]
    s, w = frame_speeds(p.robot, ro.q[k], ro.v[k])
    assert rest.g > 0 and rest.peak == pytest.approx(
        max((s, p.arrival.speed), (w, p.arrival.angular_speed),
            key=lambda pair: pair[0] / pair[1])[0], rel=1e-9)


@pytest.mark.parametrize("name", ["planar3", "ur5"])
def test_the_ros2_goal_velocity_keeps_the_end_effector_at_rest(name):
    from planner.output.ros2 import rest_tolerance

    p = planner.build_plan(name, arrival_band="scaled").problem
    robot, tol = p.robot, p.arrival
    result = SimpleNamespace(plan=SimpleNamespace(problem=p))
    rng = np.random.default_rng(5)
    grid = np.meshgrid(*[[-1.0, 1.0]] * robot.nv, indexing="ij")
    corners = np.array(grid).reshape(robot.nv, -1).T
    gains = []
    for _ in range(3):
        q = rng.uniform(-np.pi, np.pi, robot.nv)
        c = rest_tolerance(result, q)
        gains.append(c / tol.velocity)
        ratios = []
        for s in corners:  # every joint speed within c: the worst is at a corner
            lin, ang = frame_speeds(robot, q, c * s)
            ratios.append(max(lin / tol.speed, ang / tol.angular_speed))
        assert max(ratios) == pytest.approx(1.0, rel=1e-9)  # the largest such box
    assert min(gains) >= 1.0
    if name == "ur5":
        assert min(gains) > 1.2  # the configuration's own lever, not the worst one
    fixed = SimpleNamespace(plan=SimpleNamespace(problem=SimpleNamespace(
        robot=robot, arrival=ArrivalTolerance())))
    assert rest_tolerance(fixed, q) == ArrivalTolerance().velocity


def test_the_walk_back_before_the_end_of_the_motion_uses_the_exact_test():
    from planner.sim.types import Rollout

    plan = planner.build_plan("planar3", arrival_band="scaled")
    p = plan.problem
    q = np.asarray(plan.goal_q_dofs, dtype=float)  # at the goal: every pose error 0
    v = np.array([1.0, -1.0, 0.0]) * 0.5 * p.arrival.speed / robot_first_link(p.robot, q)
    speeds = [3.0, 3.0, 1.0, 1.0, 1.0, 1.0, 0.0]  # ticks 2.. at rest by J only
    n = len(speeds)
    ro = Rollout(np.arange(n) * 1e-3, np.tile(q, (n, 1)), np.array([s * v for s in speeds]),
                 np.zeros((n, 3)), 0.004, False, 0.0, 0.0, e_pos=np.zeros(n),
                 e_rot=np.zeros(n), motion_end=4)
    assert not RestTest.of(p).pretest(ro.v[2:3])[0]
    assert arrival_time(p, ro) == ro.t[2] == measure(p, ro).arrival_time
    from planner.baselines.bounds import profile_arrival

    profile = SimpleNamespace(t=ro.t, q=ro.q, v=ro.v)  # the bound's perfectly tracked motion
    assert profile_arrival(p, profile) == ro.t[2]
