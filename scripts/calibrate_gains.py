"""Fit the unpublished controller gains of the paper's planar 3-DOF case.

The paper (docs/reference-case.md) reports the minimum motion time T_f of the cubic
(1.290893 s) and the quintic (1.610158 s) reference under its J^T-PD controller, but not
the gains Kp, Kd. This script searches the gains for which this planner gives both
numbers.

Unknowns. Two reported numbers can pin two gains, so by default two are fitted: one Kp
[N/m] and one Kd [N·s/m] shared by x and y, with the theta row scaled by a fixed factor
kappa [m^2] (``--kappa``, default 0.1): Kp_theta = kappa Kp, Kd_theta = kappa Kd. Equal
ratios Kd/Kp give every component the same lag time; kappa is the squared lever arm
that turns a translational stiffness into a rotational one, and it keeps the rotational
loop, whose task-space inertia is small, stable at the 1 kHz controller rate (see
docs/reference-case.md). ``--free-theta`` fits all four gains instead; ``--fix-theta
KP KD`` holds the theta pair at given values and fits the x/y pair.

Inner loop (cheap and honest): for given gains and order, the minimum feasible T_f is
found like the GA would find it, but deterministically: T_f is scanned upwards from
``--t-lo`` in steps of ``--scan-step`` with ``PlanningProblem.evaluate`` (the full
closed-loop simulation and every limit and arrival check), and the first feasible
value is refined by bisection against the infeasible scan point below it to
``--resolution``. Feasibility is not always monotone in T_f, which is why the scan
comes first: a bisection over the whole interval could land in the wrong window. A
feasible window narrower than the scan step can be missed (as it can by the GA).

Outer loop: Nelder-Mead on the logarithms of the gains, minimising the sum of squared
relative residuals (T_f / T_paper - 1) of the two orders.

The paper's third number (``--overshoot component|path``): the end effector's tracking
"with an overshoot of 2.56 %". At each order's minimum T_f the motion is simulated once
more with recording and its overshoot measured (:mod:`planner.evaluation.tracking`): ``component``,
the largest excursion of x, y or theta past its goal over its travel; ``path``, the
largest progress past the end of the straight x-y line. The fitted number is the larger
of the two orders' (the paper gives one number for both figures). The cost is then the
sum of squared residuals each divided by its acceptance band: 1 % for either T_f and
0.5 percentage points for the overshoot, so a cost below 1 meets all three. A gain set
whose active constraint is not joint 1's torque (as in the paper's result) costs 10 more.

``--grid`` measures a grid of gain sets (no fit) and writes them with ``--json``;
``--tradeoff FILE...`` reads such logs (of grids and fits) and prints the trade-off
between the three residuals: the largest overshoot of either reading among the gain sets
whose two T_f lie within a band, per band.

``--verify`` then runs the real GA search (``planner.solve``, the paper's GA settings)
for both orders with the fitted gains and reports its T_f next to the scan's.

Examples::

    python scripts/calibrate_gains.py                       # the fit (about 4 min)
    python scripts/calibrate_gains.py --gains 5000 380 500 38 --verify   # check only
    python scripts/calibrate_gains.py --free-theta --overshoot component \
        --start 5000 380 500 38 --t-lo-factor 0.7          # four gains, three targets
    python scripts/calibrate_gains.py --config configs/planar3-paper.toml --free-theta \
        --overshoot component --start 360 43.5 4000 2 --t-lo-factor 0.6 --max-iter 120
        # the fit of configs/planar3-paper.toml, on its (converged, Heun) plant (~4 min)
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import minimize

from planner import build as config
from planner.evaluation.evaluator import Evaluator
from planner.evaluation.problem import PlanningProblem
from planner.evaluation.tracking import measure as measure_tracking
from planner.run import solve
from planner.search.plan import Plan
from planner.spec import config as spec_config

ROOT = Path(__file__).resolve().parent.parent
URDF = ROOT / "urdf" / "planar3.urdf"
PAPER_T = {3: 1.290893, 5: 1.610158}
PAPER_OVERSHOOT = 0.0256  # fraction: "độ quá điều chỉnh 2,56 %"
BAND_T = 0.01  # acceptance band of each T_f residual (relative)
BAND_OVERSHOOT = 0.005  # acceptance band of the overshoot (fraction, 0.5 points)
ACTIVE = "joint1 effort"


def overshoots(problem: PlanningProblem, t_f: float) -> dict[str, float]:
    """Both readings of the overshoot of the motion at ``t_f`` [s] (fractions): the
    largest per-component excursion past the goal, and the progress past the path's end."""
    tr = measure_tracking(problem, problem.rollout(round(t_f, 9), record=True))
    comp = [v for v in tr.overshoot.values() if np.isfinite(v)]
    return {"component": float(max(comp)), "path": float(tr.path_overshoot)}


