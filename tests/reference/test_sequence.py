"""Sequences of segments (#24): dwells at stops, the TOPP-RA timing of all-stop sequences,
and what the criteria searches do with a sequence (docs/work-cells.md)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from planner.cli.plan import main
from planner.core.exceptions import EXIT_BAD_INPUT

TINY = ["--population", "4", "--generations", "2", "--elites", "1", "--quiet"]

# Two stops: part way, then on to the UR5's default goal configuration.
TWO_STOPS = """
[[segment]]
name = "first"
goal_q = [0.5, -1.3, 1.3, -1.5708, -1.5708, 0.25]
{extra}
[[segment]]
name = "shelf"
goal_q = [1.0, -1.0, 1.0, -1.5708, -1.5708, 0.5]
"""


def _plan(tmp_path, extra: str = "", **kw):
    from planner.api import build_plan

    f = tmp_path / "seq.toml"
    f.write_text(TWO_STOPS.format(extra=extra))
    return build_plan("ur5", config=str(f), **kw)


def test_a_dwell_of_zero_is_no_dwell_bit_for_bit(tmp_path):
    plain = _plan(tmp_path).problem
    zero = _plan(tmp_path, "dwell = 0.0").problem
    assert zero.dwell == 0.0
    a, b = plain.reference(1.4, (1.3,)), zero.reference(1.4, (1.3,))
    assert np.array_equal(a.line.starts, b.line.starts)
    dt = plain.settings.dt
    n = int(2.0 / dt)
    for x, y in zip(a.sample(dt, n), b.sample(dt, n), strict=True):
        assert np.array_equal(x, y)
    ra, rb = plain.rollout((1.4, 1.3)), zero.rollout((1.4, 1.3))
    assert np.array_equal(ra.q, rb.q) and np.array_equal(ra.tau, rb.tau)


def test_the_reference_holds_the_stop_during_its_dwell(tmp_path):
    p = _plan(tmp_path, "dwell = 0.3").problem
    ref = p.reference(1.7, (1.0,))
    motion = ref.line
    end, resume = motion.ends[0], motion.starts[1]
    assert resume - end == pytest.approx(0.3, abs=1e-12)
    t = np.linspace(end, resume, 50)[1:-1]
    z = motion.evaluate(t)
    assert np.all(z == z[0])  # the same numbers at every time inside the dwell
    for edge in (end, resume):  # and continuous at both of its ends (to rounding)
        assert np.allclose(motion.evaluate(edge), z[0], rtol=0, atol=1e-12)
    assert np.allclose(motion.evaluate(t, 1), 0.0, atol=1e-12)
    assert np.allclose(motion.evaluate(t, 2), 0.0, atol=1e-9)
    # the end of the first segment is its waypoint; the next one leaves it afterwards
    assert not np.allclose(motion.evaluate(resume + 0.05), z[0])


def test_the_total_is_the_sum_of_segments_and_dwells(tmp_path):
    p = _plan(tmp_path, "dwell = 0.25").problem
    ref = p.reference(1.9, (0.8,))
    motion = ref.line
    assert motion.segment_durations.sum() + 0.25 == pytest.approx(1.9, abs=1e-12)
    assert ref.duration == pytest.approx(1.9, abs=1e-12)
    # the dwell is not searched: one weight for two segments, as without it
    assert len(p.shape_bounds) == 1
    # the moving time splits as without the dwell
    plain = _plan(tmp_path).problem.reference(1.65, (0.8,)).line
    assert np.allclose(motion.segment_durations, plain.segment_durations, atol=1e-12)


def test_the_search_interval_bounds_the_moving_time(tmp_path):
    plan = _plan(tmp_path, "dwell = 0.25")
    base = _plan(tmp_path)
    assert plan.search.t_min == pytest.approx(base.search.t_min + 0.25)
    assert plan.search.t_max == pytest.approx(base.search.t_max + 0.25)
    assert any("dwells first 0.25 s" in n for n in plan.notes)


def test_a_plan_with_a_dwell_reports_it(tmp_path, capsys):
    f = tmp_path / "seq.toml"
    f.write_text("[search]\nt_max = 4.0\n" + TWO_STOPS.format(extra="dwell = 0.2"))
    out = tmp_path / "r.json"
    csv = tmp_path / "m.csv"
    code = main(["--robot", "ur5", "--config", str(f), *TINY, "--json", str(out),
                 "--trajectory", str(csv)])
    assert code == 0, capsys.readouterr().err
    text = capsys.readouterr().out
    assert "0.2000 dwell" in text and "holds 0.2000 s" in text
    doc = json.loads(out.read_text())
    segs = doc["inputs"]["timing"]["segments"]
    assert [s["dwell_s"] for s in segs] == [0.2, 0.0]
    total = sum(s["duration_s"] + s["dwell_s"] for s in segs)
    assert total == pytest.approx(doc["result"]["t_f"], abs=1e-9)
    assert segs[1]["start_s"] == pytest.approx(segs[0]["end_s"] + 0.2, abs=1e-9)
    # the exported motion covers the dwell: the arm is near the first stop throughout
    rows = np.loadtxt(csv, delimiter=",", skiprows=1)
    held = rows[(rows[:, 0] > segs[0]["end_s"] + 0.1) & (rows[:, 0] < segs[1]["start_s"])]
    assert len(held) > 50
    assert np.allclose(held[:, 1:7], [0.5, -1.3, 1.3, -1.5708, -1.5708, 0.25], atol=0.02)


@pytest.mark.parametrize("extra, words", [
    ("dwell = -0.1", "dwell = -0.1 must be a number of seconds >= 0"),
    ('dwell = "long"', "must be a number of seconds"),
    ("stop = false\ndwell = 0.2", "needs a stop"),
])
def test_bad_dwells_are_exit_2(tmp_path, capsys, extra, words):
    f = tmp_path / "seq.toml"
    f.write_text(TWO_STOPS.format(extra=extra))
    code = main(["--robot", "ur5", "--config", str(f), *TINY])
    err = capsys.readouterr().err.strip()
    assert code == EXIT_BAD_INPUT and len(err.splitlines()) == 1
    assert words in err, err


def test_a_dwell_at_the_last_stop_is_exit_2(tmp_path, capsys):
    f = tmp_path / "seq.toml"
    f.write_text(TWO_STOPS.format(extra="") + "dwell = 0.5\n")
    code = main(["--robot", "ur5", "--config", str(f), *TINY])
    err = capsys.readouterr().err.strip()
    assert code == EXIT_BAD_INPUT and "dwell at the last stop" in err, err


# ---------------------------------------------------------------- --timing topp

def test_one_topp_segment_is_the_single_topp_move_bit_for_bit(tmp_path):
    """The oracle: the single move's topp reference, built by its own code."""
    from planner.api import build_plan

    f = tmp_path / "one.toml"
    f.write_text('[[segment]]\ngoal_q = [1.0, -1.0, 1.0, -1.5708, -1.5708, 0.5]\n')
    seq = build_plan("ur5", config=str(f), timing="topp").problem
    single = build_plan("ur5", timing="topp").problem
    assert seq.shape_bounds == single.shape_bounds  # the smoothing alone
    dt = seq.settings.dt
    n = int(1.5 / dt)
    a, b = seq.reference(0.9, (0.05,)), single.reference(0.9, (0.05,))
    for x, y in zip(a.sample(dt, n), b.sample(dt, n), strict=True):
        assert np.array_equal(x, y)
    assert seq.toppra_duration == single.profile.duration


