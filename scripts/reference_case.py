"""Numbers and figures of docs/reference-case.md (the paper's planar 3-DOF case).

Runs the real GA (``planner.solve``) for the cubic and the quintic with
``configs/planar3-paper.toml``, writes the project's figures (planner.output.plots)
plus two comparison figures into ``docs/figures/reference-case/``, and prints every
number the document quotes, as Markdown, with a JSON copy next to the figures.

    python scripts/reference_case.py            # about two minutes on one core
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from planner import build as config
from planner.baselines import bounds
from planner.core.io import atomic_path, atomic_write_text
from planner.evaluation.evaluator import Evaluator
from planner.output.plots import export_plots
from planner.output.result import PlanResult
from planner.reference.polynomial import ORDER_NAMES
from planner.run import solve
from planner.search.plan import Plan
from planner.spec import config as spec_config

ROOT = Path(__file__).resolve().parent.parent
URDF = ROOT / "urdf" / "planar3.urdf"
CONFIG = ROOT / "configs" / "planar3-paper.toml"
OUT = ROOT / "docs" / "figures" / "reference-case"
PAPER_T = {3: 1.290893, 5: 1.610158}
PAPER_POLY = {
    3: [
        "x = 1.7317 - 5.2779 t^2 + 2.7257 t^3",
        "y = 1.5853 - 1.4498 t^2 + 0.7487 t^3",
        "theta = 1.0472 + 2.8279 t^2 - 1.4604 t^3",
    ],
    5: [
        "x = 1.7317 - 7.0229 t^3 + 6.5424 t^4 - 1.6253 t^5",
        "y = 1.5853 - 1.9291 t^3 + 1.7971 t^4 - 0.4464 t^5",
        "theta = 1.0472 + 3.7628 t^3 - 3.5054 t^4 + 0.8708 t^5",
    ],
}
NAME = ORDER_NAMES


def paper_spec(order: int, **overrides: Any) -> dict[str, Any]:
    """The paper's task with the reference configuration and ``overrides`` (dotted keys)."""
    return spec_config.merge(
        spec_config.load_toml(spec_config.task_file("planar3")),
        spec_config.load_toml(CONFIG),
        {"robot.urdf": str(URDF), "task.order": order},
        overrides,
    )


def min_feasible(plan: Plan, step: float = 0.02, resolution: float = 1e-4) -> float:
    """Scan + bisection of the minimum feasible T_f in [s] (as scripts/calibrate_gains.py)."""
    problem = Evaluator(plan.problem)  # the scan's evaluations, each simulated once
    prev = None
    for t in np.arange(plan.search.t_min, plan.search.t_max + 0.5 * step, step):
        if problem.evaluate(float(t)).feasible:
            if prev is None:
                return float(t)
            lo, hi = prev, float(t)
            while hi - lo > resolution:
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if problem.evaluate(mid).feasible else (mid, hi)
            return hi
        prev = float(t)
    return float("inf")


def motion_numbers(result: PlanResult) -> dict[str, Any]:
    """Peaks, ranges, tracking and final errors of the recorded best motion."""
    ro = result.rollout
    lim = result.plan.problem.robot.limits
    moving = ro.t <= result.t_f + 1e-12
    e = ro.z_d - ro.z
    e_pos = np.linalg.norm(e[:, :2], axis=1)
    along, cross = track_errors(ro)
    return {
        "t_f": result.t_f,
        "ga_t_f": result.search.ga_best_duration,
        "simulations": result.simulations,
        "active": f"{result.active.joint} {result.active.quantity}",
        "active_time": result.active.time,
        "q_min": ro.q.min(axis=0).tolist(),
        "q_max": ro.q.max(axis=0).tolist(),
        "q_lower": lim.lower.tolist(),
        "q_upper": lim.upper.tolist(),
        "peak_velocity": np.abs(ro.v).max(axis=0).tolist(),
        "peak_effort": np.abs(ro.tau).max(axis=0).tolist(),
        "max_position_error": float(e_pos[moving].max()),
        "max_position_error_time": float(ro.t[moving][np.argmax(e_pos[moving])]),
        "rms_position_error": float(np.sqrt(np.mean(e_pos[moving] ** 2))),
        "max_theta_error": float(np.abs(e[moving, 2]).max()),
        "position_error_at_t_f": float(e_pos[moving][-1]),
        "max_along_track_lag": float(np.abs(along[moving]).max()),
        "max_cross_track_error": float(np.abs(cross).max()),
        "final_position_error": ro.final_position_error,
        "final_orientation_error": ro.final_orientation_error,
        "polynomials": result.polynomials(),
        "polynomials_at_paper_t": result.plan.problem.reference(
            PAPER_T[result.plan.problem.order]
        ).format(),
    }


