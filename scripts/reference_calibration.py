"""Calibrate the planar3 gains against the paper's three figures under each reading of
what the paper leaves unsaid.

The paper (docs/reference-case.md) reports a cubic T_f of 1.290893 s, a quintic T_f of
1.610158 s and an end-effector overshoot of 2.56 %, but neither its link inertia, nor how
it simulated the controller, nor what its overshoot measures. This script fits the four
gains (Kp, Kd of x and y, shared, and of theta) under every combination of

- **inertia** (``--inertias``): ``rod``, uniform slender rods (urdf/planar3.urdf: centre
  of mass at mid-link, I = m L^2 / 12 about it); ``end``, a point mass at the link's far
  end (I = m L^2 about the joint); ``mid``, a point mass at mid-link (I = m L^2 / 4 about
  the joint). The variants are URDF texts built from urdf/planar3.urdf
  (:func:`variant_urdf`), written to a temporary folder;
- **torque** (``--torques``): ``hold``, the project's loop, the torque computed once per
  1 ms controller tick and held (compiled backend); ``stage``, recomputed at every
  integrator stage, as a continuous-time simulation does (``PythonBackend(torque=
  "stage")``, planner/sim/backends.py; slower, Python);
- **overshoot** (``--readings``): ``component``, the largest excursion of x, y or theta
  past its goal over its travel; ``path``, the progress past the end of the straight x-y
  path over its length (both planner/evaluation/tracking.py); ``iso``, the ISO 9283
  position overshoot (planner/evaluation/settling.py) over the x-y travel. The fitted
  figure is the larger of the two orders' (the paper gives one for both).

The plant is otherwise configs/planar3-paper.toml's (Heun, h = 1 ms, 1 kHz, settle 1 s,
the project's arrival check). For given gains and order the minimum feasible T_f is
found by a scan upwards from ``--t-lo-factor`` times the paper's T_f in ``--scan-step``
(the scan points in one batch: feasibility is not always monotone in T_f) and a
bisection of the first feasible point against the one below it to ``--resolution``.

Per plant: a coarse search, ``--grid`` gain sets drawn log-uniformly (seeded by
``--seed``) from the box Kp_xy 250..25 000 N/m, Kd_xy / Kp_xy 0.02..0.15 s, Kp_theta
500..16 000 N·m/rad, Kd_theta 0.5..40 N·m·s/rad, plus two anchors (the adopted fit
360 / 44, 5000 / 1.7 and the two-T_f fit 9173 / 435, 1284 / 25); then, per overshoot
reading, Nelder-Mead on the log gains from the cheapest set so far, at most ``--refine``
new gain sets. The stage reading, about ten times slower, gets ``--stage-factor`` times
those numbers, and its coarse sets include the held plant's best per reading (the two
readings differ by a few tenths of a percent in T_f). Measurements are shared by the
readings (the overshoot reading changes only the cost). The cost is the sum of squared
residuals over their bands (1 % per T_f, 0.5 points for the overshoot); a set meets all
three when every residual is inside its band.

Writes ``--out``/reference-calibration.json (every measured gain set per plant and the
best per reading) and ``--out``/reference-calibration.md (one table per reading),
atomically. The defaults are small (91 gain sets, about 5 min CPU);
the tables of docs/reference-case.md came from a larger run (the command is there).

Example::

    python scripts/reference_calibration.py --out /tmp/refcal
    python scripts/reference_calibration.py --out /tmp/refcal --grid 12 --refine 30 \\
        --torques hold
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import minimize

from planner import build as config
from planner.core.io import atomic_write_text
from planner.evaluation.evaluator import Evaluator
from planner.evaluation.problem import PlanningProblem
from planner.evaluation.settling import settling
from planner.evaluation.tracking import measure as measure_tracking
from planner.sim.backends import PythonBackend
from planner.spec import config as spec_config

ROOT = Path(__file__).resolve().parent.parent
URDF = ROOT / "urdf" / "planar3.urdf"
PAPER_CONFIG = ROOT / "configs" / "planar3-paper.toml"
PAPER_T = {3: 1.290893, 5: 1.610158}  # [s]
PAPER_OVERSHOOT = 0.0256  # fraction
BAND_T = 0.01  # relative
BAND_OVERSHOOT = 0.005  # fraction (0.5 points)
INERTIAS = ("rod", "end", "mid")
TORQUES = ("hold", "stage")
READINGS = ("component", "path", "iso")
ANCHORS = ([360.0, 44.0, 5000.0, 1.7], [9173.0, 435.0, 1284.0, 25.0])
BOX = {"kp_xy": (250.0, 25000.0), "lag_xy": (0.02, 0.15), "kp_th": (500.0, 16000.0),
       "kd_th": (0.5, 40.0)}
LINKS = ("link1", "link2", "link3")
SCAN_BATCH = 8  # scan points simulated together


def variant_urdf(kind: str, source: Path = URDF) -> str:
    """The planar3 URDF text with the links' inertia of ``kind``.

    ``rod``: the file as it is (uniform rods, centre of mass at L / 2, I = m L^2 / 12
    about it). ``end`` / ``mid``: each link's mass concentrated at its far end (L) or at
    mid-link (L / 2), no rotational inertia about the centre of mass. L is twice the
    rod's centre-of-mass offset (1.0, 0.8, 0.6 m); the masses are unchanged.
    """
    text = source.read_text()
    if kind == "rod":
        return text
    if kind not in INERTIAS:
        raise ValueError(f"inertia {kind!r}: choose one of {', '.join(INERTIAS)}")
    root = ET.fromstring(text)
    for link in root.iter("link"):
        if link.get("name") not in LINKS:
            continue
        inertial = link.find("inertial")
        origin = inertial.find("origin")
        length = 2.0 * float(origin.get("xyz").split()[0])
        at = length if kind == "end" else 0.5 * length
        origin.set("xyz", f"{at:.12g} 0 0")
        for key in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz"):
            inertial.find("inertia").set(key, "0")
    return ET.tostring(root, encoding="unicode")


def plant_problems(inertia: str, torque: str, folder: Path) -> dict[int, PlanningProblem]:
    """Builder of the cubic and quintic problems on one plant: ``make(gains)``."""
    path = folder / f"planar3-{inertia}.urdf"
    if not path.exists():
        path.write_text(variant_urdf(inertia))
    paper = {k: v for k, v in spec_config.load_toml(PAPER_CONFIG).items()
             if not k.startswith("controller.k")}
    task = spec_config.load_toml(spec_config.task_file("planar3"))

    def make(gains: Sequence[float]) -> dict[int, PlanningProblem]:
        kp_xy, kd_xy, kp_th, kd_th = (float(g) for g in gains)
        out = {}
        for order in (3, 5):
            spec = spec_config.merge(task, {"robot.urdf": str(path), "task.order": order},
                                     paper, {"controller.kp": [kp_xy, kp_xy, kp_th],
                                             "controller.kd": [kd_xy, kd_xy, kd_th]})
            problem = config.build(spec).problem
            if torque == "stage":
                problem = dataclasses.replace(problem, backend=PythonBackend("stage"))
            out[order] = problem
        return out

    return make


def min_feasible(problem: PlanningProblem, t_lo: float, t_hi: float, step: float,
                 resolution: float) -> float:
    """Smallest feasible T_f [s] by a scan upwards (in batches, up to the first batch with a
    feasible point) and a bisection (inf: none up to t_hi)."""
    evaluator = Evaluator(problem)
    scan = [round(float(t), 9) for t in np.arange(t_lo, t_hi + 0.5 * step, step)]
    ok: list[bool] = []
    while len(ok) < len(scan) and not any(ok):  # batches of SCAN_BATCH points
        batch = scan[len(ok): len(ok) + SCAN_BATCH]
        ok += [e.feasible for e in evaluator.evaluate_many(batch)]
    if not any(ok):
        return float("inf")
    i = ok.index(True)
    if i == 0:
        return scan[0]
    lo, hi = scan[i - 1], scan[i]
    while hi - lo > resolution:
        mid = round(0.5 * (lo + hi), 9)
        if evaluator.evaluate(mid).feasible:
            hi = mid
        else:
            lo = mid
    return hi


def overshoots(problem: PlanningProblem, t_f: float) -> dict[str, float]:
    """The three overshoot readings (fractions) of the motion at ``t_f`` [s]."""
    rollout = problem.rollout(t_f, record=True)
    tr = measure_tracking(problem, rollout)
    comp = [v for v in tr.overshoot.values() if np.isfinite(v)]
    rows = problem.task.indices
    pm = rows[rows < 3]
    travel = float(np.linalg.norm(problem.goal.translation[pm] - problem.start.translation[pm]))
    iso = settling(problem, rollout).position.overshoot
    return {"component": float(max(comp)), "path": float(tr.path_overshoot),
            "iso": float(iso) / travel if np.isfinite(iso) else float("nan")}


def cost(m: dict[str, Any], reading: str) -> float:
    """Sum of the squared residuals over their bands (below 1: within every band if
    each term is; see :func:`meets`)."""
    r = [m["residual"][o] for o in (3, 5)]
    if not all(np.isfinite(r)):
        return 1e3
    over = m["overshoot"][reading]
    if not np.isfinite(over):
        return 1e3
    return float(sum((x / BAND_T) ** 2 for x in r)
                 + ((over - PAPER_OVERSHOOT) / BAND_OVERSHOOT) ** 2)


def meets(m: dict[str, Any], reading: str) -> bool:
    """Both T_f within 1 % of the paper's and the overshoot within 0.5 points."""
    r = [m["residual"][o] for o in (3, 5)]
    over = m["overshoot"].get(reading, float("nan"))
    return (all(np.isfinite(r)) and max(abs(x) for x in r) <= BAND_T
            and abs(over - PAPER_OVERSHOOT) <= BAND_OVERSHOOT)


