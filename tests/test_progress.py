"""The GA progress bar: drawn on terminals only, silenced by --quiet."""

from __future__ import annotations

import io

from planner.optimizer import GenerationRecord
from planner.progress import GAProgress, ga_progress


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def _feed(progress: GAProgress, generations: int) -> None:
    with progress:
        for g in range(1, generations + 1):
            best = float("nan") if g == 1 else 2.0 - 0.1 * g
            progress(GenerationRecord(g, 10 * g, best, g / generations))


def test_bar_on_a_terminal_shows_generation_and_best_time():
    stream = _Terminal()
    _feed(GAProgress(4, stream), 4)
    text = stream.getvalue()
    assert "4/4" in text
    assert "best T_f 1.6000 s" in text
    assert "none yet" in text  # generation 1 has no feasible individual
    assert "feasible 100 %" in text
    assert "40 simulations" in text


def test_no_output_when_not_a_terminal():
    stream = io.StringIO()
    progress = ga_progress(4, stream=stream)
    assert not progress.enabled
    _feed(progress, 4)
    assert stream.getvalue() == ""


def test_quiet_silences_a_terminal():
    stream = _Terminal()
    progress = ga_progress(4, quiet=True, stream=stream)
    _feed(progress, 4)
    assert stream.getvalue() == ""


def test_bar_is_closed_when_the_ga_stops_early():
    stream = _Terminal()
    progress = GAProgress(10, stream)
    _feed(progress, 3)
    assert progress._bar is None
    assert "3/10" in stream.getvalue()