def test_topp_segments_stop_on_their_lines_in_proportion_to_their_toppra_times(tmp_path):
    p = _plan(tmp_path, "dwell = 0.1", timing="topp").problem
    assert len(p.shape_bounds) == 2  # one weight, the smoothing
    motion = p.reference(1.5, (1.0, 0.05)).line
    T, T0 = motion.segment_durations, np.array([q.duration for q in p.segment_profiles])
    assert np.allclose(T / T0, T[0] / T0[0], rtol=1e-12)  # weight 1: the TOPP-RA split
    assert T.sum() + 0.1 == pytest.approx(1.5, abs=1e-12)
    ends = np.r_[motion.ends]
    begins = motion.starts[:-1]
    for i in range(2):
        z0, z1 = motion.evaluate(begins[i]), motion.evaluate(ends[i])
        assert np.allclose(motion.evaluate(ends[i], 1), 0.0, atol=1e-12)  # at rest
        # every point of the segment on the straight line from z0 to z1
        t = np.linspace(begins[i], ends[i], 23)[1:-1]
        z = motion.evaluate(t)
        s = (z - z0) @ (z1 - z0) / np.dot(z1 - z0, z1 - z0)
        assert np.allclose(z, z0 + s[:, None] * (z1 - z0), atol=1e-9)
        assert np.all(np.diff(s) >= -1e-12)  # forward only