class Plant:
    """One plant (inertia, torque reading): measures gain sets, with a cache."""

    def __init__(self, inertia: str, torque: str, folder: Path, args: argparse.Namespace):
        self.inertia, self.torque, self.args = inertia, torque, args
        self.make = plant_problems(inertia, torque, folder)
        self.log: list[dict[str, Any]] = []
        self._seen: dict[tuple[float, ...], dict[str, Any]] = {}

    def measure(self, gains: Sequence[float]) -> dict[str, Any]:
        key = tuple(round(float(g), 6) for g in gains)
        if key in self._seen:
            return self._seen[key]
        a = self.args
        t0 = time.process_time()
        problems = self.make(key)
        m: dict[str, Any] = {"gains": list(key), "t_f": {}, "residual": {}, "overshoot": {}}
        per_order = {}
        for order, problem in problems.items():
            t_f = min_feasible(problem, a.t_lo_factor * PAPER_T[order],
                               a.t_hi_factor * PAPER_T[order], a.scan_step, a.resolution)
            m["t_f"][order] = t_f
            m["residual"][order] = t_f / PAPER_T[order] - 1.0
            if np.isfinite(t_f):
                per_order[order] = overshoots(problem, t_f)
                act = Evaluator(problem).evaluate(t_f).feasibility.active
                m.setdefault("active", {})[order] = f"{act.joint} {act.quantity}"
        for reading in READINGS:
            vals = [o[reading] for o in per_order.values()]
            m["overshoot"][reading] = max(vals) if len(vals) == 2 else float("nan")
        m["per_order"] = per_order
        m["cpu_s"] = time.process_time() - t0
        self._seen[key] = m
        self.log.append(m)
        tf = " ".join(f"{o}: {m['t_f'][o]:.4f} ({100 * m['residual'][o]:+.2f} %)"
                      for o in (3, 5))
        ov = " ".join(f"{r} {100 * m['overshoot'][r]:.2f} %" for r in READINGS)
        print(f"  [{self.inertia}/{self.torque} {len(self.log):3d}] "
              f"{' '.join(f'{g:.4g}' for g in key)} | {tf} | {ov} | {m['cpu_s']:.1f} s CPU",
              flush=True)
        return m

    def best(self, reading: str) -> dict[str, Any]:
        return min(self.log, key=lambda m: cost(m, reading))


