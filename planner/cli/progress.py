"""Progress of the search on stderr: the genetic algorithm's generations ("GA 3/20"), or
the rounds of the nested search of a one-shape timing such as ``--timing topp``
("round 3/9", :mod:`planner.search.shaped`; it stops when its shapes are resolved, so
usually before the last).

Shown only when the stream is a terminal and the run is not ``--quiet``, so logs and
pipes never receive control characters. After every generation (round) it shows the
count, the best feasible T_f so far, the feasible share of the latest generation
(round), the simulations run and the elapsed time.

* A terminal of known width gets one bar line redrawn in place (``\\r``) and removed at
  the end. The bar is at least :data:`MIN_BAR` characters wide; the text after it is
  shortened step by step (:func:`render`) to fit, so it reads at 80 columns.
* A terminal whose size is unknown (a pseudo-terminal of 0 x 0, as some CI runners and
  ``script`` give) gets one plain line per generation instead.
"""

from __future__ import annotations

import math
import os
import sys
import time
from typing import TextIO

from planner.search.ga import GenerationRecord

MIN_BAR = 20
MAX_BAR = 40
_EIGHTHS = " ▏▎▍▌▋▊▉█"


def terminal_columns(stream: TextIO) -> int:
    """Width of the terminal behind ``stream`` in columns, 0 if unknown."""
    try:
        fd = stream.fileno()
    except (AttributeError, OSError, ValueError):
        fd = None
    try:
        size = os.get_terminal_size() if fd is None else os.get_terminal_size(fd)
    except (OSError, ValueError):
        return 0
    return max(0, int(size.columns))


def _texts(record: GenerationRecord, elapsed: float) -> list[str]:
    """The status text after the bar, from the longest to the shortest form."""
    finite = math.isfinite(record.best_duration)
    t = f"{record.best_duration:.4f} s" if finite else "none yet"
    t_short = f"{record.best_duration:.4f} s" if finite else "none"
    share = f"{100 * record.feasible_share:.0f} %"
    sims = record.evaluations
    return [
        f"best T_f {t}, feasible {share}, {sims} simulations, {elapsed:.1f} s",
        f"best T_f {t}, feasible {share}, {sims} simulations",
        f"best T_f {t}, feasible {share}, {sims} sims",
        f"T_f {t_short}, feas. {share}, {sims} sims",
        f"T_f {t_short}, feas. {share}",
        f"T_f {t_short}",
    ]


def _bar(fraction: float, width: int, unicode: bool) -> str:
    fraction = min(max(fraction, 0.0), 1.0)
    if not unicode:
        full = int(fraction * width)
        return "#" * full + "-" * (width - full)
    eighths = int(fraction * width * 8)
    full, part = divmod(eighths, 8)
    tail = _EIGHTHS[part] if full < width else ""
    return ("█" * full + tail).ljust(width)


GA, ROUND = "GA", "round"  # the label of a GA generation, of a nested-search round


def plain_line(record: GenerationRecord, generations: int, elapsed: float,
               label: str = GA) -> str:
    """One progress line, for a terminal of unknown width."""
    return f"{label} {record.generation}/{generations}: {_texts(record, elapsed)[0]}"


def render(
    record: GenerationRecord, generations: int, columns: int, elapsed: float,
    unicode: bool = True, label: str = GA,
) -> str:
    """The bar line for a terminal ``columns`` wide, at most ``columns - 1`` characters.

    The bar gets at least :data:`MIN_BAR` characters (up to :data:`MAX_BAR`); the status
    text takes the longest of its forms that fits beside it. Too narrow a terminal for
    even that keeps the shortest text and shrinks the bar (down to 8), then drops the
    text, and at last cuts the line.
    """
    width = max(columns - 1, 1)  # the last column would wrap on some terminals
    n = len(str(generations))
    head = f"{label} {record.generation:>{n}}/{generations} "
    frac = record.generation / generations if generations > 0 else 1.0
    for text in _texts(record, elapsed):
        room = width - len(head) - 3 - len(text)
        if room >= MIN_BAR:
            return f"{head}|{_bar(frac, min(room, MAX_BAR), unicode)}| {text}"
    text = _texts(record, elapsed)[-1]  # narrow: keep T_f, shrink the bar down to 8
    room = width - len(head) - 3 - len(text)
    if room >= 8:
        return f"{head}|{_bar(frac, room, unicode)}| {text}"
    room = max(width - len(head) - 2, 0)
    return f"{head}|{_bar(frac, room, unicode)}|"[:width]


class GAProgress:
    """Callable given to :func:`planner.run.solve` as ``progress``; a context manager.

    Args:
        generations: generations the GA (rounds the nested search) runs at most.
        stream: where the progress goes [default: ``sys.stderr``].
        enabled: show it; ``None`` means "when ``stream`` is a terminal".
        label: what a step is called: :data:`GA` or :data:`ROUND`.
    """

    def __init__(
        self, generations: int, stream: TextIO | None = None, enabled: bool | None = None,
        label: str = GA,
    ) -> None:
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        if enabled is None:
            isatty = getattr(self.stream, "isatty", None)
            enabled = bool(isatty and isatty())
        self.enabled = enabled
        self.generations = int(generations)
        encoding = (getattr(self.stream, "encoding", None) or "utf-8").lower()
        self.unicode = encoding.replace("-", "") in ("utf8", "utf16", "utf32")
        self._start = time.monotonic()
        self._drawn = 0  # characters of the bar line on screen now

    def __call__(self, record: GenerationRecord) -> None:
        """Show the state after ``record.generation``."""
        if not self.enabled:
            return
        elapsed = time.monotonic() - self._start
        columns = terminal_columns(self.stream)
        if columns <= 0:
            self._clear()
            self.stream.write(plain_line(record, self.generations, elapsed, self.label)
                              + "\n")
        else:
            line = render(record, self.generations, columns, elapsed, self.unicode,
                          self.label)
            pad = " " * max(0, min(self._drawn, columns - 1) - len(line))
            self.stream.write("\r" + line + pad)
            self._drawn = len(line)
        self.stream.flush()

    def _clear(self) -> None:
        if self._drawn:
            columns = terminal_columns(self.stream)
            blank = self._drawn if columns <= 0 else min(self._drawn, columns - 1)
            self.stream.write("\r" + " " * blank + "\r")
            self._drawn = 0

    def close(self) -> None:
        """Remove the bar line (the search may stop before its last generation)."""
        if self.enabled:
            self._clear()
            self.stream.flush()

    def __enter__(self) -> GAProgress:
        self._start = time.monotonic()
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def ga_progress(generations: int, quiet: bool = False, stream: TextIO | None = None,
                label: str = GA) -> GAProgress:
    """The progress of a run: off when ``quiet``, else on when ``stream`` is a terminal."""
    return GAProgress(generations, stream, enabled=False if quiet else None, label=label)


def search_progress(plan, quiet: bool = False, stream: TextIO | None = None) -> GAProgress:
    """The progress of ``plan``'s search: rounds of the nested search for a one-shape
    timing (``--timing topp``), else the GA's generations."""
    from planner.search.shaped import MAX_ROUNDS, uses_nested_search

    if uses_nested_search(plan.problem.shape_bounds):
        return ga_progress(MAX_ROUNDS, quiet, stream, ROUND)
    return ga_progress(plan.search.generations, quiet, stream)