def track_errors(ro) -> tuple[np.ndarray, np.ndarray]:
    """Along-track lag and cross-track deviation in [m] of the end effector from its
    reference, relative to the straight start-goal line."""
    p0, pf = ro.z_d[0, :2], ro.z_d[-1, :2]
    u = (pf - p0) / np.linalg.norm(pf - p0)
    d = ro.z_d[:, :2] - ro.z[:, :2]
    along = d @ u
    rel = ro.z[:, :2] - p0
    cross = rel[:, 0] * u[1] - rel[:, 1] * u[0]
    return along, cross


def vertical_plane_torque(plan: Plan) -> dict[str, Any]:
    """Static joint torques if gravity lay in the plane of motion (-y), uniform rods."""
    robot = plan.problem.robot
    model = robot.model.copy()
    model.gravity.linear = np.array([0.0, -9.81, 0.0])
    data = model.createData()
    at_q0 = pin.computeGeneralizedGravity(model, data, robot.q_from_dofs(plan.q0_dofs))
    path = bounds.joint_path(plan.problem)
    along = np.array(
        [pin.computeGeneralizedGravity(model, data, robot.q_from_dofs(q)) for q in path.q]
    )
    return {"at_q0": at_q0.tolist(), "max_along_path": np.abs(along).max(axis=0).tolist()}


def bound_numbers(plan: Plan, plan_t_f: float) -> dict[str, Any]:
    """Open-loop polynomial T_f and the TOPP-RA bound, with their peaks, and the
    perfect-tracking torques of the polynomial at the planned ``plan_t_f`` [s]."""
    problem = plan.problem
    path = bounds.joint_path(problem)
    t_open = bounds.open_loop_bound(problem, path)
    open_prof = bounds.open_loop_profile(problem, t_open, path)
    topp = bounds.toppra_profile(problem, path)
    lim = problem.robot.limits
    at_plan = bounds.open_loop_profile(problem, plan_t_f, path)
    k = np.unravel_index(np.argmax(np.abs(at_plan.tau)), at_plan.tau.shape)
    return {
        "open_loop_at_planned_t_f_peak_effort": at_plan.peaks.effort.tolist(),
        "open_loop_at_planned_t_f_peak_time": float(at_plan.t[k[0]]),
        "open_loop_t_f": t_open,
        "open_loop_active": open_prof.peaks.active(lim.names, lim),
        "open_loop_peak_effort": open_prof.peaks.effort.tolist(),
        "open_loop_peak_velocity": open_prof.peaks.velocity.tolist(),
        "toppra_t_f": topp.duration,
        "toppra_peak_effort": topp.peaks.effort.tolist(),
        "toppra_peak_velocity": topp.peaks.velocity.tolist(),
        "path_q_min": path.q.min(axis=0).tolist(),
        "path_q_max": path.q.max(axis=0).tolist(),
        "ik_residual": path.residual,
    }


def sensitivity(orders: Sequence[int]) -> list[dict[str, Any]]:
    """Minimum feasible T_f (scan + bisection) around the reference configuration."""
    base = spec_config.load_toml(CONFIG)
    kp, kd = base["controller.kp"], base["controller.kd"]
    cases: list[tuple[str, dict[str, Any]]] = [
        ("reference configuration", {}),
        ("controller rate 2 kHz", {"controller.rate": 2000.0}),
        ("controller rate 5 kHz", {"controller.rate": 5000.0}),
        ("settle 2 s", {"simulation.settle": 2.0}),
        ("arrival 1 mm / 0.002 rad", {"arrival.position": 1e-3, "arrival.orientation": 2e-3}),
        ("theta row kappa = 0.05", {"controller.kp": [kp[0], kp[1], 0.05 * kp[0]],
                                     "controller.kd": [kd[0], kd[1], 0.05 * kd[0]]}),
        ("theta row 1000 / 10", {"controller.kp": [kp[0], kp[1], 1000.0],
                                  "controller.kd": [kd[0], kd[1], 10.0]}),
        ("x/y Kp -10 %", {"controller.kp": [0.9 * kp[0], 0.9 * kp[1], kp[2]]}),
        ("x/y Kd -10 %", {"controller.kd": [0.9 * kd[0], 0.9 * kd[1], kd[2]]}),
        ("project default gains 200 / 30", {"controller.kp": 200.0, "controller.kd": 30.0}),
    ]
    rows = []
    for label, over in cases:
        row: dict[str, Any] = {"case": label}
        for order in orders:
            plan = config.build(paper_spec(order, **over))
            t = min_feasible(plan)
            row[NAME[order]] = t
            if np.isfinite(t):
                a = Evaluator(plan.problem).evaluate(t).feasibility.active
                row[NAME[order] + "_active"] = f"{a.joint} {a.quantity}"
        rows.append(row)
        print(f"  sensitivity: {row}", file=sys.stderr, flush=True)
    return rows


