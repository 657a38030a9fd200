"""The GA progress: a bar on terminals of known width (readable at 80 columns), plain
lines on terminals of unknown size, nothing on pipes or with --quiet."""

from __future__ import annotations

import io
import os

import pytest

from planner.cli import progress as pg
from planner.cli.progress import GAProgress, ga_progress, render
from planner.search.ga import GenerationRecord


class _Terminal(io.StringIO):
    encoding = "utf-8"

    def isatty(self) -> bool:
        return True


@pytest.fixture
def columns(monkeypatch):
    """Set the width the fake terminal reports (0: unknown, as a 0 x 0 pty)."""

    def set_width(n: int) -> None:
        def size(fd=None):
            if n < 0:
                raise OSError(25, "Inappropriate ioctl for device")
            return os.terminal_size((n, 0 if n == 0 else 24))

        monkeypatch.setattr(pg.os, "get_terminal_size", size)

    return set_width


def _feed(progress: GAProgress, generations: int, stop: int | None = None) -> None:
    with progress:
        for g in range(1, (stop or generations) + 1):
            best = float("nan") if g == 1 else 2.0 - 0.1 * g
            progress(GenerationRecord(g, 10 * g, best, g / generations))


def _lines(text: str) -> list[str]:
    """What the terminal shows after each redraw: segments between \\r and \\n."""
    return [s.rstrip() for s in text.replace("\n", "\r").split("\r") if s.strip()]


REC = GenerationRecord(9, 140, 0.651, 0.95)


@pytest.mark.parametrize("width", [40, 60, 80, 100, 120, 200])
def test_bar_line_fits_and_keeps_a_bar_of_twenty(width):
    line = render(REC, 20, width, 3.2)
    assert len(line) <= width - 1
    bar = line[line.index("|") + 1:line.rindex("|")]
    assert len(bar) >= (pg.MIN_BAR if width >= 60 else 8)
    assert line.startswith(" GA 9/20 |") or line.startswith("GA  9/20 |")
    assert "0.6510 s" in line  # the best T_f survives every shortening
    assert not line.endswith(",")


def test_text_is_shortened_step_by_step():
    at = {w: render(REC, 20, w, 3.2) for w in (60, 80, 85, 100)}
    assert at[100].endswith("best T_f 0.6510 s, feasible 95 %, 140 simulations, 3.2 s")
    assert at[85].endswith("best T_f 0.6510 s, feasible 95 %, 140 simulations")
    assert "feas" in at[80] and "95 %" in at[80] and "140 sims" in at[80]
    assert at[60].endswith("T_f 0.6510 s, feas. 95 %")
    assert render(REC, 20, 50, 3.2).endswith("| T_f 0.6510 s")


def test_bar_shows_the_fraction_of_generations():
    half = render(GenerationRecord(10, 1, 1.0, 1.0), 20, 80, 0.0)
    bar = half[half.index("|") + 1:half.rindex("|")]
    assert bar.count("█") == len(bar) // 2
    full = render(GenerationRecord(20, 1, 1.0, 1.0), 20, 80, 0.0)
    assert set(full[full.index("|") + 1:full.rindex("|")]) == {"█"}
    ascii_bar = render(GenerationRecord(10, 1, 1.0, 1.0), 20, 80, 0.0, unicode=False)
    assert "#" in ascii_bar and "█" not in ascii_bar


def test_very_narrow_terminal_is_cut_not_wrapped():
    for width in (1, 10, 25):
        assert len(render(REC, 20, width, 1.0)) <= max(width - 1, 1)


def test_bar_on_an_80_column_terminal(columns):
    columns(80)
    stream = _Terminal()
    _feed(GAProgress(4, stream), 4)
    text = stream.getvalue()
    shown = _lines(text)
    assert all(len(s) <= 79 for s in shown)
    assert "GA 4/4 |" in text
    assert "T_f 1.6000 s" in text
    assert "none yet" in text  # generation 1 has no feasible individual
    assert "feas. 100 %" in text or "feasible 100 %" in text
    assert "\n" not in text  # redrawn in place
    assert text.endswith("\r")  # and removed at the end
    assert text.rsplit("\r", 2)[-2].strip() == ""


def test_unknown_terminal_size_gives_plain_lines(columns):
    for width in (0, -1):  # a 0 x 0 pty, or no size at all
        columns(width)
        stream = _Terminal()
        _feed(GAProgress(4, stream), 4)
        lines = stream.getvalue().splitlines()
        assert len(lines) == 4
        assert lines[0].startswith("GA 1/4: best T_f none yet, feasible 25 %, 10 simulations")
        assert lines[3].startswith("GA 4/4: best T_f 1.6000 s, feasible 100 %, 40 simulations")
        assert "\r" not in stream.getvalue()


def test_no_output_when_not_a_terminal():
    stream = io.StringIO()
    progress = ga_progress(4, stream=stream)
    assert not progress.enabled
    _feed(progress, 4)
    assert stream.getvalue() == ""


def test_quiet_silences_a_terminal(columns):
    columns(80)
    stream = _Terminal()
    progress = ga_progress(4, quiet=True, stream=stream)
    _feed(progress, 4)
    assert stream.getvalue() == ""


def test_bar_is_removed_when_the_ga_stops_early(columns):
    columns(80)
    stream = _Terminal()
    _feed(GAProgress(10, stream), 10, stop=3)
    text = stream.getvalue()
    assert "GA  3/10 |" in text
    assert text.endswith("\r") and text.rsplit("\r", 2)[-2].strip() == ""
