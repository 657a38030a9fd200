"""The robust plan's result (nominal and robust side by side) and the robustness check
of a given plan: their summaries and JSON (docs/robustness.md)."""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.evaluation.uncertainty import Sample, Uncertainty
from planner.output.result import PlanResult
from planner.search.robust import RobustOutcome, Worst


def _num(x) -> float | None:
    return None if x is None or not np.isfinite(x) else float(x)


def _fmt_margin(w: Worst) -> str:
    return f"{100 * w.margin:8.3f} %"


@dataclass
class RobustResult:
    """A robust plan: the nominal plan, the robust one and what every sample did.

    Attributes:
        nominal: the nominal plan (the URDF's robot).
        robust: the robust plan (its series: the nominal robot at the robust T_f).
        uncertainty: what was stated.
        samples: the samples.
        outcome: the robust search's outcome.
        worst: per constraint, the worst sample at the robust T_f.
        wall_time_s: the whole run [s].
        where: where the sample runs were simulated (``this process``, ``N processes``,
            ``dask cluster``).
    """

    nominal: PlanResult
    robust: PlanResult
    uncertainty: Uncertainty
    samples: Sequence[Sample]
    outcome: RobustOutcome
    worst: list[Worst]
    wall_time_s: float
    notes: list[str] = field(default_factory=list)
    where: str = "this process"

    @property
    def t_f(self) -> float:
        return self.outcome.t_f

    @property
    def price(self) -> tuple[float, float]:
        """(seconds, percent) the robust T_f adds to the nominal."""
        d = self.outcome.t_f - self.nominal.t_f
        return d, 100.0 * d / self.nominal.t_f

    def arrival_price(self) -> tuple[float, float] | None:
        a0 = self.nominal.arrival_time
        a1 = self.outcome.worst_arrival
        if a0 is None or a1 is None:
            return None
        return a1 - a0, 100.0 * (a1 - a0) / a0

    def summary(self, cli: bool = False) -> str:
        o, n = self.outcome, self.nominal
        d, pct = self.price
        lines = [
            f"uncertainty: {self.uncertainty.describe()}; {len(self.samples)} samples "
            f"({self.uncertainty.sampler}, seed {self.uncertainty.seed}, corners included)",
            f"{'':22s}{'nominal':>12s}{'robust':>12s}",
            f"{'T_f [s]':22s}{n.t_f:12.6f}{o.t_f:12.6f}",
        ]
        a0 = n.arrival_time
        lines.append(f"{'arrival [s]':22s}{(a0 if a0 is not None else float('nan')):12.3f}"
                     f"{(o.worst_arrival or float('nan')):12.3f}   (robust: latest sample)")
        if o.fraction < 1.0:
            S = len(self.samples)
            full = o.all_samples_t_f
            lines.append(f"chance-constrained: at least {100 * o.fraction:g} % of the samples "
                         f"({S - o.allowed} of {S}) hold; {o.n_feasible} do at the robust T_f; "
                         f"every sample holds at T_f {full:.6f} s "
                         f"(+{100 * (full - n.t_f) / n.t_f:.2f} %)")
        lines.append(f"price of robustness: T_f +{d:.6f} s (+{pct:.2f} %)")
        ap = self.arrival_price()
        if ap is not None:
            lines.append(f"                     arrival +{ap[0]:.3f} s (+{ap[1]:.2f} %)")
        lines.append("worst sample per constraint at the robust T_f (margin; nominal robot's):")
        for w in self.worst:
            lines.append(f"  {w.joint:16s} {w.quantity:22s} {_fmt_margin(w)}  "
                         f"({100 * w.nominal_margin:.3f} %)  {w.label}, peak {w.peak:.4g} / "
                         f"{w.limit:.4g} at {w.time:.3f} s")
        lines.append(f"robust search: {o.steps} steps, {o.simulations} sample simulations, "
                     f"{o.wall:.2f} s ({o.backend} backend"
                     f"{': ' + o.backend_note if o.backend_note else ''}), in {self.where}; "
                     f"{self.wall_time_s:.2f} s wall in all")
        return "\n".join(lines)

    def robust_dict(self) -> dict[str, Any]:
        d, pct = self.price
        nominal_values = self.uncertainty.nominal_values(self.nominal.plan.problem.robot)
        return {
            "uncertainty": self.uncertainty.to_dict(),
            "nominal_t_f": self.nominal.t_f,
            "robust_t_f": self.outcome.t_f,
            "nominal_arrival_s": _num(self.nominal.arrival_time),
            "robust_arrival_s": _num(self.outcome.worst_arrival),
            "price_s": d,
            "price_percent": pct,
            "fraction": self.outcome.fraction,
            "allowed_failures": self.outcome.allowed,
            "feasible_samples": self.outcome.n_feasible,
            "all_samples_t_f": (self.outcome.t_f if self.outcome.all_samples_t_f is None
                                else self.outcome.all_samples_t_f),
            "worst": [w.to_dict() for w in self.worst],
            "samples": [
                {"index": s.index, "label": s.label, "values": s.changed(nominal_values),
                 "feasible": ev.feasible, "arrival_s": _num(ev.arrival_time)}
                for s, ev in zip(self.samples, self.outcome.evaluations, strict=True)
            ],
            "search": {"steps": self.outcome.steps, "simulations": self.outcome.simulations,
                       "wall_time_s": self.outcome.wall,
                       "trail": [list(t) for t in self.outcome.trail]},
            "backend": self.outcome.backend,
            "where": self.where,
        }

    def to_dict(self) -> dict[str, Any]:
        """The robust plan's result (``docs/result-json.md``) with a ``robust`` section."""
        out = self.robust.to_dict()
        out["robust"] = self.robust_dict()  # (already there when robust.robustness is set)
        return out

    def write_json(self, path: str | os.PathLike) -> None:
        from planner.core.io import atomic_write_text

        atomic_write_text(path, json.dumps(self.to_dict(), indent=1, allow_nan=False))

    def write_trajectory(self, path) -> None:
        self.robust.write_trajectory(path)