@dataclass
class Search:
    """Minimum feasible T_f of one problem by scan + bisection.

    Attributes:
        duration: minimum feasible T_f in [s] (inf if none up to ``t_hi``).
        evaluations: simulations run.
        scan: (T_f, feasible) of the scan points, in order.
    """

    duration: float
    evaluations: int
    scan: list[tuple[float, bool]]


def gains_spec(gains: Sequence[float]) -> dict[str, Any]:
    """Dotted keys for (Kp_xy, Kd_xy, Kp_theta, Kd_theta)."""
    kp_xy, kd_xy, kp_th, kd_th = (float(g) for g in gains)
    return {"controller.kp": [kp_xy, kp_xy, kp_th], "controller.kd": [kd_xy, kd_xy, kd_th]}


def build_problem(
    order: int, gains: Sequence[float], extra: Mapping[str, Any] | None = None
) -> Plan:
    """The paper's task on planar3 with the given gains and extra settings (dotted keys)."""
    task = spec_config.load_toml(spec_config.task_file("planar3"))
    spec = spec_config.merge(
        task,
        {"robot.urdf": str(URDF), "task.order": order},
        dict(extra or {}),
        gains_spec(gains),
    )
    return config.build(spec)


def min_feasible_duration(
    problem: PlanningProblem,
    t_lo: float,
    t_hi: float,
    step: float,
    resolution: float,
) -> Search:
    """Scan T_f upwards from ``t_lo`` [s] in ``step`` [s]; bisect the first feasible one
    against the infeasible point below it down to ``resolution`` [s]."""
    scan: list[tuple[float, bool]] = []
    evaluator = Evaluator(problem)
    before = 0

    def feasible(t: float) -> bool:
        return evaluator.evaluate(round(t, 9)).feasible

    prev = None
    for t in np.arange(t_lo, t_hi + 0.5 * step, step):
        ok = feasible(float(t))
        scan.append((float(t), ok))
        if ok:
            if prev is None:
                return Search(float(t), evaluator.simulations - before, scan)
            lo, hi = prev, float(t)
            while hi - lo > resolution:
                mid = 0.5 * (lo + hi)
                if feasible(mid):
                    hi = mid
                else:
                    lo = mid
            return Search(hi, evaluator.simulations - before, scan)
        prev = float(t)
    return Search(float("inf"), evaluator.simulations - before, scan)


class Objective:
    """Sum of squared relative T_f residuals over the orders, with a log of every call."""

    def __init__(self, args: argparse.Namespace, extra: Mapping[str, Any]):
        self.args = args
        self.extra = extra
        self.log: list[dict[str, Any]] = []

    def gains(self, x: np.ndarray) -> list[float]:
        """(Kp_xy, Kd_xy, Kp_theta, Kd_theta) from the fitted log-gains ``x``."""
        g = [float(v) for v in np.exp(x)]
        if self.args.free_theta:
            return g
        if self.args.fix_theta is not None:
            return [g[0], g[1], *self.args.fix_theta]
        return [g[0], g[1], self.args.kappa * g[0], self.args.kappa * g[1]]

    def measure(self, gains: Sequence[float]) -> dict[str, Any]:
        out: dict[str, Any] = {"gains": list(gains), "t_f": {}, "residual": {}, "evaluations": 0}
        for order in self.args.orders:
            problem = build_problem(order, gains, self.extra).problem
            res = min_feasible_duration(
                problem,
                self.args.t_lo,
                self.args.t_hi_factor * PAPER_T[order],
                self.args.scan_step,
                self.args.resolution,
            )
            out["t_f"][order] = res.duration
            out["residual"][order] = res.duration / PAPER_T[order] - 1.0
            out["evaluations"] += res.evaluations
            if np.isfinite(res.duration):
                active = Evaluator(problem).evaluate(round(res.duration, 9)).feasibility.active
                out.setdefault("active", {})[order] = f"{active.joint} {active.quantity}"
                out.setdefault("overshoot", {})[order] = overshoots(problem, res.duration)
        return out

    def cost(self, m: dict[str, Any]) -> float:
        """The fit's cost of a measured gain set (see the module docstring)."""
        r = np.array(list(m["residual"].values()))
        if not np.all(np.isfinite(r)):
            return 1e3
        if self.args.overshoot is None:
            return float(np.sum(np.minimum(r, 1.0) ** 2))
        over = max(o[self.args.overshoot] for o in m["overshoot"].values())
        m["overshoot_fit"] = over
        c = float(np.sum((np.minimum(r, 1.0) / BAND_T) ** 2))
        c += ((over - PAPER_OVERSHOOT) / BAND_OVERSHOOT) ** 2
        if any(a != ACTIVE for a in m["active"].values()):
            c += 10.0
        return c

    def __call__(self, x: np.ndarray) -> float:
        return self.record(self.gains(x))

    def record(self, gains: Sequence[float]) -> float:
        """Measure ``gains``, log and print them; return their cost."""
        m = self.measure(gains)
        cost = self.cost(m)
        m["cost"] = cost
        self.log.append(m)
        shown = " ".join(f"{g:8.2f}" for g in m["gains"])
        tf = " ".join(
            f"{o}: {t:.4f} ({100 * m['residual'][o]:+.2f} %)" for o, t in m["t_f"].items()
        )
        over = " ".join(
            f"{o}: {100 * v['component']:.2f}/{100 * v['path']:.2f} %"
            for o, v in m.get("overshoot", {}).items()
        )
        print(f"[{len(self.log):3d}] gains {shown} | {tf} | overshoot comp/path {over} | "
              f"cost {cost:.3e}", flush=True)
        if self.args.json is not None:  # the log so far, so that a long run can be read
            self.args.json.write_text(json.dumps({"log": self.log}, indent=1, default=str))
        return cost


