"""Timing laws along the straight path (planner.reference.timing) and the osc controller.

The topp law is checked against its definition (the triangular average of the
profile by quadrature; rest to rest, monotone, continuous acceleration and jerk, jerk
and snap bounds, derivatives that are the derivatives); osc against the
physics it promises (with an exact model the task error stays at integration size,
while J^T-PD lags by Kd/Kp); both backends against each other.
"""

import numpy as np
import pinocchio as pin
import pytest

from planner import build as config
from planner.control.base import Gains
from planner.control.osc_gains import osc_gains
from planner.core.exceptions import ConfigError, render
from planner.evaluation.problem import PlanningProblem
from planner.reference.timing import SmoothedTopp, ToppProfile
from planner.run import solve
from planner.search.ga import GASettings
from planner.sim.simulator import simulate
from tests.conftest import needs_kernel, planar3_spec, rotated_base_problem


def trapezoid_profile() -> ToppProfile:
    """A bang-coast-bang speed profile on a uniform grid of s (a hand-made 'TOPP-RA')."""
    grid = np.linspace(0.0, 1.0, 201)
    speed = np.minimum(np.minimum(np.sqrt(2 * 8.0 * grid), 1.6), np.sqrt(2 * 5.0 * (1 - grid)))
    return ToppProfile.from_speeds(grid, speed)


@pytest.mark.parametrize("w", [0.01, 0.1, 0.3])
def test_topp_law_is_rest_to_rest_monotone_and_smooth(w):
    law = SmoothedTopp(trapezoid_profile(), w, 1.7)
    t = np.linspace(0.0, 1.7, 170001)
    s, sd, sdd, jerk = (law.evaluate(t, k) for k in (0, 1, 2, 3))
    assert s[0] == pytest.approx(0.0, abs=1e-12) and s[-1] == pytest.approx(1.0, abs=1e-12)
    for x in (sd, sdd, jerk):  # at rest, and starting and stopping without a jerk step
        assert x[0] == pytest.approx(0.0, abs=1e-6) and x[-1] == pytest.approx(0.0, abs=1e-6)
    p = law.profile
    W, scale = w * p.duration, (p.duration * (1 + w)) / 1.7
    # monotone to the round-off of a second difference of SS over h = W / 2
    round_off = 8 * np.finfo(float).eps * (p.SS[-1] + p.S[-1] * W) / (W / 2) ** 2
    assert np.all(sd >= -1e-12) and np.all(np.diff(s) >= -round_off)
    # derivatives are the derivatives (central differences)
    h = t[1] - t[0]
    np.testing.assert_allclose((s[2:] - s[:-2]) / (2 * h), sd[1:-1], atol=1e-6 * sd.max())
    np.testing.assert_allclose((sd[2:] - sd[:-2]) / (2 * h), sdd[1:-1], atol=1e-3 * abs(sdd).max())
    np.testing.assert_allclose((sdd[2:] - sdd[:-2]) / (2 * h), jerk[1:-1],
                               atol=2e-2 * abs(jerk).max())
    # a continuous jerk, |jerk| <= 4 max|a| / W and |snap| <= 16 max|a| / W^2 (in the
    # law's own time, W = w T0)
    a_max = np.abs(p.a).max()
    assert np.abs(jerk).max() <= 4 * a_max / W * scale**3 * (1 + 1e-6)
    assert np.abs(np.diff(jerk)).max() / h <= 16 * a_max / W**2 * scale**4 * (1 + 1e-6)


