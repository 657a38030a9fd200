"""Figures of a plan: files, pixel sizes, limits drawn, units on every axis."""

from __future__ import annotations

import re
import struct
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from planner import build as config
from planner.cli.plan import main
from planner.output import plots
from planner.run import solve
from tests.conftest import PLANAR3, QUICK_SEARCH, planar3_spec

ROWS = {
    "joint-angles": 3,
    "joint-velocities": 3,
    "joint-torques": 3,
    "end-effector": 3,
    "ga-convergence": 2,
}


@pytest.fixture(scope="module")
def result():
    return solve(config.build(planar3_spec(**QUICK_SEARCH)))


@pytest.fixture(scope="module")
def written(result, tmp_path_factory) -> list[Path]:
    return plots.export_plots(result, tmp_path_factory.mktemp("plots") / "figs")


def png_size(path: Path) -> tuple[int, int]:
    """Width and height from the PNG signature and IHDR chunk."""
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n", f"{path.name} is not a PNG"
    assert head[12:16] == b"IHDR"
    return struct.unpack(">II", head[16:24])


def test_every_figure_is_written_as_png_and_svg(written):
    names = sorted(p.name for p in written)
    expected = sorted(f"planar3-quintic-{f}.{ext}" for f in ROWS for ext in ("png", "svg"))
    assert names == expected
    folder = written[0].parent
    assert sorted(p.name for p in folder.iterdir()) == expected  # no temp files left


def test_pngs_have_the_expected_pixel_size(written):
    for path in written:
        if path.suffix != ".png":
            continue
        rows = ROWS[path.stem.removeprefix("planar3-quintic-")]
        width = round(plots.WIDTH_IN * plots.DPI)
        height = round((plots.HEADER_IN + rows * plots.ROW_IN) * plots.DPI)
        assert png_size(path) == (width, height), path.name
        assert path.stat().st_size > 10_000  # drawn, not blank


def test_svgs_are_svg_documents_of_the_same_size(written):
    for path in written:
        if path.suffix != ".svg":
            continue
        root = ET.parse(path).getroot()
        assert root.tag.endswith("svg")
        rows = ROWS[path.stem.removeprefix("planar3-quintic-")]
        width_pt = float(re.match(r"[\d.]+", root.get("width")).group())
        height_pt = float(re.match(r"[\d.]+", root.get("height")).group())
        assert width_pt == pytest.approx(72 * plots.WIDTH_IN)
        assert height_pt == pytest.approx(72 * (plots.HEADER_IN + rows * plots.ROW_IN))


def _horizontal_levels(ax) -> set[float]:
    levels = set()
    for line in ax.get_lines():
        y = np.asarray(line.get_ydata(), dtype=float)
        if len(y) == 2 and y[0] == y[1]:
            levels.add(round(float(y[0]), 9))
    return levels


def _off_scale(ax) -> list[str]:
    return [t.get_text() for t in ax.texts if t.get_gid() == "off-scale-limit"]


@pytest.mark.parametrize("quantity", ["position", "velocity", "effort"])
def test_joint_figures_show_every_urdf_limit_and_the_recorded_series(result, quantity):
    """Each limit is a line inside the view or named at the edge it lies beyond."""
    fig = plots.joint_figure(result, quantity)
    lim = result.plan.problem.robot.limits
    series = {"position": result.rollout.q, "velocity": result.rollout.v,
              "effort": result.rollout.tau}[quantity]
    axes = fig.axes
    assert len(axes) == 3
    for k, ax in enumerate(axes):
        if quantity == "position":
            expected = {lim.lower[k], lim.upper[k]}
        else:
            bound = lim.velocity[k] if quantity == "velocity" else lim.effort[k]
            expected = {-bound, bound}
        lo, hi = ax.get_ylim()
        lines, texts = _horizontal_levels(ax), _off_scale(ax)
        for b in expected:
            if lo <= b <= hi:
                assert round(float(b), 9) in lines
            else:
                arrow = "\u2191" if b > hi else "\u2193"
                assert any(t.startswith(f"{arrow} limit {b:.4g} ") for t in texts), texts
        assert len(texts) + len(lines & {round(float(b), 9) for b in expected}) == 2
        data = ax.get_lines()[0]
        np.testing.assert_allclose(data.get_ydata(), series[:, k])
        np.testing.assert_allclose(data.get_xdata(), result.rollout.t)
        assert lo <= np.min(series[:, k]) and np.max(series[:, k]) <= hi
        assert lim.names[k] in ax.get_ylabel()


