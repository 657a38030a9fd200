"""Figures of a plan (matplotlib, Agg): the curves of the paper's Fig. 4-11 and the GA.

Each figure is written as PNG and SVG, atomically, into one folder, named
``<robot>-<cubic|quintic>-<figure>.<ext>``:

- ``joint-angles``: q(t) per joint with its position limits (Fig. 4 and 8);
- ``joint-velocities``: q_dot(t) with the velocity limits (Fig. 5 and 9);
- ``joint-torques``: tau(t) with the effort limits (Fig. 6 and 10);
- ``end-effector``: reference against simulated motion per controlled component
  (Fig. 7 and 11);
- ``ga-convergence``: best feasible T_f and feasible share per generation.

Joint axes fit the motion (:func:`view_range`): a limit far from it is not drawn as a
line but named at the axis' edge ("↑ limit 6.283 rad").

Every figure is :data:`WIDTH_IN` x (:data:`HEADER_IN` + rows x :data:`ROW_IN`) inches
at :data:`DPI`, so its pixel size is known in advance.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from planner.core.io import atomic_path
from planner.reference.polynomial import ORDER_NAMES

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from planner.output.result import PlanResult

DPI = 100
WIDTH_IN = 8.0
ROW_IN = 2.0
HEADER_IN = 0.8
FORMATS = ("png", "svg")
FIGURES = ("joint-angles", "joint-velocities", "joint-torques", "end-effector", "ga-convergence")

_LIMIT = {"color": "#c62828", "linestyle": "--", "linewidth": 1.0}
_TF = {"color": "0.45", "linestyle": ":", "linewidth": 1.0}
_ARRIVAL = {"color": "#2e7d32", "linestyle": "-.", "linewidth": 1.0}


def _arrival_line(ax, result: PlanResult) -> None:
    """The arrival time (arrived and at rest for good), when the motion arrived."""
    if result.arrival_time is not None:
        ax.axvline(result.arrival_time, label="arrival (at the goal, at rest)", **_ARRIVAL)


def figure_pixels(rows: int) -> tuple[int, int]:
    """Width and height in [px] of a figure with ``rows`` stacked axes."""
    return round(WIDTH_IN * DPI), round((HEADER_IN + rows * ROW_IN) * DPI)


def export_plots(result: PlanResult, out_dir: str | os.PathLike) -> list[Path]:
    """Write every figure of ``result`` into ``out_dir`` (created if missing).

    Returns:
        The files written, PNG and SVG of each figure in :data:`FIGURES` order.
    """
    out = Path(out_dir)
    out.mkdir(exist_ok=True)
    problem = result.plan.problem
    order = ORDER_NAMES.get(problem.order, f"order{problem.order}")
    stem = f"{problem.robot.name}-{order}"
    figures = {
        "joint-angles": joint_figure(result, "position"),
        "joint-velocities": joint_figure(result, "velocity"),
        "joint-torques": joint_figure(result, "effort"),
        "end-effector": end_effector_figure(result),
        "ga-convergence": convergence_figure(result),
    }
    names = list(FIGURES)
    if problem.collision is not None and problem.collision.pairs:
        figures["clearance"] = clearance_figure(result)
        names.append("clearance")
    written = []
    for name in names:
        for fmt in FORMATS:
            written.append(_save(figures[name], out / f"{stem}-{name}.{fmt}", fmt))
    return written


def _save(fig: Figure, path: Path, fmt: str) -> Path:
    # Fixed metadata keeps reruns byte-identical where the format allows it.
    metadata = {"Date": None} if fmt == "svg" else {"Software": "cl-planner (matplotlib)"}
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=fmt, dpi=DPI, metadata=metadata)
    return path


def _new_figure(rows: int, title: str) -> tuple[Figure, list]:
    from matplotlib.figure import Figure

    w, h = figure_pixels(rows)
    fig = Figure(figsize=(w / DPI, h / DPI), dpi=DPI, layout="constrained")
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0].tolist()
    fig.suptitle(title, fontsize=11)
    for ax in axes:
        ax.grid(True, linewidth=0.4, alpha=0.6)
    return fig, axes


def _title(result: PlanResult, what: str) -> str:
    problem = result.plan.problem
    order = ORDER_NAMES.get(problem.order, f"order {problem.order}")
    return f"{problem.robot.name}, {order} reference, T_f = {result.t_f:.4f} s: {what}"


def _dof_units(result: PlanResult) -> list[str]:
    """'rad' or 'm' for each degree of freedom."""
    robot = result.plan.problem.robot
    kinds = robot.joint_axes(robot.q_from_dofs(result.plan.q0_dofs))
    return ["m" if kind == "prismatic" else "rad" for kind, _ in kinds]


_QUANTITY = {
    "position": ("joint angles", "q", "", "q"),
    "velocity": ("joint velocities", "q\u0307", "/s", "v"),
    "effort": ("joint torques", "\u03c4", "", "tau"),
}


def joint_figure(result: PlanResult, quantity: str) -> Figure:
    """One axis per joint: the simulated ``quantity`` with its limits.

    Args:
        quantity: "position", "velocity" or "effort".
    """
    robot = result.plan.problem.robot
    ro = result.rollout
    lim = robot.limits
    what, symbol, per_s, field = _QUANTITY[quantity]
    values = getattr(ro, field)
    units = _dof_units(result)
    fig, axes = _new_figure(robot.nv, _title(result, what))
    active = result.active
    for k, ax in enumerate(axes):
        unit = units[k]
        if quantity == "effort":
            unit = "N" if unit == "m" else "N\u00b7m"
            ax.step(ro.t, values[:, k], where="post", linewidth=1.2, label=symbol)
        else:
            ax.plot(ro.t, values[:, k], linewidth=1.2, label=symbol)
        unit += per_s if quantity == "velocity" else ""
        bounds = _bounds(quantity, lim, k)
        ax.axvline(result.t_f, label="T_f (end of the reference)", **_TF)
        _arrival_line(ax, result)
        name = lim.names[k]
        if active.joint == name and active.quantity == quantity:
            at = int(np.clip(np.searchsorted(ro.t, active.time), 0, len(ro.t) - 1))
            ax.plot([ro.t[at]], [values[at, k]], "o", color=_LIMIT["color"], markersize=5,
                    label="active constraint")
        ax.set_ylabel(f"{name}\n{symbol} [{unit}]")
        keep = _active_bound(bounds, values[:, k]) if active.joint == name and (
            active.quantity == quantity) else None
        lo, hi, inside = view_range(values[:, k], bounds, keep)
        for i, b in enumerate(inside):
            ax.axhline(b, label="limit" if i == 0 else None, **_LIMIT)
        for b in bounds:
            if b not in inside:
                _mark_off_scale(ax, b, unit, b > hi, _free_side(values[:, k], lo, hi, b > hi))
        ax.set_ylim(lo, hi)
    _figure_legend(fig, axes)
    axes[-1].set_xlabel("time t [s]")
    return fig


PAD = 0.06  # of the shown range, above and below
FLOOR = 0.01  # smallest shown range, as a fraction of the limit range


def view_range(
    values: np.ndarray, bounds: Sequence[float], keep: float | None = None
) -> tuple[float, float, list[float]]:
    """The y range of a joint axis and the limits drawn inside it.

    The view fits the motion: a limit is inside it only when it is no farther from the
    motion's range than that range is wide (so ±2π limits do not flatten a 0.5 rad
    motion), or when it is ``keep`` (the active constraint). A motion narrower than
    :data:`FLOOR` of the limit range is shown over that much, centred.

    Returns:
        (low, high, limits inside the view).
    """
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        finite = np.asarray(bounds or [0.0], dtype=float)
    lo, hi = float(finite.min()), float(finite.max())
    scale = (max(bounds) - min(bounds)) if len(bounds) > 1 else (abs(bounds[0]) if bounds else 0)
    floor = FLOOR * scale if scale > 0 else 1e-3 * max(1.0, abs(lo), abs(hi))
    if hi - lo < floor:
        mid = 0.5 * (lo + hi)
        lo, hi = mid - 0.5 * floor, mid + 0.5 * floor
    span = hi - lo
    inside = [b for b in bounds if b == keep or (lo - span <= b <= hi + span)]
    lo, hi = min([lo, *inside]), max([hi, *inside])
    pad = PAD * (hi - lo)
    return lo - pad, hi + pad, inside


def _active_bound(bounds: Sequence[float], values: np.ndarray) -> float | None:
    """The limit of ``bounds`` nearest to the motion (the one the active margin is on)."""
    finite = values[np.isfinite(values)]
    if not bounds or finite.size == 0:
        return None
    return min(bounds, key=lambda b: float(np.min(np.abs(finite - b))))


def _free_side(values: np.ndarray, lo: float, hi: float, top: bool) -> str:
    """"left" or "right": the end of the axis where the curve keeps farther from the
    top (or bottom) edge, for a label there."""
    n = max(1, len(values) // 6)
    ends = {"left": values[:n], "right": values[-n:]}
    room = {}
    for side, v in ends.items():
        v = v[np.isfinite(v)]
        room[side] = (hi - v.max() if top else v.min() - lo) if v.size else hi - lo
    return "right" if room["right"] >= room["left"] else "left"


def _mark_off_scale(ax, value: float, unit: str, above: bool, side: str = "right") -> None:
    """Name a limit beyond the view at the axis' top or bottom edge, on ``side``."""
    arrow = "\u2191" if above else "\u2193"
    ax.annotate(
        f"{arrow} limit {value:.4g} {unit}",
        xy=(0.995 if side == "right" else 0.005, 0.97 if above else 0.03),
        xycoords="axes fraction", ha=side, va="top" if above else "bottom", fontsize=8,
        color=_LIMIT["color"],
        bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8},
        gid="off-scale-limit",
    )


