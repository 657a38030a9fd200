"""``--topp-grid``: the points of the TOPP-RA path grid behind ``--timing topp``.

The profile's duration T0 converges to the grid limit (planner.reference.timing.grid_limit,
itself an extrapolation from three grids) like 1/N, so a finer grid must land closer to
it; the option reaches a sequence's segment profiles too, and a grid of too few points is
refused before any TOPP-RA run.
"""

from __future__ import annotations

import pytest

from planner import build as config
from planner.core.exceptions import ConfigError
from planner.reference.timing import TOPP_GRID, grid_limit
from tests.conftest import planar3_spec


def topp_problem(**overrides):
    return config.build(planar3_spec(**{"task.timing": "topp", **overrides})).problem


def test_a_finer_grid_comes_closer_to_the_grid_limit():
    coarse, fine = topp_problem(), topp_problem(**{"task.topp_grid": 2001})
    assert coarse.profile.n_grid == TOPP_GRID == 501 and fine.profile.n_grid == 2001
    limit = grid_limit(coarse).value
    gap = [p.profile.duration / limit - 1.0 for p in (coarse, fine)]
    # T0 - L ~ a / N: four times the points, about a quarter of the gap (measured 0.93 %
    # and 0.27 % on planar3), and never below the limit
    assert 0.0 < gap[1] < 0.4 * gap[0], gap
    assert fine.toppra_duration == fine.profile.duration


def test_the_grid_reaches_each_segment_of_a_sequence(tmp_path):
    from tests.reference.test_sequence import _plan

    p = _plan(tmp_path, timing="topp", topp_grid=301).problem
    assert len(p.segment_profiles) == 2 and {s.n_grid for s in p.segment_profiles} == {301}


@pytest.mark.parametrize("points", [0, 10, 2.5])
def test_too_few_points_are_refused(points):
    with pytest.raises(ConfigError, match=r"topp.grid .*at least 11 points"):
        topp_problem(**{"task.topp_grid": points})


def test_under_poly_the_grid_is_a_note():
    from planner.core.exceptions import render

    plan = config.build(planar3_spec(**{"task.topp_grid": 1001}))
    assert plan.problem.profile is None
    notes = [render(n, cli=True) for n in plan.notes]
    assert "--topp-grid is read by --timing topp only" in notes, notes
    assert not any("topp_grid" in render(n) for n in config.build(planar3_spec()).notes)