@dataclass
class RobustCheck:
    """The re-simulation of a given plan under an uncertainty.

    Attributes:
        t_f: the plan's T_f [s].
        source: where it came from.
        uncertainty: what was stated.
        samples: the samples.
        table: per constraint, min, median, max peak and the fraction over the limit.
        feasible: per sample, whether it holds every limit and arrives.
        envelopes: t [s] and the min and max torque per joint over the samples, per tick.
        kind: ``plan`` (a plan JSON's T_f) or ``trajectory`` (a joint trajectory file
            followed by the controller; ``t_f`` is its last sample's time).
    """

    t_f: float
    source: str
    uncertainty: Uncertainty
    samples: Sequence[Sample]
    table: list[dict]
    feasible: list[bool]
    envelopes: dict[str, Any] | None = None
    kind: str = "plan"

    def summary(self, cli: bool = False) -> str:
        n_ok = sum(self.feasible)
        lines = [
            f"robustness of {self.source} ({'T_f' if self.kind == 'plan' else 'trajectory'}"
            f" = {self.t_f:.6f} s) under "
            f"{self.uncertainty.describe()}: {len(self.samples)} samples, {n_ok} feasible "
            f"({100 * n_ok / max(1, len(self.samples)):.1f} %)",
            f"  {'joint':16s} {'quantity':22s} {'limit':>9s} {'min':>9s} {'median':>9s} "
            f"{'max':>9s} {'over':>7s}",
        ]
        for r in self.table:
            lines.append(f"  {r['joint']:16s} {r['quantity']:22s} {r['limit']:9.4g} "
                         f"{r['min']:9.4g} {r['median']:9.4g} {r['max']:9.4g} "
                         f"{100 * r['over']:6.1f}%")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        return {"schema": "cl-planner/robust-check", "version": 1, "t_f": self.t_f,
                "source": self.source, "kind": self.kind, "uncertainty": self.uncertainty.to_dict(),
                "constraints": self.table,
                "samples": [{"index": s.index, "label": s.label, "feasible": ok}
                            for s, ok in zip(self.samples, self.feasible, strict=True)]}

    def write_json(self, path) -> None:
        from planner.core.io import atomic_write_text

        atomic_write_text(path, json.dumps(self.to_dict(), indent=1, allow_nan=False))

    def plot(self, path, effort) -> None:
        """The torque envelopes over the samples against the limits (a PNG)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        env = self.envelopes
        nv = env["lo"].shape[1]
        fig, axes = plt.subplots(nv, 1, figsize=(7, 1.9 * nv), sharex=True, squeeze=False)
        for j in range(nv):
            ax = axes[j, 0]
            ax.fill_between(env["t"], env["lo"][:, j], env["hi"][:, j], alpha=0.4,
                            label="samples")
            ax.plot(env["t"], env["nominal"][:, j], "k", lw=0.8, label="nominal robot")
            ax.axhline(effort[j], color="r", ls="--", lw=0.8)
            ax.axhline(-effort[j], color="r", ls="--", lw=0.8)
            ax.set_ylabel(f"{env['names'][j]} [N·m]")
        axes[0, 0].legend(loc="upper right", fontsize=7)
        axes[-1, 0].set_xlabel("t [s]")
        fig.suptitle(f"torque envelope over {len(self.samples)} samples, T_f = {self.t_f:.4f} s")
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