def test_topp_with_a_pass_through_point_is_exit_2(tmp_path, capsys):
    f = tmp_path / "seq.toml"
    f.write_text(TWO_STOPS.format(extra="stop = false"))
    code = main(["--robot", "ur5", "--config", str(f), "--timing", "topp", *TINY])
    err = capsys.readouterr().err.strip()
    assert code == EXIT_BAD_INPUT and len(err.splitlines()) == 1
    assert "'first' is passed through" in err and "--timing poly" in err, err


def test_a_topp_sequence_plans_and_reports_its_timing(tmp_path, capsys):
    f = tmp_path / "seq.toml"
    f.write_text("[search]\nt_max = 4.0\n" + TWO_STOPS.format(extra=""))
    out = tmp_path / "r.json"
    code = main(["--robot", "ur5", "--config", str(f), "--timing", "topp", *TINY,
                 "--json", str(out)])
    assert code == 0, capsys.readouterr().err
    assert "topp timing (smoothing" in capsys.readouterr().out
    doc = json.loads(out.read_text())
    timing = doc["inputs"]["timing"]
    assert timing["family"] == "sequence" and timing["timing"] == "topp"
    assert len(timing["toppra_duration_s"]) == 2 and len(timing["parameters"]
                                                         ["segment_weights"]) == 1
    total = sum(s["duration_s"] for s in timing["segments"])
    assert total == pytest.approx(doc["result"]["t_f"], abs=1e-9)


# ---------------------------------------------------------------- --pareto, --minimise

def test_the_pareto_front_of_a_sequence_searches_its_weights(tmp_path):
    from planner.api import build_plan
    from planner.run import front as pareto_front

    f = tmp_path / "seq.toml"
    f.write_text("[search]\nt_max = 4.0\n" + TWO_STOPS.format(extra="dwell = 0.1"))
    plan = build_plan("ur5", config=str(f), population=6, generations=2)
    front = pareto_front(plan, ("time", "energy"))
    assert front.space.names == ["t_f", "weight_1"]
    assert front.points
    for point in front.points:
        x = point.x
        assert 0.4 <= x[1] <= 2.5 and x[0] >= plan.search.t_min
        # each point is a feasible closed-loop motion of the sequence with its dwell
        ro = plan.problem.rollout(tuple(x))
        assert plan.problem.check(ro, full=True).feasible
        motion = plan.problem.reference(x[0], x[1:]).line
        assert motion.segment_durations.sum() + 0.1 == pytest.approx(x[0], abs=1e-12)


def test_a_dwell_in_a_joint_sequence_holds_the_configuration(tmp_path):
    joint = TWO_STOPS.replace('goal_q = [0.5', 'path = "joint"\ngoal_q = [0.5').replace(
        'name = "shelf"\n', 'name = "shelf"\npath = "joint"\n')
    from planner.api import build_plan

    f = tmp_path / "joint.toml"
    f.write_text(joint.format(extra="dwell = 0.2"))
    p = build_plan("ur5", config=str(f)).problem
    g = tmp_path / "plain.toml"
    g.write_text(joint.format(extra=""))
    plain = build_plan("ur5", config=str(g)).problem.reference(1.2, (1.0,)).line
    motion = p.reference(1.4, (1.0,)).line
    assert motion.segment_durations.sum() + 0.2 == pytest.approx(1.4, abs=1e-12)
    assert np.allclose(motion.segment_durations, plain.segment_durations, atol=1e-12)
    t = np.linspace(motion.ends[0], motion.starts[1], 20)[1:-1]
    x = motion.joints(t)
    assert np.all(x == x[0])
    assert np.allclose(x[0], [0.5, -1.3, 1.3, -1.5708, -1.5708, 0.25], atol=1e-12)
    assert np.allclose(motion.joints(t, 1), 0.0, atol=1e-12)


def test_topp_with_joint_segments_is_exit_2(tmp_path, capsys):
    f = tmp_path / "joint.toml"
    f.write_text('[[segment]]\npath = "joint"\ngoal_q = [1.0, -1.0, 1.0, -1.5708, -1.5708, 0.5]\n')
    code = main(["--robot", "ur5", "--config", str(f), "--timing", "topp", *TINY])
    err = capsys.readouterr().err.strip()
    assert code == EXIT_BAD_INPUT and len(err.splitlines()) == 1
    assert "joint segments are timed by their quintics" in err, err