def coarse(rng: np.random.Generator, n: int) -> list[list[float]]:
    """The anchors and ``n`` gain sets drawn log-uniformly from :data:`BOX`."""
    sets = [list(a) for a in ANCHORS]
    lo = np.log([BOX[k][0] for k in BOX])
    hi = np.log([BOX[k][1] for k in BOX])
    for x in np.exp(rng.uniform(lo, hi, size=(n, 4))):
        kp, lag, kp_th, kd_th = x
        sets.append([kp, lag * kp, kp_th, kd_th])
    return sets


def refine(plant: Plant, reading: str, budget: int) -> None:
    """Nelder-Mead on the log gains from the cheapest set for ``reading``, at most
    ``budget`` new gain sets."""
    if budget <= 0:
        return
    start = len(plant.log)
    x0 = np.log(plant.best(reading)["gains"])

    def f(x):
        if len(plant.log) - start >= budget:
            raise StopIteration
        return cost(plant.measure(np.exp(x)), reading)

    simplex = np.vstack([x0] + [x0 + 0.15 * e for e in np.eye(4)])
    with contextlib.suppress(StopIteration):  # the budget is spent
        minimize(f, x0, method="Nelder-Mead",
                 options={"initial_simplex": simplex, "xatol": 1e-3, "fatol": 1e-4})


def _pct(x: float) -> str:
    return "—" if not np.isfinite(x) else f"{100 * x:.2f} %"