def comparison_figures(results: dict[int, PlanResult], out: Path) -> list[Path]:
    """End-effector path in the plane and joint-1 torque: closed loop, open loop, TOPP-RA."""
    from matplotlib.figure import Figure

    written = []
    fig = Figure(figsize=(8.0, 6.4), dpi=100, layout="constrained")
    ax, ax_e = fig.subplots(2, 1, height_ratios=[1.0, 1.2])
    first = results[min(results)]
    ro = first.rollout
    ax.plot(ro.z_d[:, 0], ro.z_d[:, 1], "--", color="#c2188f", lw=1.4,
            label="reference (straight line, both orders)")
    for order, res in results.items():
        ax.plot(res.rollout.z[:, 0], res.rollout.z[:, 1], lw=1.2,
                label=f"simulated, {NAME[order]} (T_f = {res.t_f:.4f} s)")
    ax.plot(ro.z_d[0, 0], ro.z_d[0, 1], "o", color="k", label="start")
    ax.plot(ro.z_d[-1, 0], ro.z_d[-1, 1], "s", color="k", label="goal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    ax.grid(True, lw=0.4, alpha=0.6)
    ax.legend(fontsize=8, loc="upper left", ncol=2)
    for order, res in results.items():
        along, cross = track_errors(res.rollout)
        line = ax_e.plot(res.rollout.t, along, lw=1.2, label=f"{NAME[order]}: lag along the path")
        ax_e.plot(res.rollout.t, 10.0 * cross, ":", lw=1.2, color=line[0].get_color(),
                  label=f"{NAME[order]}: deviation across the path x 10")
        ax_e.axvline(res.t_f, color=line[0].get_color(), ls="--", lw=0.8)
    ax_e.set_xlabel("time t [s]  (dashed: T_f)")
    ax_e.set_ylabel("tracking error [m]")
    ax_e.grid(True, lw=0.4, alpha=0.6)
    ax_e.legend(fontsize=8, loc="upper right")
    fig.suptitle("planar3: end-effector path, reference and simulated", fontsize=11)
    written.append(_save(fig, out / "planar3-path-xy.png"))

    fig = Figure(figsize=(8.0, 5.6), dpi=100, layout="constrained")
    axes = fig.subplots(len(results), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (order, res) in zip(axes, results.items(), strict=True):
        problem = res.plan.problem
        path = bounds.joint_path(problem)
        ol = bounds.open_loop_profile(problem, res.t_f, path)
        topp = bounds.toppra_profile(problem, path)
        ax.step(res.rollout.t, res.rollout.tau[:, 0], where="post", lw=1.3,
                label="closed loop (controller torque)")
        ax.plot(ol.t, ol.tau[:, 0], lw=1.1, label="same polynomial, perfect tracking (RNEA)")
        ax.plot(topp.t, topp.tau[:, 0], lw=1.1, label="TOPP-RA time-optimal, perfect tracking")
        for b in (-25.0, 25.0):
            ax.axhline(b, color="#c62828", ls="--", lw=1.0)
        ax.axvline(res.t_f, color="0.45", ls=":", lw=1.0)
        ax.set_ylabel(f"{NAME[order]}\njoint1 τ [N·m]")
        ax.grid(True, lw=0.4, alpha=0.6)
    axes[0].legend(fontsize=8, loc="upper right")
    axes[-1].set_xlabel("time t [s]")
    fig.suptitle("planar3: joint 1 torque at the planned T_f, with and without the controller",
                 fontsize=11)
    written.append(_save(fig, out / "planar3-joint1-torque-price.png"))
    return written


def _save(fig, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=100, metadata={"Software": "cl-planner (matplotlib)"})
    return path


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=None,
                   help="folder of the figures and JSON [default: a new temporary folder; "
                   f"the document's figures are in {OUT.relative_to(ROOT)}]")
    p.add_argument("--no-sensitivity", action="store_true", help="skip the sensitivity scans")
    args = p.parse_args(argv)
    if args.out is None:
        args.out = Path(tempfile.mkdtemp(prefix="reference-case-"))
    args.out.mkdir(parents=True, exist_ok=True)
    print(f"writing into {args.out}", file=sys.stderr, flush=True)
    report: dict[str, Any] = {"config": str(CONFIG.relative_to(ROOT))}
    results: dict[int, PlanResult] = {}
    for order in (3, 5):
        plan = config.build(paper_spec(order))
        res = solve(plan)
        results[order] = res
        for path in export_plots(res, args.out):
            if path.suffix == ".svg":  # the document embeds the PNGs only
                path.unlink()
        report[NAME[order]] = {
            "paper_t_f": PAPER_T[order],
            "residual": res.t_f / PAPER_T[order] - 1.0,
            "paper_polynomials": PAPER_POLY[order],
            **motion_numbers(res),
            **bound_numbers(plan, res.t_f),
        }
        print(f"  {NAME[order]}: T_f = {res.t_f:.6f} s", file=sys.stderr, flush=True)
    report["vertical_plane_static_torque"] = vertical_plane_torque(config.build(paper_spec(3)))
    comparison_figures(results, args.out)
    if not args.no_sensitivity:
        report["sensitivity"] = sensitivity((3, 5))
    atomic_write_text(args.out / "numbers.json", json.dumps(report, indent=1, default=float))
    print(json.dumps(report, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
