"""Whether the simulated horizon (T_f + settle) bound the answer, unseen.

A candidate T_f must arrive within its horizon, T_f + settle. A candidate that keeps
every joint limit but does not arrive within it is rejected, yet with a longer horizon
it might arrive, and earlier than the answer: the horizon then *binds* the answer
(``plan --robot planar3 --order 5 --settle 0.5``: arrival 2.624 s instead of 2.461 s).

:func:`censored` finds such candidates among a search's evaluations: T_f' with every
limit constraint met, an arrival constraint broken, and T_f' + settle earlier than the
answer's arrival (objective ``arrival``; any arrival it could have would be later
otherwise) or T_f' below the answer's T_f (objective ``reference``). None of them:
no longer horizon can give a better answer among the candidates simulated.
:func:`planner.run.solve` then grows the horizon (doubling ``settle``) and searches
again until none is censored, or warns that it binds, naming ``--settle``.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from planner.evaluation.constraints import ConstraintLayout

MAX_GROWTH = 3  # doublings of the settle time tried by planner.run.solve


def censored(evaluations: Iterable, nv: int, objective: str, t_f: float,
             arrival: float | None, settle: float) -> float | None:
    """The shortest T_f [s] that kept every joint limit but was rejected only for not
    arriving within its horizon, where a longer horizon could have beaten the answer
    (module docstring); None if there is none.

    Args:
        evaluations: the search's :class:`~planner.evaluation.problem.Evaluation` objects.
        nv: degrees of freedom (the constraint layout).
        objective: ``"arrival"`` or ``"reference"``.
        t_f: the answer's T_f [s]. arrival: its arrival time [s].
        settle: the settle time of the search [s].
    """
    layout = ConstraintLayout(nv)
    found = None
    for ev in evaluations:
        g = ev.feasibility.g
        arr = np.zeros(len(g), dtype=bool)  # with a scene g ends with the clearance row
        arr[layout.arrival] = True
        if ev.early_stop or np.any(g[~arr] > 0) or not np.any(g[arr] > 0):
            continue
        limit = (arrival - settle) if objective == "arrival" and arrival is not None else t_f
        if ev.duration < limit and (found is None or ev.duration < found):
            found = float(ev.duration)
    return found


@dataclass(frozen=True)
class Horizon:
    """How the horizon of a plan was chosen.

    Attributes:
        given: the settle time asked for [s].
        settle: the settle time of the answer [s] (larger when it was grown).
        binds: a candidate was still censored at ``settle`` (the answer may depend on it).
        censored: the shortest censored T_f at the settle time before the last growth,
            or at ``settle`` when it still binds [s]; None if none was ever censored.
    """

    given: float
    settle: float
    binds: bool
    censored: float | None

    @property
    def grown(self) -> bool:
        return self.settle > self.given

    def to_dict(self) -> dict:
        return {"settle_given_s": self.given, "settle_s": self.settle, "grown": self.grown,
                "binds": self.binds, "censored_t_f": self.censored}
