"""Robust minimum time (issue 25, docs/robustness.md): the perturbed plant, the
uncertainty's samples, the robust search and its options."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from planner.api import build_plan
from planner.cli.plan import main
from planner.core.exceptions import ConfigError
from planner.evaluation.uncertainty import Uncertainty
from planner.model.robot import RobotModel
from planner.run import solve, solve_robust
from planner.search.robust import robust_search, sample_runner
from planner.sim.backends import PythonBackend
from planner.sim.plant import COULOMB_VELOCITY, Plant, perturbed_model
from planner.sim.simulator import simulate_batch
from tests.conftest import PLANAR3

QUICK = {"order": 5, "population": 8, "generations": 4, "seed": 3}


@pytest.fixture(scope="module")
def problem():
    return build_plan("planar3", order=5).problem


def _nominal_plant(robot, **kw):
    return Plant(perturbed_model(robot.model, robot.frame_id), np.zeros(robot.nv),
                 np.zeros(robot.nv), nominal_model=True, **kw)


def test_zero_perturbation_is_the_nominal_model(problem):
    r = problem.robot
    assert perturbed_model(r.model, r.frame_id, 0.0, None, None, np.ones(3), np.ones(3),
                           np.ones(3)) is r.model


@pytest.mark.parametrize("delay", [0])
def test_delay_zero_equals_todays_loop(problem, delay):
    ref = problem.reference(1.6)
    a = simulate_batch(problem.controller, [ref], problem.q0, problem.settings,
                       backend="python")[0]
    b = simulate_batch(problem.controller, [ref], problem.q0, problem.settings,
                       backend=PythonBackend(),
                       plants=[_nominal_plant(problem.robot, delay=delay)])[0]
    for x, y in ((a.q, b.q), (a.v, b.v), (a.tau, b.tau), (a.e_pos, b.e_pos)):
        assert np.array_equal(x, y)


def test_delay_holds_the_first_command(problem):
    ref = problem.reference(1.6)
    ro = simulate_batch(problem.controller, [ref], problem.q0, problem.settings,
                        backend=PythonBackend(), plants=[_nominal_plant(problem.robot, delay=3)])[0]
    free = simulate_batch(problem.controller, [ref], problem.q0, problem.settings,
                          backend="python")[0]
    assert np.array_equal(ro.tau[:4], np.tile(free.tau[0], (4, 1)))
    assert not np.array_equal(ro.tau, free.tau)


def test_a_run_does_not_depend_on_its_batch(problem):
    r = problem.robot
    plants = [Plant(perturbed_model(r.model, r.frame_id, m), np.full(3, 0.1), np.zeros(3),
                    noise_q=1e-4, seed=i) for i, m in enumerate([0.2, 0.4, 0.6])]
    refs = [problem.reference(t) for t in (1.7, 1.8, 1.9)]
    together = simulate_batch(problem.controller, refs, problem.q0, problem.settings,
                              backend=PythonBackend(), plants=plants)
    for ref, plant, ro in zip(refs, plants, together, strict=True):
        alone = simulate_batch(problem.controller, [ref], problem.q0, problem.settings,
                               backend=PythonBackend(), plants=[plant])[0]
        assert np.array_equal(alone.tau, ro.tau)


FRICTION_URDF = PLANAR3.read_text().replace(
    '<limit lower="-3.0" upper="3.0" velocity="10" effort="25"/>',
    '<limit lower="-3.0" upper="3.0" velocity="10" effort="25"/>\n'
    '    <dynamics damping="0.7" friction="0.4"/>')


def test_friction_from_the_urdf_follows_the_stated_law(tmp_path):
    path = tmp_path / "planar3_friction.urdf"
    path.write_text(FRICTION_URDF)
    plan = build_plan(str(path), q0=[0.5236, 0.2618, 0.2618], goal=[1.3, 1.9, 1.2],
                      kp=200, kd=30, integrator="euler", **QUICK)
    p = plan.problem
    unc = Uncertainty.from_spec({"robust.samples": 1})
    (sample,) = unc.draw(p.robot)
    assert np.array_equal(sample.plant.viscous, [0.0, 0.7, 0.0])
    assert np.array_equal(sample.plant.coulomb, [0.0, 0.4, 0.0])
    ro = simulate_batch(p.controller, [p.reference(1.8)], p.q0, p.settings,
                        backend=PythonBackend(), plants=[sample.plant])[0]
    model, data, h = p.robot.model, p.robot.model.createData(), p.settings.h
    for k in (5, 200, 900):  # semi-implicit Euler, one step per tick, by hand
        v = ro.v[k]
        tau_f = np.array([0.0, 0.7 * v[1] + 0.4 * np.tanh(v[1] / COULOMB_VELOCITY), 0.0])
        a = pin.aba(model, data, p.robot.q_from_dofs(ro.q[k]), v, ro.tau[k] - tau_f)
        np.testing.assert_allclose(ro.v[k + 1], v + h * a, rtol=1e-12, atol=1e-12)
    assert abs(ro.v[200, 1]) > 1e-3  # the friction acted
    none = Uncertainty.from_spec({"robust.friction": "none", "robust.samples": 1})
    assert not none.draw(p.robot)[0].plant.has_friction


def test_zero_payload_and_zero_error_give_the_nominal_t_f_bit_for_bit():
    nominal = solve(build_plan("planar3", **QUICK))
    robust = solve_robust(build_plan("planar3", payload=0, mass_error=0.0, **QUICK))
    assert robust.nominal.t_f == nominal.t_f
    assert robust.t_f == nominal.t_f
    assert robust.price == (0.0, 0.0)


def test_robust_t_f_holds_every_sample_and_is_not_below_the_nominal():
    plan = build_plan("planar3", payload="0..0.3", mass_error=0.05, samples=3, **QUICK)
    result = solve_robust(plan)
    assert result.t_f >= result.nominal.t_f
    assert result.t_f > result.nominal.t_f  # this uncertainty costs time
    assert all(ev.feasible for ev in result.outcome.evaluations)
    p = plan.problem
    for s in result.samples:  # each alone, in full (no early stop)
        ro = simulate_batch(p.controller, [p.reference(result.t_f)], p.q0, p.settings,
                            backend=PythonBackend(), plants=[s.plant])[0]
        assert p.check(ro).feasible, s.label
    worst = {(w.joint, w.quantity): w for w in result.worst}
    assert min(w.margin for w in worst.values()) >= 0
    data = result.to_dict()
    assert data["robust"]["robust_t_f"] == result.t_f
    assert data["robust"]["uncertainty"]["payload_kg"] == [0.0, 0.3]
    # the same pairs run one by one (as workers would) give the same robust T_f
    samples = result.samples
    batch = sample_runner(p, samples)
    one_by_one = robust_search(p, samples, result.nominal.t_f, plan.search.polish_resolution,
                               plan.search.t_max,
                               runner=lambda pairs: [batch([x])[0] for x in pairs])
    assert one_by_one.t_f == result.t_f


def test_samples_are_seeded_and_include_the_corners():
    robot = RobotModel.from_urdf(PLANAR3)
    unc = Uncertainty.from_spec({"robust.payload": "0..1", "robust.mass_error": 0.1,
                                 "robust.samples": 5}, seed=7)
    a, b = unc.draw(robot), unc.draw(robot)
    assert [s.values for s in a] == [s.values for s in b]
    assert [s.label for s in a[:4]] == [f"corner {i}" for i in range(1, 5)]
    assert {s.values["payload"] for s in a[:4]} == {0.0, 1.0}
    assert len(a) == 9
    sobol = Uncertainty.from_spec({"robust.payload": "0..1", "robust.sampler": "sobol",
                                   "robust.samples": 4}).draw(robot)
    assert len(sobol) == 6
    heavy = a[2].plant.model  # corner 3: 1 kg at the tool frame, masses -10 %
    nominal = sum(Y.mass for Y in robot.model.inertias)
    assert sum(Y.mass for Y in heavy.inertias) == pytest.approx(0.9 * nominal + 1.0)


@pytest.mark.parametrize("args, words", [
    (["--payload", "-1"], "--payload"),
    (["--payload", "2..1"], "low end"),
    (["--payload", "a..b"], "--payload"),
    (["--mass-error", "1.5"], "--mass-error"),
    (["--delay", "-2"], "--delay"),
    (["--payload-com", "1", "2"], "--payload-com"),
    (["--viscous", "-0.1"], "--viscous"),
    (["--samples", "-3"], "--samples"),
])
def test_bad_uncertainty_is_a_one_line_exit_2(capsys, args, words):
    assert main(["--robot", "planar3", "--quiet", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]


def test_toml_and_api_state_the_same_uncertainty(tmp_path):
    toml = tmp_path / "robust.toml"
    toml.write_text('[robust]\npayload = "0.5..1"\nmass_error = 0.1\ndelay = 1\nsamples = 4\n')
    a = Uncertainty.from_spec(build_plan("planar3", config=str(toml)).spec)
    b = Uncertainty.from_spec(build_plan("planar3", payload=[0.5, 1], mass_error=0.1, delay=1,
                                         samples=4).spec)
    assert a.to_dict() == b.to_dict()
    with pytest.raises(ConfigError):
        Uncertainty.from_spec({"robust.sampler": "grid"})


