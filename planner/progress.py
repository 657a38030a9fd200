"""Progress bar of the genetic algorithm on stderr (tqdm).

The bar is shown only when the stream is a terminal and the run is not ``--quiet``, so
logs and pipes never receive control characters. It counts generations and shows the
best feasible T_f so far and the feasible share of the latest generation.
"""

from __future__ import annotations

import math
import sys
from typing import TextIO

from .optimizer import GenerationRecord


class GAProgress:
    """Callable given to :func:`planner.solve.solve` as ``progress``; a context manager.

    Args:
        generations: generations the GA runs at most.
        stream: where the bar is drawn [default: ``sys.stderr``].
        enabled: draw it; ``None`` means "when ``stream`` is a terminal".
    """

    def __init__(
        self, generations: int, stream: TextIO | None = None, enabled: bool | None = None
    ) -> None:
        self.stream = sys.stderr if stream is None else stream
        if enabled is None:
            isatty = getattr(self.stream, "isatty", None)
            enabled = bool(isatty and isatty())
        self.enabled = enabled
        self.generations = int(generations)
        self._bar = None

    def __call__(self, record: GenerationRecord) -> None:
        """Advance the bar to ``record.generation``."""
        if not self.enabled:
            return
        self._open()
        best = (
            f"{record.best_duration:.4f} s" if math.isfinite(record.best_duration) else "none yet"
        )
        self._bar.set_postfix_str(
            f"best T_f {best}, feasible {100 * record.feasible_share:.0f} %, "
            f"{record.evaluations} simulations",
            refresh=False,
        )
        self._bar.update(max(0, record.generation - self._bar.n))

    def _open(self) -> None:
        if self._bar is None:
            from tqdm import tqdm

            self._bar = tqdm(
                total=self.generations,
                desc="GA",
                unit="gen",
                file=self.stream,
                leave=False,
                dynamic_ncols=True,
                mininterval=0.0,
            )

    def close(self) -> None:
        """Remove the bar (the GA may stop before its last generation)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> GAProgress:
        if self.enabled:
            self._open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def ga_progress(generations: int, quiet: bool = False, stream: TextIO | None = None) -> GAProgress:
    """The progress bar of a run: off when ``quiet``, else on when ``stream`` is a terminal."""
    return GAProgress(generations, stream, enabled=False if quiet else None)