def markdown(results: list[dict[str, Any]]) -> str:
    """One table per overshoot reading: the best set per plant and its three figures."""
    lines = ["# Reference case: calibration per reading", "",
             f"Paper: cubic T_f {PAPER_T[3]} s, quintic {PAPER_T[5]} s, overshoot 2.56 %. "
             "Meets: both T_f within 1 % and the overshoot within 0.5 points.", ""]
    for reading in READINGS:
        lines += [f"## Overshoot reading: {reading}", "",
                  "| inertia | torque | Kp_xy | Kd_xy | Kp_θ | Kd_θ | cubic T_f | quintic T_f "
                  "| overshoot | meets | sets |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in results:
            b = r["best"][reading]
            g = b["gains"]
            tf = [f"{b['t_f'][o]:.4f} s ({100 * b['residual'][o]:+.2f} %)"
                  if np.isfinite(b["t_f"][o]) else "none" for o in (3, 5)]
            lines.append(
                f"| {r['inertia']} | {r['torque']} | {g[0]:.4g} | {g[1]:.4g} | {g[2]:.4g} | "
                f"{g[3]:.4g} | {tf[0]} | {tf[1]} | {_pct(b['overshoot'][reading])} | "
                f"{'yes' if meets(b, reading) else 'no'} | {len(r['log'])} |")
        lines.append("")
    return "\n".join(lines)


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, help="folder for the JSON and the Markdown table "
                   "(default: a new temporary folder)")
    p.add_argument("--inertias", nargs="+", choices=INERTIAS, default=list(INERTIAS))
    p.add_argument("--torques", nargs="+", choices=TORQUES, default=list(TORQUES))
    p.add_argument("--readings", nargs="+", choices=READINGS, default=list(READINGS),
                   help="overshoot readings refined (all three are always measured)")
    p.add_argument("--grid", type=int, default=3,
                   help="random gain sets of the coarse search per plant (besides the two "
                   "anchors)")
    p.add_argument("--refine", type=int, default=6,
                   help="new gain sets of the local refinement per plant and reading")
    p.add_argument("--stage-factor", type=float, default=0.2,
                   help="--grid and --refine times this for the (slower) stage reading")
    p.add_argument("--seed", type=int, default=1, help="seed of the coarse search")
    p.add_argument("--t-lo-factor", type=float, default=0.6,
                   help="scan start as a multiple of the paper's T_f")
    p.add_argument("--t-hi-factor", type=float, default=1.6,
                   help="scan end as a multiple of the paper's T_f")
    p.add_argument("--scan-step", type=float, default=0.02, help="scan step [s]")
    p.add_argument("--resolution", type=float, default=2e-4, help="bisection resolution [s]")
    return p.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    out = args.out or Path(tempfile.mkdtemp(prefix="reference-calibration-"))
    out.mkdir(parents=True, exist_ok=True)
    results = []
    t0 = time.process_time()
    with tempfile.TemporaryDirectory() as tmp:
        for inertia in args.inertias:
            for torque in args.torques:
                scale = args.stage_factor if torque == "stage" else 1.0
                plant = Plant(inertia, torque, Path(tmp), args)
                print(f"plant: inertia {inertia}, torque {torque}", flush=True)
                rng = np.random.default_rng(args.seed)
                sets = coarse(rng, int(round(scale * args.grid)))
                held = [r for r in results if r["inertia"] == inertia and r["torque"] == "hold"]
                if torque == "stage" and held:  # warm start: the held plant's best sets
                    sets += [held[0]["best"][r]["gains"] for r in args.readings]
                for gains in sets:
                    plant.measure(gains)
                for reading in args.readings:
                    refine(plant, reading, int(round(scale * args.refine)))
                results.append({
                    "inertia": inertia, "torque": torque, "log": plant.log,
                    "best": {r: plant.best(r) for r in READINGS},
                    "meets": {r: [m["gains"] for m in plant.log if meets(m, r)]
                              for r in READINGS},
                })
                table = write(out, args, results, time.process_time() - t0)  # per plant
    print(table)
    print(f"written to {out} ({time.process_time() - t0:.0f} s CPU)")
    return 0


def write(out: Path, args: argparse.Namespace, results: list[dict[str, Any]],
          cpu: float) -> str:
    """Write the JSON and the Markdown table of the plants so far (atomically)."""
    report = {"paper": {"t_f": PAPER_T, "overshoot": PAPER_OVERSHOOT},
              "bands": {"t_f": BAND_T, "overshoot": BAND_OVERSHOOT},
              "settings": {k: (str(v) if isinstance(v, Path) else v)
                           for k, v in vars(args).items()},
              "cpu_s": cpu, "plants": results}
    atomic_write_text(out / "reference-calibration.json",
                      json.dumps(report, indent=1, default=float))
    table = markdown(results)
    atomic_write_text(out / "reference-calibration.md", table + "\n")
    return table


if __name__ == "__main__":
    sys.exit(main())