def _figure_legend(fig: Figure, axes: list) -> None:
    """One legend below the axes with every distinct label."""
    seen: dict[str, object] = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            seen.setdefault(label, handle)
    fig.legend(list(seen.values()), list(seen), loc="outside lower center", ncol=len(seen),
               fontsize=9, frameon=False)


def _bounds(quantity: str, lim, k: int) -> list[float]:
    if quantity == "position":
        return [float(b) for b in (lim.lower[k], lim.upper[k]) if math.isfinite(b)]
    value = float(lim.velocity[k] if quantity == "velocity" else lim.effort[k])
    return [-value, value]


def end_effector_figure(result: PlanResult) -> Figure:
    """One axis per controlled component: reference z_d(t) and simulated z(t)."""
    task = result.plan.problem.task
    ro = result.rollout
    fig, axes = _new_figure(task.dim, _title(result, "end effector, reference and simulated"))
    z_d = ro.z_d if ro.z_d is not None else np.full((len(ro.t), task.dim), np.nan)
    z = ro.z if ro.z is not None else np.full((len(ro.t), task.dim), np.nan)
    for i, ax in enumerate(axes):
        ax.plot(ro.t, z_d[:, i], "--", color="#c2188f", linewidth=1.3, label="reference")
        ax.plot(ro.t, z[:, i], color="#202020", linewidth=1.1, label="simulated")
        ax.axvline(result.t_f, label="T_f (end of the reference)", **_TF)
        _arrival_line(ax, result)
        ax.set_ylabel(f"{task.components[i]} [{task.units[i]}]")
    _figure_legend(fig, axes)
    axes[-1].set_xlabel("time t [s]")
    return fig


