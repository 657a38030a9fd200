"""The outputs of a plan-compare suite: one row per (robot, order), as a Markdown table, a
CSV file and a bar chart of T_f against the TOPP-RA bound (docs/robots.md)."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from planner.reference.polynomial import ORDER_NAMES

FILE_NAMES = {"markdown": "compare.md", "csv": "compare.csv", "chart": "compare.png"}


@dataclass(frozen=True)
class Row:
    """The outcome of one :class:`Job`.

    Attributes:
        robot: robot name.
        order: polynomial order.
        status: "planned" (feasible T_f found), "infeasible" (none in the search
            interval; the values are those of the least-violating T_f), "skipped" (the
            robot cannot be planned) or "failed" (an error while planning).
        dof: degrees of freedom, None if the robot did not load.
        t_f: motion time in [s].
        active: the tightest constraint, "joint quantity".
        active_margin: its margin, fraction of the limit still free.
        effort_ratio: peak |tau| / tau_max over all joints and the whole run.
        velocity_ratio: peak |q_dot| / q_dot_max over all joints and the whole run.
        position_error: final end-effector position error in [m].
        orientation_error: final end-effector orientation error in [rad].
        toppra_bound: time-optimal duration of the same path with perfect tracking
            (TOPP-RA, extrapolated to its grid limit with an error estimate below 0.02 %,
            :func:`planner.baselines.bounds.extrapolated_toppra_bound`) in [s]; ``inf`` if
            no timing meets the limits.
        open_loop_bound: smallest T_f of the same polynomial with perfect tracking in [s].
        simulations: closed-loop simulations run by the search.
        wall_time: planning time (search and final rollout) in [s].
        arrival_time: when the end effector has arrived and the arm is at rest, in [s]
            from the start (None: not within the simulated horizon).
        warning: doubts about a planned T_f (at an end of the search interval).
        error: exception class behind a skipped or failed row.
        reason: why the row is skipped, failed or infeasible, or why a bound is missing.
        timing: the timing law (``poly``, ``topp``).
        controller: the torque law (``jtpd``, ``osc``).
        toppra_bound_error: the extrapolation's error estimate [s].
        toppra_arrival: the bound's motion judged by the planner's arrival rule [s]
            (when its perfectly tracked motion enters the arrival band at rest).
        settle: the settle time of the answer [s] (grown when the given one bound it).
    """

    robot: str
    order: int
    status: str
    dof: int | None = None
    t_f: float | None = None
    active: str = ""
    active_margin: float | None = None
    effort_ratio: float | None = None
    velocity_ratio: float | None = None
    position_error: float | None = None
    orientation_error: float | None = None
    toppra_bound: float | None = None
    open_loop_bound: float | None = None
    simulations: int | None = None
    wall_time: float | None = None
    arrival_time: float | None = None
    warning: str = ""
    error: str = ""
    reason: str = ""
    timing: str = "poly"
    controller: str = "jtpd"
    toppra_bound_error: float | None = None
    toppra_arrival: float | None = None
    settle: float | None = None

    @property
    def bound_ratio(self) -> float | None:
        """T_f divided by the TOPP-RA bound (>= 1 up to discretisation)."""
        return self._over_bound(self.t_f)

    @property
    def arrival_ratio(self) -> float | None:
        """Arrival time divided by the TOPP-RA bound's arrival under the same rule (the
        bound itself when that was not computed)."""
        ref = self.toppra_arrival if self.toppra_arrival is not None else self.toppra_bound
        if self.arrival_time is None or ref is None or not math.isfinite(ref):
            return None
        return self.arrival_time / ref

    def _over_bound(self, x: float | None) -> float | None:
        if x is None or self.toppra_bound is None or not math.isfinite(self.toppra_bound):
            return None
        return x / self.toppra_bound


TABLE_COLUMNS = (
    "robot",
    "DOF",
    "timing",
    "controller",
    "T_f [s]",
    "arrival [s]",
    "active constraint",
    "peak abs(tau)/tau_max",
    "peak abs(qdot)/qdot_max",
    "final pos. error [mm]",
    "final rot. error [mrad]",
    "TOPP-RA bound [s]",
    "T_f / bound",
    "arrival / bound",
    "wall time [s]",
    "status",
)


def _fmt(x: float | int | None, spec: str) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, float) and math.isinf(x):
        return "inf"
    return format(x, spec)


def _short(reason: str) -> str:
    """The first clause of a message: what is wrong, without the how-to-fix tail."""
    return reason.split("; ")[0]


def _scaled(x: float | None, factor: float) -> float | None:
    return None if x is None else x * factor


def markdown_table(rows: Sequence[Row]) -> str:
    """The rows as a Markdown table (one line per row, reasons shortened)."""

    def cell(text: str) -> str:
        return text.replace("|", "\\|").replace("\n", " ")

    lines = ["| " + " | ".join(TABLE_COLUMNS) + " |", "|" + "---|" * len(TABLE_COLUMNS)]
    for r in rows:
        if r.status == "planned":
            status = f"planned; warning: {_short(r.warning)}" if r.warning else "planned"
        else:
            why = _short(r.reason) if r.reason else ""
            status = f"{r.status}: {why}" if why else r.status
        values = [
            r.robot,
            _fmt(r.dof, "d"),
            ORDER_NAMES.get(r.order, str(r.order)) if r.timing == "poly" else r.timing,
            r.controller,
            _fmt(r.t_f, ".4f"),
            _fmt(r.arrival_time, ".3f"),
            r.active or "n/a",
            _fmt(r.effort_ratio, ".3f"),
            _fmt(r.velocity_ratio, ".3f"),
            _fmt(_scaled(r.position_error, 1e3), ".2g"),
            _fmt(_scaled(r.orientation_error, 1e3), ".2g"),
            _fmt(r.toppra_bound, ".4f"),
            _fmt(r.bound_ratio, ".3f"),
            _fmt(r.arrival_ratio, ".3f"),
            _fmt(r.wall_time, ".1f"),
            status,
        ]
        lines.append("| " + " | ".join(cell(v) for v in values) + " |")
    return "\n".join(lines) + "\n"


CSV_COLUMNS = tuple(f.name for f in fields(Row)) + ("bound_ratio", "arrival_ratio")


def csv_text(rows: Sequence[Row]) -> str:
    """The rows as CSV with a header line; SI units ([s], [m], [rad]); empty = n/a."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for r in rows:
        data = asdict(r)
        data["bound_ratio"] = r.bound_ratio
        data["arrival_ratio"] = r.arrival_ratio
        writer.writerow(["" if data[c] is None else _csv_value(data[c]) for c in CSV_COLUMNS])
    return buf.getvalue()


