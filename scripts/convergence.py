"""Step-halving study of the plant integration: T_f and peaks against the step h.

For each task and integrator, plans at h = 1 / (rate * substeps) for substeps 1, 2, 4, ...
(the controller rate stays fixed; only the plant step shrinks) and reports

- T_f of each plan and its change from the previous (twice as long) step;
- the limit peaks (every joint's velocity and effort peak, and position peak) of the
  motion at one common T_f (the first plan's), and their largest change from the
  previous step: relative to the peak for velocity and effort, relative to the joint's
  range for position;
- the effort peak of the active joint, over its limit.

    python scripts/convergence.py                       # planar3, UR5, Panda; every integrator
    python scripts/convergence.py --tasks planar3 --integrators euler --substeps 1 2 4 8 16
    python scripts/convergence.py --markdown            # rows for docs/modelling.md
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import planner  # noqa: E402
from planner.evaluation.constraints import QUANTITIES  # noqa: E402

# name -> (robot, plan keywords)
TASKS = {
    "planar3": ("planar3", {"order": 5}),
    "planar3-paper-cubic": (str(ROOT / "urdf" / "planar3.urdf"),
                            {"order": 3, "config": str(ROOT / "configs" / "planar3-paper.toml")}),
    "ur5": ("ur5", {}),
    "panda": ("panda", {}),
}


def peaks(problem, t_f: float) -> dict[tuple[str, str], tuple[float, float]]:
    """(peak, scale) of every limit constraint of the full motion at ``t_f``; scale is
    the peak itself for velocity and effort, the joint's range for position."""
    feas = problem.check(problem.rollout(t_f))
    lim = problem.robot.limits
    span = dict(zip(problem.robot.dof_names, lim.upper - lim.lower, strict=True))
    return {
        (m.joint, m.quantity): (m.peak, span[m.joint] if m.quantity == "position" else m.peak)
        for m in feas.margins
        if m.quantity in QUANTITIES
    }


def study(name: str, integrator: str, substeps: list[int]) -> list[dict]:
    robot, kw = TASKS[name]
    rows, prev, t_ref = [], None, None
    for n in substeps:
        t0 = time.perf_counter()
        res = planner.plan(robot, integrator=integrator, substeps=n, **kw)
        wall = time.perf_counter() - t0
        problem = res.plan.problem
        t_ref = res.t_f if t_ref is None else t_ref
        pk = peaks(problem, t_ref)
        act = res.active
        row = {
            "task": name, "integrator": integrator, "substeps": n,
            "h_ms": 1e3 * problem.settings.h, "t_f": res.t_f, "wall_s": wall,
            "active": f"{act.joint} {act.quantity}",
            "active_peak_over_limit": pk[(act.joint, act.quantity)][0] / act.limit
            if (act.joint, act.quantity) in pk else float("nan"),
            "dt_f_rel": float("nan"), "dpeak_rel": float("nan"), "dpeak_at": "",
        }
        if prev is not None:
            row["dt_f_rel"] = abs(res.t_f - prev["t_f"]) / prev["t_f"]
            worst = max(pk, key=lambda k: abs(pk[k][0] - prev["peaks"][k][0]) / pk[k][1])
            row["dpeak_rel"] = abs(pk[worst][0] - prev["peaks"][worst][0]) / pk[worst][1]
            row["dpeak_at"] = " ".join(worst)
        row["peaks"] = pk
        rows.append(row)
        prev = row
    return rows


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--tasks", nargs="+", default=["planar3", "ur5", "panda"], choices=TASKS)
    p.add_argument("--integrators", nargs="+", default=["rk4", "heun", "euler"],
                   choices=["rk4", "heun", "euler"])
    p.add_argument("--substeps", nargs="+", type=int, default=[1, 2, 4])
    p.add_argument("--markdown", action="store_true", help="print table rows")
    a = p.parse_args()
    if a.markdown:
        print("| task | integrator | h [ms] | T_f [s] | \\|ΔT_f\\| / T_f | active peak / limit "
              "| largest \\|Δpeak\\| (where) |")
        print("|---|---|---|---|---|---|---|")
    for name in a.tasks:
        for integ in a.integrators:
            for r in study(name, integ, a.substeps):
                dt = "" if np.isnan(r["dt_f_rel"]) else f"{100 * r['dt_f_rel']:.3g} %"
                dp = "" if np.isnan(r["dpeak_rel"]) else (
                    f"{100 * r['dpeak_rel']:.2g} % ({r['dpeak_at']})")
                if a.markdown:
                    print(f"| {name} | {integ} | {r['h_ms']:g} | {r['t_f']:.6f} | {dt} | "
                          f"{r['active_peak_over_limit']:.7f} ({r['active']}) | {dp} |")
                else:
                    print(f"{name:10} {integ:5} h={r['h_ms']:<7g}ms T_f={r['t_f']:.6f} s "
                          f"dT_f={dt:10} active {r['active']} peak/limit="
                          f"{r['active_peak_over_limit']:.7f} dpeak={dp} "
                          f"[{r['wall_s']:.1f} s]", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