def convergence_figure(result: PlanResult) -> Figure:
    """Best feasible T_f and the feasible share of each GA generation."""
    history = result.search.history
    gen = np.array([h.generation for h in history], dtype=float)
    best = np.array([h.best_duration for h in history], dtype=float)
    share = np.array([100.0 * h.feasible_share for h in history], dtype=float)
    fig, (ax_t, ax_s) = _new_figure(2, _title(result, "GA convergence"))
    ax_t.plot(gen, best, "o-", markersize=4, linewidth=1.2, label="best feasible T_f of the GA")
    if result.search.polish_steps:
        ax_t.axhline(result.t_f, color="#2e7d32", linestyle="--", linewidth=1.0,
                     label=f"after {result.search.polish_steps} bisection steps")
    ax_t.set_ylabel("T_f [s]")
    ax_t.legend(loc="upper right", fontsize=8)
    ax_s.bar(gen, share, width=0.7, color="#1565c0", alpha=0.8)
    ax_s.set_ylim(0, 105)
    ax_s.set_ylabel("feasible share [%]")
    ax_s.set_xlabel("generation [count]")
    _integer_ticks(ax_s, gen)
    return fig


def _integer_ticks(ax, gen: Sequence[float]) -> None:
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    if len(gen):
        ax.set_xlim(min(gen) - 0.6, max(gen) + 0.6)


def clearance_figure(result: PlanResult) -> Figure:
    """The smallest distance to an obstacle and between two links along the motion, every
    few ticks (all pairs), with the clearance and the closest approach."""
    problem = result.plan.problem
    cm, ro = problem.collision, result.rollout
    every = max(1, len(ro.t) // 400)
    rows = np.r_[np.arange(0, len(ro.t), every), len(ro.t) - 1]
    to_obstacle = np.array([b >= cm.n_robot for _, b in cm.pairs])
    near, self_near = [], []
    for k in rows:
        d = cm.distances(problem.robot.q_from_dofs(ro.q[k]))
        near.append(d[to_obstacle].min() if to_obstacle.any() else np.nan)
        self_near.append(d[~to_obstacle].min() if (~to_obstacle).any() else np.nan)
    fig, (ax,) = _new_figure(1, _title(result, "clearance"))
    t = ro.t[rows]
    ax.plot(t, 1e3 * np.array(near), linewidth=1.2, color="#1565c0",
            label="robot to the nearest obstacle")
    ax.plot(t, 1e3 * np.array(self_near), linewidth=1.2, color="#6a1b9a",
            label="between two links")
    ax.axhline(1e3 * cm.clearance, color="#c62828", linestyle="--", linewidth=1.0,
               label=f"clearance {1e3 * cm.clearance:g} mm")
    m = [m for m in result.feasibility.margins if m.quantity == "clearance"]
    if m and np.isfinite(m[0].time):
        ax.plot([m[0].time], [1e3 * m[0].peak], "o", color="#c62828", markersize=5,
                label=f"closest: {m[0].bodies[0]} / {m[0].bodies[1]}")
    ax.axvline(result.t_f, color="0.5", linewidth=0.8, linestyle=":")
    ax.set_ylabel("distance [mm]")
    ax.set_xlabel("t [s]")
    ax.legend(loc="upper right", fontsize=8)
    return fig