def grid_gains(spec: Sequence[float]) -> list[list[float]]:
    """Gain sets of ``--grid``: every combination of four lists, Kp_xy [N/m], lag time
    Kd_xy / Kp_xy [s], Kp_theta [N·m/rad] and lag time Kd_theta / Kp_theta [s], which the
    command line separates with 'x' (read as NaN)."""
    parts: list[list[float]] = [[]]
    for v in spec:
        if np.isnan(v):
            parts.append([])
        else:
            parts[-1].append(float(v))
    if len(parts) != 4 or not all(parts):
        raise SystemExit("--grid needs KP_XY... x LAG_XY... x KP_TH... x LAG_TH...")
    return [
        [kp, lag * kp, kp_th, lag_th * kp_th]
        for kp in parts[0] for lag in parts[1] for kp_th in parts[2] for lag_th in parts[3]
    ]


def tradeoff(paths: Sequence[Path]) -> None:
    """Print, per band of the two T_f residuals, the gain set with the largest overshoot
    (per reading) among the logged sets inside it, and the region the logs cover."""
    rows = []
    for path in paths:
        rows += [m for m in json.loads(Path(path).read_text())["log"] if "overshoot" in m
                 and len(m["overshoot"]) == 2]
    g = np.array([m["gains"] for m in rows])
    print(f"{len(rows)} gain sets; Kp_xy {g[:, 0].min():.4g}..{g[:, 0].max():.4g}, "
          f"Kd_xy {g[:, 1].min():.4g}..{g[:, 1].max():.4g}, Kp_theta {g[:, 2].min():.4g}.."
          f"{g[:, 2].max():.4g}, Kd_theta {g[:, 3].min():.4g}..{g[:, 3].max():.4g}")
    for band in (0.005, 0.01, 0.02, 0.05, 0.1, 1.0):
        inside = [m for m in rows if max(abs(r) for r in m["residual"].values()) <= band]
        for reading in ("component", "path"):
            if not inside:
                print(f"|T_f residuals| <= {100 * band:g} %: none")
                break
            best = max(inside, key=lambda m: max(o[reading] for o in m["overshoot"].values()))
            over = max(o[reading] for o in best["overshoot"].values())
            res = ", ".join(f"{100 * r:+.2f} %" for r in best["residual"].values())
            print(f"|T_f residuals| <= {100 * band:g} % ({len(inside)} sets): largest "
                  f"{reading} overshoot {100 * over:.2f} % with gains "
                  f"{' '.join(f'{x:.4g}' for x in best['gains'])} (T_f {res})")


