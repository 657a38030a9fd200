"""Outputs of a Pareto front (:class:`planner.output.pareto.ParetoResult`): CSV, figure, pages.

- :func:`write_csv`: one row per front point: decision variables, every criterion of
  :data:`planner.evaluation.objectives.NAMES`, the active constraint and its margin;
- :func:`export_front_plot`: ``<robot>-pareto.png`` and ``.svg``, the front over every
  feasible evaluation (grey), the minimum-time point marked; three objectives are
  shown as their three pairwise projections;
- :func:`export_extreme_pages`: the animated page (:func:`planner.output.html.
  export_html`) of the point minimising each objective, ``<stem>-min-<name>.html``.
"""

from __future__ import annotations

import csv
import io
import os
from itertools import combinations
from pathlib import Path

import numpy as np

from planner.core.io import atomic_write_text
from planner.evaluation.objectives import NAMES, UNITS


def csv_text(result) -> str:
    """The front as CSV text (header line first)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([*result.space.names, *NAMES, "active_joint", "active_quantity",
                "active_margin"])
    for p in result.points:
        w.writerow([*(f"{v:.10g}" for v in p.x),
                    *(f"{p.objectives.value(n):.10g}" for n in NAMES),
                    p.active.joint, p.active.quantity, f"{p.active.margin:.6g}"])
    return buf.getvalue()


def write_csv(result, path: str | os.PathLike) -> None:
    """Write :func:`csv_text` atomically."""
    atomic_write_text(path, csv_text(result))


def _label(name: str, objective: str = "arrival") -> str:
    """Axis label; ``time`` says what it is under the plan's objective."""
    if name == "time":
        return f"time = {'T_f' if objective == 'reference' else 'arrival'} [{UNITS[name]}]"
    return f"{name} [{UNITS[name]}]"


def front_figure(result):
    """The matplotlib Figure of the front."""
    from matplotlib.figure import Figure

    names = result.criteria.objectives
    pairs = list(combinations(range(len(names)), 2))
    fig = Figure(figsize=(5.5 * len(pairs), 4.2), dpi=100, layout="constrained")
    axes = fig.subplots(1, len(pairs), squeeze=False)[0]
    search = [ev for ev in result.evaluated if ev.objectives is not None]
    Fall = np.array([[ev.objectives.value(n) for n in names] for ev in search])
    F = result.values
    m = result.min_time_index
    for ax, (i, j) in zip(axes, pairs, strict=True):
        if len(Fall):
            ax.scatter(Fall[:, i], Fall[:, j], s=8, color="0.75", label="simulated, limits hold")
        order = np.argsort(F[:, i])
        ax.plot(F[order, i], F[order, j], "o-", color="#1565c0", markersize=4,
                linewidth=1.0, label="Pareto front")
        ax.plot(F[m, i], F[m, j], "*", color="#c62828", markersize=14,
                label=f"minimum time, T_f = {result.points[m].t_f:.4f} s")
        objective = result.plan.problem.objective
        ax.set_xlabel(_label(names[i], objective))
        ax.set_ylabel(_label(names[j], objective))
        ax.grid(True, linewidth=0.4, alpha=0.6)
        ax.legend(fontsize=8)
    p = result.plan.problem
    fig.suptitle(f"{p.robot.name}: {result.algorithm} front of {', '.join(names)} "
                 f"({len(result.points)} points, hypervolume {result.hypervolume:.4g})",
                 fontsize=11)
    return fig


def export_front_plot(result, out_dir: str | os.PathLike) -> list[Path]:
    """Write ``<robot>-pareto.png`` and ``.svg`` into ``out_dir`` (created if missing)."""
    from planner.output.plots import FORMATS, _save

    out = Path(out_dir)
    out.mkdir(exist_ok=True)
    fig = front_figure(result)
    stem = f"{result.plan.problem.robot.name}-pareto"
    return [_save(fig, out / f"{stem}.{fmt}", fmt) for fmt in FORMATS]


def extreme_page_paths(path: str | os.PathLike, names) -> dict[str, Path]:
    """``<stem>-min-<name>.html`` next to ``path`` for each objective name."""
    p = Path(path)
    stem = p.name[: -len(p.suffix)] if p.suffix else p.name
    return {n: p.with_name(f"{stem}-min-{n}.html") for n in names}


def export_extreme_pages(result, path: str | os.PathLike, geometry: str | None = None
                         ) -> list[Path]:
    """The page of the point minimising each objective; returns the files written."""
    from planner.output.html import export_html

    targets = extreme_page_paths(path, result.criteria.objectives)
    done: dict[int, object] = {}
    written = []
    for name, index in result.extremes().items():
        if index not in done:
            done[index] = result.point_result(index)
        export_html(done[index], targets[name], geometry=geometry)
        written.append(targets[name])
    return written