def _csv_value(x: Any) -> str:
    if isinstance(x, float):
        return "inf" if math.isinf(x) else repr(x)
    return str(x)


def bar_chart(rows: Sequence[Row], path: str | Path) -> None:
    """Bar chart of T_f and the TOPP-RA bound per row, written atomically as PNG.

    Rows without a T_f (skipped, failed) keep their place on the axis, labelled with
    their status.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from planner.core.io import atomic_path

    x = np.arange(len(rows))
    t_f = [r.t_f if r.t_f is not None else 0.0 for r in rows]
    bound = [
        r.toppra_bound if r.toppra_bound is not None and math.isfinite(r.toppra_bound) else 0.0
        for r in rows
    ]
    fig, ax = plt.subplots(figsize=(max(6.0, 0.6 * len(rows) + 2.0), 5.0), dpi=110)
    try:
        width = 0.4
        colors = ["tab:blue" if r.status == "planned" else "tab:orange" for r in rows]
        ax.bar(x - width / 2, t_f, width, color=colors, label="closed-loop T_f")
        ax.bar(x + width / 2, bound, width, color="0.6", hatch="//", label="TOPP-RA bound")
        top = max([*t_f, *bound, 1e-3])
        for k, r in enumerate(rows):
            if r.t_f is None:
                ax.text(k, 0.02 * top, r.status, rotation=90, ha="center", va="bottom",
                        color="tab:red", fontsize=8)
            elif r.status != "planned":
                ax.text(k - width / 2, t_f[k], r.status, rotation=90, ha="center",
                        va="bottom", color="tab:orange", fontsize=8)
        labels = [f"{r.robot} {_law(r)}" for r in rows]
        ax.set_xticks(x, labels, fontsize=8, rotation=35, ha="right", rotation_mode="anchor")
        ax.set_ylabel("motion time [s]")
        ax.set_title("Minimum motion time T_f (closed loop) and TOPP-RA bound of the same path")
        ax.set_ylim(0, 1.15 * top)
        ax.legend(loc="upper left", fontsize=8)
        ax.grid(axis="y", alpha=0.3)
        fig.tight_layout()
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png")
    finally:
        plt.close(fig)


def _law(r: Row) -> str:
    """The timing (the order for poly) and, when not the paper's, the controller."""
    timing = ORDER_NAMES.get(r.order, str(r.order)) if r.timing == "poly" else r.timing
    return timing if r.controller == "jtpd" else f"{timing}/{r.controller}"


def write_outputs(rows: Sequence[Row], out_dir: str | Path, header: str = "") -> list[Path]:
    """Write the Markdown table, the CSV and the chart into ``out_dir`` atomically.

    Args:
        rows: the suite's rows.
        out_dir: output folder (created if missing; its parent must exist).
        header: Markdown text put above the table (for example the command line).

    Returns:
        The written paths: Markdown, CSV, PNG.
    """
    from planner.core.io import atomic_write_text

    out = Path(out_dir)
    out.mkdir(exist_ok=True)
    md, cs, png = (out / FILE_NAMES[k] for k in ("markdown", "csv", "chart"))
    atomic_write_text(md, (header + "\n\n" if header else "") + markdown_table(rows))
    atomic_write_text(cs, csv_text(rows))
    bar_chart(rows, png)
    return [md, cs, png]