@pytest.mark.parametrize("w", [0.02, 0.2])
def test_topp_law_is_the_triangular_average_of_the_profile(w):
    # the definition by quadrature: s_W(x) = integral of (h - |u|) / h^2 s(x + u) over
    # |u| <= h, h = W / 2, at the law's time x = t (T0 + W) / T_f - h
    T_f = 1.7
    law = SmoothedTopp(trapezoid_profile(), w, T_f)
    p = law.profile
    h = 0.5 * w * p.duration
    u = np.linspace(-h, h, 20001)
    kernel = (h - np.abs(u)) / h**2
    t = np.linspace(0.0, T_f, 341)
    x = t * (p.duration + 2 * h) / T_f - h
    for k in (0, 1):  # s and s_dot
        quadrature = [np.trapezoid(kernel * p.integral(xi + u, k), u) for xi in x]
        scale = ((p.duration + 2 * h) / T_f) ** k
        np.testing.assert_allclose(law.evaluate(t, k), scale * np.array(quadrature),
                                   atol=1e-8 * scale * (1 + 10 * k))


def test_topp_law_past_the_end_holds():
    law = SmoothedTopp(trapezoid_profile(), 0.05, 1.0)
    assert law.evaluate(np.array([1.0, 1.5]), 0).tolist() == [1.0, 1.0]
    assert law.evaluate(np.array([1.5]), 2).tolist() == [0.0]


def test_topp_reference_rates_match_the_positions():
    plan = config.build(planar3_spec(**{"task.timing": "topp"}))
    p = plan.problem
    ref = p.reference(1.2, (0.05,))
    dt, n = 1e-4, 13000
    _, _, z = ref.sample(dt, n)
    vel, acc = ref.rates(dt, n)
    np.testing.assert_allclose((z[2:] - z[:-2]) / (2 * dt), vel[1:-1], atol=1e-6 * abs(vel).max())
    np.testing.assert_allclose(z[0], p.task.coordinates(p.start)[p.task.indices], atol=1e-12)
    assert np.all(vel[-1] == 0.0) and np.all(acc[-1] == 0.0)


@pytest.mark.parametrize("backend", ["python"])
def test_osc_tracks_where_jtpd_lags(backend):
    """Exact model: the osc error stays at integration size, the J^T-PD error is of
    the order of the reference speed times Kd / Kp."""
    errors = {}
    for law in ("jtpd", "osc"):
        plan = config.build(planar3_spec(**{"controller.law": law, "simulation.backend": backend}))
        p = plan.problem
        ro = simulate(p.controller, p.reference(2.0), p.q0, p.settings, record=True,
                      backend=backend)
        errors[law] = float(np.abs(ro.z - ro.z_d).max())
    assert errors["osc"] < 1e-3
    assert errors["jtpd"] > 0.05


def test_osc_gains_rule():
    plan = config.build(planar3_spec(**{"controller.law": "osc"}))
    tuning = plan.tuning
    assert tuning.source == "auto"
    assert tuning.hl_max == pytest.approx(0.4, rel=0.02)
    np.testing.assert_allclose(tuning.kd, 2 * 0.7 * tuning.omega, rtol=0.02)
    with pytest.raises(ConfigError, match="diverges"):
        osc_gains(plan.problem.task, 1000.0, [2000.0])


@needs_kernel
def test_osc_backends_agree_with_base_frame_null_space_and_gravity(urdf_factory):
    p = rotated_base_problem(urdf_factory, "0 0.6 0.8", substeps=2)
    # a short move: the osc null-space motion of this 4-DOF arm reaches a singular J on
    # the fixture's longer one
    goal = pin.SE3(p.goal.rotation, p.start.translation + np.array([0.01, -0.01, 0.01]))
    osc = PlanningProblem(p.robot, p.task, Gains.create(1e4, 140.0, 3, null_damping=0.05),
                          p.q0, goal, order=5, settings=p.settings, timing="poly",
                          controller_law="osc")
    assert osc.controller._null and not osc.controller.gravity_free
    runs = [simulate(osc.controller, osc.reference(0.6), osc.q0, osc.settings, record=True,
                     backend=b) for b in ("python", "compiled")]
    py, cc = runs
    assert not py.diverged and cc.n_samples == py.n_samples
    for name in ("q", "v", "tau"):
        a, b = getattr(py, name), getattr(cc, name)
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-9 * np.abs(a).max(), err_msg=name)
    assert np.abs(py.z - py.z_d).max() < 1e-3