def verify(gains: Sequence[float], extra: Mapping[str, Any]) -> dict[int, dict[str, Any]]:
    """Run the real GA search for both orders with ``gains``."""
    out = {}
    for order in (3, 5):
        plan = build_problem(order, gains, extra)
        t0 = time.perf_counter()
        result = solve(plan)
        a = result.active
        out[order] = {
            "t_f": result.t_f,
            "residual": result.t_f / PAPER_T[order] - 1.0,
            "active": f"{a.joint} {a.quantity}",
            "simulations": result.simulations,
            "wall_s": time.perf_counter() - t0,
        }
        print(
            f"GA order {order}: T_f = {result.t_f:.6f} s "
            f"(paper {PAPER_T[order]:.6f} s, {100 * out[order]['residual']:+.3f} %), "
            f"active {a.joint} {a.quantity}",
            flush=True,
        )
    return out


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    gains4 = ("KP_XY", "KD_XY", "KP_TH", "KD_TH")
    p.add_argument("--start", nargs="+", type=float, default=[4800.0, 360.0],
                   help="initial gains of the fit: KP_XY KD_XY (and KP_TH KD_TH with "
                   "--free-theta)")
    p.add_argument("--gains", nargs=4, type=float, metavar=gains4,
                   help="skip the fit and measure these four gains")
    p.add_argument("--kappa", type=float, default=0.1,
                   help="theta row = kappa x the x/y gains [m^2]")
    p.add_argument("--free-theta", action="store_true", help="fit all four gains")
    p.add_argument("--fix-theta", nargs=2, type=float, metavar=("KP_TH", "KD_TH"),
                   help="keep the theta gains fixed; fit only the x/y pair")
    p.add_argument("--config", type=Path, help="extra settings (TOML, e.g. arrival/settle)")
    p.add_argument("--orders", nargs="+", type=int, default=[3, 5], choices=[3, 5])
    p.add_argument("--t-lo", type=float, default=0.2, help="scan start [s] (GA t_min)")
    p.add_argument("--t-lo-factor", type=float,
                   help="scan start as a multiple of the paper's T_f (instead of --t-lo)")
    p.add_argument("--overshoot", choices=("component", "path"),
                   help="also fit the paper's 2.56 %% overshoot, in this reading")
    p.add_argument("--grid", nargs="+", type=float, metavar="LIST",
                   help="measure a grid instead of fitting: KP_XY values x lag times "
                   "KD_XY/KP_XY [s] x KP_TH values x lag times KD_TH/KP_TH [s]")
    p.add_argument("--tradeoff", nargs="+", type=Path, metavar="JSON",
                   help="print the trade-off of logged gain sets (no simulation)")
    p.add_argument("--t-hi-factor", type=float, default=2.0,
                   help="scan end as a multiple of the paper's T_f")
    p.add_argument("--scan-step", type=float, default=0.02, help="scan step [s]")
    p.add_argument("--resolution", type=float, default=1e-4, help="bisection resolution [s]")
    p.add_argument("--max-iter", type=int, default=60, help="Nelder-Mead iterations")
    p.add_argument("--tol", type=float, default=1e-6, help="stop when the cost is below this")
    p.add_argument("--verify", action="store_true", help="run the GA with the final gains")
    p.add_argument("--json", type=Path, help="write the log and result here")
    return p.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    argv = ["nan" if a == "x" else a for a in argv]
    args = parse_args(argv)
    if args.tradeoff:
        tradeoff(args.tradeoff)
        return 0
    extra: dict[str, Any] = {}
    if args.config is not None:
        extra = {
            k: v
            for k, v in spec_config.load_toml(args.config).items()
            if not k.startswith("controller.k")
        }
    objective = Objective(args, extra)
    t0 = time.perf_counter()
    if args.gains is not None:
        m = objective.measure(args.gains)
        objective.log.append({**m, "cost": objective.cost(m)})
    elif args.grid is not None:
        for gains in grid_gains(args.grid):
            objective.record(gains)
    else:
        n = 4 if args.free_theta else 2
        if len(args.start) != n:
            raise SystemExit(f"--start needs {n} gains")
        x0 = np.log(args.start)
        res = minimize(
            objective,
            x0,
            method="Nelder-Mead",
            options={
                "maxiter": args.max_iter,
                "fatol": args.tol,
                "xatol": 1e-3,
                "initial_simplex": np.vstack([x0] + [x0 + 0.15 * e for e in np.eye(x0.size)]),
            },
        )
        print(f"Nelder-Mead: {res.message}")
    best = min(objective.log, key=lambda m: m["cost"])
    gains = best["gains"]
    print("\nbest gains (Kp_xy, Kd_xy, Kp_theta, Kd_theta):", " ".join(f"{g:.6g}" for g in gains))
    for order, t in best["t_f"].items():
        print(
            f"  order {order}: scan T_f = {t:.6f} s, paper {PAPER_T[order]:.6f} s, "
            f"residual {100 * best['residual'][order]:+.3f} %, active "
            f"{best.get('active', {}).get(order)}, overshoot "
            f"{best.get('overshoot', {}).get(order)}"
        )
    print(f"  cost {best['cost']:.3e}, {len(objective.log)} gain sets, "
          f"{time.perf_counter() - t0:.0f} s")
    report: dict[str, Any] = {"best": best, "log": objective.log, "extra": extra}
    if args.verify:
        report["ga"] = verify(gains, extra)
    if args.json is not None:
        args.json.write_text(json.dumps(report, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