def test_the_active_limit_is_drawn_as_a_line(result):
    a = result.active  # planar3 quick plan: joint1 effort
    assert a.quantity in ("position", "velocity", "effort") and a.joint in result.joint_names
    ax = plots.joint_figure(result, a.quantity).axes[result.joint_names.index(a.joint)]
    assert round(abs(float(a.limit)), 9) in {abs(x) for x in _horizontal_levels(ax)}


@pytest.fixture(scope="module")
def wide_limits_result():
    """planar3 with joint2 limited at ±2π, like the UR5's joints: far from its motion."""
    spec = planar3_spec(**QUICK_SEARCH)
    spec["limits"] = {**spec.get("limits", {}), "joint2": {"lower": -6.2832, "upper": 6.2832}}
    return solve(config.build(spec))


def test_joint_angle_axes_fit_the_motion_not_far_limits(wide_limits_result):
    r = wide_limits_result
    ax = plots.joint_figure(r, "position").axes[1]
    q = r.rollout.q[:, 1]
    lo, hi = ax.get_ylim()
    assert (q.max() - q.min()) / (hi - lo) > 0.8  # was about 0.2 with the ±2π lines
    assert not _horizontal_levels(ax) & {6.2832, -6.2832}
    assert sorted(_off_scale(ax)) == ["\u2191 limit 6.283 rad", "\u2193 limit -6.283 rad"]


def test_view_range_rules():
    motion = np.array([0.0, 1.0])
    lo, hi, inside = plots.view_range(motion, [-0.5, 6.3])
    assert inside == [-0.5]  # within one motion range of it; 6.3 is not
    assert lo == pytest.approx(-0.5 - 0.06 * 1.5) and hi == pytest.approx(1.0 + 0.06 * 1.5)
    assert plots.view_range(motion, [-0.5, 6.3], keep=6.3)[2] == [-0.5, 6.3]
    lo, hi, inside = plots.view_range(np.full(5, 2.0), [-10.0, 10.0])  # a joint at rest
    assert inside == [] and hi - lo == pytest.approx(0.2 * 1.12) and lo < 2.0 < hi
    lo, hi, _ = plots.view_range(np.array([np.nan, 1.0, 2.0]), [])
    assert lo < 1.0 and hi > 2.0


def test_every_axis_has_a_unit(result):
    figures = [plots.joint_figure(result, q) for q in ("position", "velocity", "effort")]
    figures += [plots.end_effector_figure(result), plots.convergence_figure(result)]
    units = [["rad"] * 3, ["rad/s"] * 3, ["N·m"] * 3, ["m", "m", "rad"], ["s", "%"]]
    for fig, expected in zip(figures, units, strict=True):
        got = [re.search(r"\[(.+)\]", ax.get_ylabel()).group(1) for ax in fig.axes]
        assert got == expected
        assert re.search(r"\[.+\]", fig.axes[-1].get_xlabel())


def test_end_effector_figure_plots_reference_against_simulated(result):
    fig = plots.end_effector_figure(result)
    ro = result.rollout
    for i, ax in enumerate(fig.axes):
        lines = {line.get_label(): line for line in ax.get_lines()}
        np.testing.assert_allclose(lines["reference"].get_ydata(), ro.z_d[:, i])
        np.testing.assert_allclose(lines["simulated"].get_ydata(), ro.z[:, i])


def test_convergence_figure_shows_the_search_history(result):
    fig = plots.convergence_figure(result)
    history = result.search.history
    ax_t, ax_s = fig.axes
    best = ax_t.get_lines()[0]
    np.testing.assert_allclose(best.get_xdata(), [h.generation for h in history])
    np.testing.assert_allclose(best.get_ydata(), [h.best_duration for h in history])
    heights = [bar.get_height() for bar in ax_s.patches]
    np.testing.assert_allclose(heights, [100 * h.feasible_share for h in history])
    # The best T_f of a GA with elites never gets worse from one generation to the next.
    finite = np.array([h.best_duration for h in history if np.isfinite(h.best_duration)])
    assert np.all(np.diff(finite) <= 1e-12)


def test_plan_cli_writes_html_and_plots(tmp_path, capsys):
    html = tmp_path / "motion.html"
    figs = tmp_path / "figs"
    argv = ["--urdf", str(PLANAR3), "--quiet", "--html", str(html), "--plots", str(figs)]
    for key, value in QUICK_SEARCH.items():
        argv += [f"--{key.split('.', 1)[1].replace('_', '-')}", str(value)]
    assert main(argv) == 0
    out = capsys.readouterr()
    assert "T_f =" in out.out
    assert out.err == ""  # --quiet: no progress bar, no notes
    assert html.stat().st_size > 500_000
    assert len(list(figs.glob("*.png"))) == 5