def test_topp_rejects_boundary_rates_and_unknown_names():
    with pytest.raises(ConfigError, match="rest to rest"):
        config.build(planar3_spec(**{"task.timing": "topp", "task.v0": [0.1, 0, 0]}))
    with pytest.raises(ConfigError, match="choose one of"):
        config.build(planar3_spec(**{"task.timing": "ruckig"}))
    with pytest.raises(ConfigError, match="choose one of"):
        config.build(planar3_spec(**{"controller.law": "pid"}))


def test_each_law_notes_the_gain_options_of_the_other():
    def notes(plan):
        return " | ".join(render(n, cli=True) for n in plan.notes)

    jtpd = config.build(planar3_spec(**{"controller.omega": 5.0, "controller.zeta": 1.0}))
    assert "--omega and --zeta set the gains of --controller osc" in notes(jtpd)
    plain = config.build(planar3_spec())
    assert jtpd.problem.gains.kp.tolist() == plain.problem.gains.kp.tolist()
    osc = config.build(planar3_spec(**{"controller.law": "osc", "controller.kp": [9.0]}))
    assert "are not used by --controller osc" in notes(osc)
    assert "not used by" not in notes(plain)


def test_shaped_search_plans_and_records_the_family():
    spec = planar3_spec(**{"task.timing": "topp", "controller.law": "osc",
                           "search.population": 8, "search.generations": 4,
                           "search.elites": 2})
    result = solve(config.build(spec))
    assert result.feasible
    (w,) = result.shape
    lo, hi = result.plan.problem.shape_bounds[0]
    assert lo <= w <= hi
    d = result.to_dict()
    assert d["inputs"]["timing"]["family"] == "topp"
    assert d["inputs"]["timing"]["parameters"] == {"smoothing": w}
    assert d["inputs"]["controller"]["name"] == "osc"
    assert len(d["series"]["z_d"]) == len(d["series"]["t"])
    # the recorded z_d is the reference of the plan at every tick
    p = result.plan.problem
    _, _, z_d = p.reference(result.t_f, result.shape).sample(p.settings.dt, len(result.t))
    np.testing.assert_array_equal(result.z_d, z_d)
    again = solve(config.build(spec))
    assert (again.t_f, again.shape) == (result.t_f, result.shape)


def test_ga_settings_interval_still_checked():
    with pytest.raises(ConfigError):
        GASettings(t_min=2.0, t_max=1.0)


def test_osc_redundant_arm_follows_the_minimum_norm_joint_path(urdf_factory):
    """4 DOF, 3 task rows: the self-motion is damped towards q_dot = J^+ z_dot, the path
    that planner.baselines.bounds.joint_path (minimum-norm Gauss-Newton steps) computes."""
    from planner.baselines.bounds import joint_path

    p = rotated_base_problem(urdf_factory, "0 0.6 0.8", substeps=1)
    goal = pin.SE3(p.goal.rotation, p.start.translation + np.array([0.03, -0.03, 0.03]))
    osc = PlanningProblem(p.robot, p.task, Gains.create(1e4, 140.0, 3, null_damping=140.0),
                          p.q0, goal, order=5, settings=p.settings, controller_law="osc")
    ref = osc.reference(1.5)
    ro = simulate(osc.controller, ref, osc.q0, osc.settings, record=True, backend="python")
    assert not ro.diverged
    path = joint_path(osc)
    k = ro.t <= 1.5
    s = (ro.z_d[k] - ro.z_d[0]) @ (ro.z_d[-1] - ro.z_d[0]) / np.sum((ro.z_d[-1] - ro.z_d[0]) ** 2)
    drift = np.abs(ro.q[k] - path(np.clip(s, 0, 1))).max()
    assert drift < 2e-4
