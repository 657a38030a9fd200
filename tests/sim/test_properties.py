"""Property-based tests (hypothesis) of the limit checker, planner.evaluation.constraints.evaluate.

Random limits and random sampled motions are checked against a direct, sample-by-sample
restatement of eq. 6 (every joint inside its position, velocity and effort limit at every
controller tick) plus the arrival conditions. The checker's normalised constraint vector
must agree with it in sign, and its reported peaks, times and margins must be the real
ones.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from planner.evaluation.constraints import (
    ARRIVAL,
    DIVERGED,
    ArrivalTolerance,
    evaluate,
    n_constraints,
)
from planner.model.robot import JointLimits
from planner.sim.types import Rollout

DT = 0.01
TOL = ArrivalTolerance(position=5e-3, orientation=1e-2, velocity=5e-2)


def _floats(lo: float, hi: float):
    # no subnormals: a limit of 5e-324 rad makes (lower - q) / span underflow to 0
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False, allow_subnormal=False,
                     width=64)


@st.composite
def cases(draw, nv=None, n=None):
    """(limits, rollout, has_orientation): 1-4 joints, some continuous, 1-30 samples."""
    nv = nv or draw(st.integers(1, 4))
    n = n or draw(st.integers(1, 30))
    lower = draw(arrays(float, nv, elements=_floats(-4.0, 1.0)))
    span = draw(arrays(float, nv, elements=_floats(0.05, 5.0)))
    continuous = draw(arrays(bool, nv))
    upper = np.where(continuous, np.inf, lower + span)
    lower = np.where(continuous, -np.inf, lower)
    velocity = draw(arrays(float, nv, elements=_floats(0.1, 10.0)))
    effort = draw(arrays(float, nv, elements=_floats(0.1, 100.0)))
    limits = JointLimits(tuple(f"j{i}" for i in range(nv)), lower, upper, velocity, effort)
    q = draw(arrays(float, (n, nv), elements=_floats(-6.0, 7.0)))
    v = draw(arrays(float, (n, nv), elements=_floats(-12.0, 12.0)))
    tau = draw(arrays(float, (n, nv), elements=_floats(-120.0, 120.0)))
    rollout = Rollout(
        t=np.arange(n) * DT,
        q=q,
        v=v,
        tau=tau,
        duration=max(n - 1, 1) * DT / 2,
        final_position_error=draw(_floats(0.0, 1e-2)),
        final_orientation_error=draw(_floats(0.0, 2e-2)),
    )
    return limits, rollout, draw(st.booleans())


def direct_check(lim: JointLimits, ro: Rollout, has_orientation: bool) -> dict:
    """Eq. 6 and arrival, sample by sample: (joint, quantity) -> satisfied."""
    ok = {}
    for j, name in enumerate(lim.names):
        if math.isfinite(lim.lower[j]):
            ok[name, "position"] = all(lim.lower[j] <= x <= lim.upper[j] for x in ro.q[:, j])
        ok[name, "velocity"] = all(abs(x) <= lim.velocity[j] for x in ro.v[:, j])
        ok[name, "effort"] = all(abs(x) <= lim.effort[j] for x in ro.tau[:, j])
    ok["end_effector", "arrival_position"] = ro.final_position_error <= TOL.position
    if has_orientation:
        ok["end_effector", "arrival_orientation"] = ro.final_orientation_error <= TOL.orientation
    ok["end_effector", "arrival_rest"] = max(abs(x) for x in ro.v[-1]) <= TOL.velocity
    return ok


def near_tie(lim: JointLimits, ro: Rollout) -> bool:
    """A value within 1e-12 (relative) of its bound, where the normalised g = x / limit - 1
    may round to 0; the checker is exact only up to that rounding."""
    bounds = [(np.abs(ro.v), lim.velocity), (np.abs(ro.tau), lim.effort)]
    close = any(np.any(np.isclose(a, b, rtol=1e-12, atol=0)) for a, b in bounds)
    rest = np.max(np.abs(ro.v[-1]))
    return close or math.isclose(rest, TOL.velocity, rel_tol=1e-12)


@settings(max_examples=300, deadline=None)
@given(cases())
def test_feasible_exactly_when_every_sample_is_within_its_limits(case):
    lim, ro, has_rot = case
    assume(not near_tie(lim, ro))
    f = evaluate(ro, lim, TOL, has_rot)
    expected = direct_check(lim, ro, has_rot)
    assert f.feasible == all(expected.values())
    got = {(m.joint, m.quantity): m.ok for m in f.margins}
    assert got == expected


@settings(max_examples=200, deadline=None)
@given(cases())
def test_constraint_vector_layout_and_sign(case):
    """g has 3 nv + 3 entries [position | velocity | effort | arrival]; g <= 0 where the
    constraint holds; unchecked entries (continuous joints, no orientation) stay at -1."""
    lim, ro, has_rot = case
    assume(not near_tie(lim, ro))
    nv = len(lim.names)
    f = evaluate(ro, lim, TOL, has_rot)
    assert f.g.shape == (n_constraints(nv),) == (3 * nv + len(ARRIVAL),)
    assert np.all(np.isfinite(f.g))
    expected = direct_check(lim, ro, has_rot)
    for j, name in enumerate(lim.names):
        for block, quantity in enumerate(("position", "velocity", "effort")):
            g = f.g[block * nv + j]
            if (name, quantity) in expected:
                assert (g <= 0) == expected[name, quantity]
            else:
                assert g == -1.0
    for k, quantity in enumerate(ARRIVAL):
        g = f.g[3 * nv + k]
        if ("end_effector", quantity) in expected:
            assert (g <= 0) == expected["end_effector", quantity]
        else:
            assert g == -1.0
    assert f.feasible == bool(np.all(f.g <= 0))


@settings(max_examples=200, deadline=None)
@given(cases())
def test_reported_peaks_times_and_margins_are_the_real_ones(case):
    lim, ro, has_rot = case
    f = evaluate(ro, lim, TOL, has_rot)
    by_key = {(m.joint, m.quantity): m for m in f.margins}
    for j, name in enumerate(lim.names):
        for quantity, series, limit in (("velocity", ro.v, lim.velocity),
                                        ("effort", ro.tau, lim.effort)):
            m = by_key[name, quantity]
            k = int(np.argmax(np.abs(series[:, j])))
            assert m.peak == abs(series[k, j]) == np.max(np.abs(series[:, j]))
            assert m.time == ro.t[k]
            assert m.limit == limit[j]
            assert math.isclose(m.margin, 1.0 - m.peak / m.limit, rel_tol=1e-12, abs_tol=1e-15)
        if (name, "position") in by_key:
            m = by_key[name, "position"]
            assert m.peak in (ro.q[:, j].max(), ro.q[:, j].min())
            assert m.limit in (lim.lower[j], lim.upper[j])
            assert ro.q[int(round(m.time / DT)), j] == m.peak
            # the worse side is reported: the margin is the smaller of the two
            span = lim.upper[j] - lim.lower[j]
            worst = min((lim.upper[j] - ro.q[:, j].max()) / span,
                        (ro.q[:, j].min() - lim.lower[j]) / span)
            assert math.isclose(m.margin, worst, rel_tol=1e-12, abs_tol=1e-15)


@settings(max_examples=100, deadline=None)
@given(cases(), _floats(0.01, 100.0))
def test_normalised_constraints_do_not_depend_on_units(case, scale):
    """Scaling a quantity and its limit together (other units) leaves g unchanged."""
    lim, ro, has_rot = case
    scaled_lim = JointLimits(lim.names, lim.lower * scale, lim.upper * scale,
                             lim.velocity * scale, lim.effort * scale)
    scaled = Rollout(t=ro.t, q=ro.q * scale, v=ro.v * scale, tau=ro.tau * scale,
                     duration=ro.duration, final_position_error=ro.final_position_error,
                     final_orientation_error=ro.final_orientation_error)
    nv = len(lim.names)
    g = evaluate(ro, lim, TOL, has_rot).g[: 3 * nv]
    g_scaled = evaluate(scaled, scaled_lim, TOL, has_rot).g[: 3 * nv]
    np.testing.assert_allclose(g_scaled, g, rtol=1e-9, atol=1e-12)


@settings(max_examples=150, deadline=None)
@given(cases(), st.data())
def test_a_worse_sample_never_looks_better(case, data):
    """Raising one |torque| or |velocity| sample never lowers its constraint or the total
    violation, and a value beyond the limit is always caught."""
    lim, ro, has_rot = case
    nv, n = len(lim.names), len(ro.t)
    j = data.draw(st.integers(0, nv - 1))
    k = data.draw(st.integers(0, n - 1))
    which = data.draw(st.sampled_from(["v", "tau"]))
    factor = data.draw(_floats(1.0, 10.0))
    before = evaluate(ro, lim, TOL, has_rot)
    series = getattr(ro, which).copy()
    limit = (lim.velocity if which == "v" else lim.effort)[j]
    series[k, j] = math.copysign(max(abs(series[k, j]), 1e-3) * factor, series[k, j]) + (
        math.copysign(limit * 1.01, series[k, j]) if factor > 5 else 0.0)
    worse = Rollout(**{**ro.__dict__, which: series})
    after = evaluate(worse, lim, TOL, has_rot)
    idx = (nv if which == "v" else 2 * nv) + j
    assert after.g[idx] >= before.g[idx]
    total = lambda f: float(np.sum(np.maximum(f.g, 0.0)))  # noqa: E731
    assert total(after) >= total(before)
    if abs(series[k, j]) > limit * (1 + 1e-9):
        assert not after.feasible and after.g[idx] > 0


@settings(max_examples=100, deadline=None)
@given(cases(), st.data(), st.sampled_from([np.nan, np.inf, -np.inf]))
def test_non_finite_samples_are_never_feasible(case, data, bad):
    """A NaN or infinite velocity or torque (a blown-up simulation that was not flagged)
    must not pass as a feasible motion."""
    lim, ro, has_rot = case
    j = data.draw(st.integers(0, len(lim.names) - 1))
    k = data.draw(st.integers(0, len(ro.t) - 1))
    which = data.draw(st.sampled_from(["v", "tau"]))
    series = getattr(ro, which).copy()
    series[k, j] = bad
    f = evaluate(Rollout(**{**ro.__dict__, which: series}), lim, TOL, has_rot)
    assert not f.feasible
    assert np.all(np.isfinite(f.g)) and np.max(f.g) > 0


@settings(max_examples=50, deadline=None)
@given(cases())
def test_a_diverged_run_is_infeasible_whatever_its_samples(case):
    lim, ro, has_rot = case
    f = evaluate(Rollout(**{**ro.__dict__, "diverged": True}), lim, TOL, has_rot)
    assert not f.feasible and f.diverged
    assert np.all(f.g == DIVERGED)
    assert "diverged" in f.describe_violation()


@settings(max_examples=150, deadline=None)
@given(cases())
def test_the_violation_named_to_the_user_is_the_worst_one(case):
    lim, ro, has_rot = case
    f = evaluate(ro, lim, TOL, has_rot)
    text = f.describe_violation()
    if f.feasible:
        assert text == "nothing"
        assert all(m.margin >= 0 for m in f.margins)
        return
    worst = min(f.margins, key=lambda m: m.margin)
    assert worst.margin < 0 and f.violated[0] is worst
    assert worst.quantity in text
    if worst.joint != "end_effector":
        assert f"joint '{worst.joint}'" in text
    assert f.active is worst
