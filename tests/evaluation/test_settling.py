"""ISO 9283 figures (planner.evaluation.settling) on hand-built series, the planner's
arrival rule on the same series, and the horizon that grows when it binds (issue 23)."""

from __future__ import annotations

import numpy as np
import pytest

from planner.evaluation.settling import stabilisation
from planner.evaluation.tracking import arrival_index

T = np.arange(10) * 0.1


def test_the_planner_rule_and_the_standard_agree_on_the_same_series():
    # distance to the attained position: enters the band (0.1) at t = 0.3, leaves at 0.5,
    # re-enters at 0.6 for good
    dist = np.array([1.0, 0.5, 0.2, 0.08, 0.05, 0.15, 0.09, 0.04, 0.01, 0.0])
    first, settled, over = stabilisation(T, dist, 0.1)
    assert first == pytest.approx(0.3) and settled == pytest.approx(0.6)
    assert over == pytest.approx(0.15)  # the largest distance after the first entry
    # the planner's rule with the same band around the same pose and no rest test
    k = arrival_index(dist, None, np.zeros_like(dist), (0.1, 1.0, 1.0))
    assert T[k] == settled


def test_a_series_that_never_leaves_the_band_again_has_no_overshoot():
    dist = np.array([1.0, 0.5, 0.09, 0.05, 0.02, 0.0, 0.0, 0.0, 0.0, 0.0])
    first, settled, over = stabilisation(T, dist, 0.1)
    assert first == settled == pytest.approx(0.2) and over == 0.0


def test_a_series_outside_the_band_at_the_end_has_not_settled():
    dist = np.array([1.0, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.2])
    first, settled, over = stabilisation(T, dist, 0.1)
    assert first is None and settled is None and np.isnan(over)
    assert arrival_index(dist, None, np.zeros_like(dist), (0.1, 1.0, 1.0)) is None


def test_result_reports_iso_figures_and_the_overshoot_definition():
    import planner

    r = planner.plan("planar3", order=5, seed=1)
    d = r.to_dict()["result"]
    iso = d["iso9283"]
    assert iso["band"]["position_m"] == pytest.approx(1e-3 * 3.04, rel=0.01)
    assert iso["position"]["stabilisation_time_s"] == pytest.approx(0.484)
    assert iso["position"]["overshoot_m"] == pytest.approx(0.0129, abs=1e-4)
    assert "ISO 9283" in d["overshoot_definition"]
    text = r.summary()
    assert "ISO 9283 figures: position stabilisation 0.484 s" in text
    assert "* overshoot per component" in text
    assert d["horizon"] == {"settle_given_s": 1.0, "settle_s": 1.0, "grown": False,
                            "binds": False, "censored_t_f": None}


def test_a_short_horizon_that_binds_is_grown():
    import planner

    r = planner.plan("planar3", order=5, settle=0.5, seed=1)
    assert r.arrival_time == pytest.approx(2.461, abs=5e-4)  # 2.624 s before issue 23
    h = r.to_dict()["result"]["horizon"]
    assert h["grown"] and h["settle_s"] == 1.0 and not h["binds"]
    assert "horizon: grown from settle = 0.5 s to 1 s" in r.summary()


def test_the_batched_log3_is_pinocchios():
    import numpy as np
    import pinocchio as pin

    from planner.evaluation.settling import log3_batch

    rng = np.random.default_rng(3)
    axes = rng.normal(size=(60, 3))
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    angles = np.concatenate([rng.uniform(0, np.pi, 40), [0.0, 1e-12, 1e-9, 1e-6, 1e-4],
                             np.pi - np.array([1e-2, 2e-3, 1e-3, 5e-4, 1e-6, 0.0]),
                             rng.uniform(0, 0.01, 9)])
    R = np.array([pin.exp3(a * w) for a, w in zip(angles, axes, strict=True)])
    expected = np.array([pin.log3(r) for r in R])
    np.testing.assert_allclose(log3_batch(R), expected, atol=1e-9)
