"""Cost of a work cell (#24): the UR5's default single-line plan without a scene and with
a scene of 10 boxes around it (none on the way), in this process, one worker, compiled
rollouts when built; best of ``--repeat`` runs of each (the machine is shared).

Prints the wall and CPU time of each plan (CPU: every thread of this process, steadier
on a loaded machine), their ratios, the simulations, the clearance
computations per simulation, and that T_f is the same (the boxes are clear of the
motion, so the clearance never binds).

    python scripts/bench_scene.py            # about a minute

``--cell [--baseline CHECKOUT]``: the example cell's command (README, "Work cells") as
child processes, this checkout's and the baseline's (another checkout of the project,
e.g. a worktree of main) alternately, best of ``--repeat`` each: the wall and CPU time
(the child's every thread), their ratio, and whether the T_f of the two are the same bit
for bit.

    python scripts/bench_scene.py --cell --baseline ../main --repeat 3   # about 3 minutes
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import planner
from planner.scene.collision import CollisionModel

BOXES = [
    {"name": f"box{k}", "shape": "box", "size": [0.12, 0.12, 0.12],
     "xyz": [0.75 * math.cos(0.2 + 0.62 * k), 0.75 * math.sin(0.2 + 0.62 * k),
             0.1 + 0.06 * k]}
    for k in range(10)
]


def timed(repeat: int, **kw):
    """(best wall [s], best CPU time of this process, all its threads [s], result)."""
    best, cpu, result = math.inf, math.inf, None
    for _ in range(repeat):
        start, start_cpu = time.perf_counter(), time.process_time()
        result = planner.plan("ur5", workers=1, **kw)
        best = min(best, time.perf_counter() - start)
        cpu = min(cpu, time.process_time() - start_cpu)
    return best, cpu, result


ROOT = Path(__file__).resolve().parent.parent
CELL = ["--robot", "ur5", "--config", "examples/cell/ur5_cell.toml", "--quiet"]


def cell_run(checkout: Path) -> tuple[float, float, float]:
    """(wall [s], CPU of the child [s], T_f [s]) of one ``plan`` of the example cell with
    ``checkout``'s planner (run from that checkout, its examples/cell files)."""
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "cell.json"
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "planner.cli.plan", *CELL, "--json", str(out)],
                       cwd=checkout, env=env, check=True, stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        t_f = json.loads(out.read_text())["result"]["t_f"]
    return wall, cpu, t_f


# Child of cell_clearance: the cell's clearance on four fixed runs, the thread's CPU time
# per run [ms] and the distance computations (the same in two checkouts: same schedule).
CLEARANCE_CHILD = """
import sys, time
from planner.api import build_plan
from planner.scene.collision import SEARCH_TOLERANCE
p = build_plan("ur5", config="examples/cell/ur5_cell.toml").problem
cm = p.collision
runs = [p.rollout(c) for c in [(2.524244, 1.0, 1.0, 1.0, 1.0), (2.4, 1.2, 0.8, 1.0, 1.1),
                               (2.7, 0.9, 1.3, 1.1, 0.9), (2.3388, 1.0, 0.7, 1.0, 1.0)]]
queries = sum(cm.clearance_of(r.q, r.v, p.settings.dt, SEARCH_TOLERANCE).queries for r in runs)
reps = int(sys.argv[1])
start = time.thread_time()
for _ in range(reps):
    for r in runs:
        cm.clearance_of(r.q, r.v, p.settings.dt, SEARCH_TOLERANCE)
print(1e3 * (time.thread_time() - start) / (reps * len(runs)), queries)
"""


def cell_clearance(checkout: Path, reps: int = 10) -> tuple[float, int]:
    """(CPU per clearance check [ms], distance computations of the four runs)."""
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    out = subprocess.run([sys.executable, "-c", CLEARANCE_CHILD, str(reps)], cwd=checkout,
                         env=env, check=True, capture_output=True, text=True).stdout.split()
    return float(out[0]), int(out[1])


def cell_bench(baseline: Path | None, repeat: int) -> None:
    """The ``--cell`` comparison (module docstring)."""
    trees = {"this": ROOT} | ({"baseline": baseline.resolve()} if baseline else {})
    best = {k: [math.inf, math.inf, None] for k in trees}
    check = {k: [math.inf, 0] for k in trees}
    for _ in range(repeat):
        for name, tree in trees.items():  # alternately: both see the same load
            wall, cpu, t_f = cell_run(tree)
            b = best[name]
            b[0], b[1], b[2] = min(b[0], wall), min(b[1], cpu), t_f
            ms, queries = cell_clearance(tree)
            check[name] = [min(check[name][0], ms), queries]
    print(f"example cell: plan {' '.join(CELL)}; best of {repeat}, load average "
          f"{os.getloadavg()[0]:.1f}")
    for name, (wall, cpu, t_f) in best.items():
        print(f"{name:9s}: {wall:6.2f} s wall, {cpu:6.2f} s CPU  T_f {t_f!r} s  ({trees[name]})")
        print(f"{'':9s}  clearance check {check[name][0]:.2f} ms CPU a run, "
              f"{check[name][1]} distance computations on four runs")
    if baseline:
        (w0, c0, t0), (w1, c1, t1) = best["baseline"], best["this"]
        print(f"ratio    : {w1 / w0:.2f}x wall, {c1 / c0:.2f}x CPU of the plan, "
              f"{check['this'][0] / check['baseline'][0]:.2f}x CPU of a clearance check "
              "(this / baseline)")
        print(f"same T_f : {t0 == t1}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--cell", action="store_true", help="time the example cell's plan")
    p.add_argument("--baseline", type=Path, metavar="CHECKOUT",
                   help="with --cell: another checkout to compare with in the same run")
    args = p.parse_args()
    if args.cell:
        cell_bench(args.baseline, args.repeat)
        return
    counter = {"queries": 0, "runs": 0}
    original = CollisionModel.clearance_of

    def counted(self, *args, **kwargs):
        r = original(self, *args, **kwargs)
        counter["queries"] += r.queries
        counter["runs"] += 1
        return r

    CollisionModel.clearance_of = counted
    bare_s, bare_cpu, bare = timed(args.repeat)
    cell_s, cell_cpu, cell = timed(args.repeat, scene=BOXES)
    m = [m for m in cell.feasibility.margins if m.quantity == "clearance"][0]
    pairs = len(cell.plan.problem.collision.pairs)
    ticks = len(cell.rollout.t)
    print(f"UR5 default task, {ticks} ticks per run, backend {bare.backend}")
    print(f"no scene : {bare_s:6.2f} s wall, {bare_cpu:6.2f} s CPU  T_f {bare.t_f:.6f} s  "
          f"{bare.simulations} simulations")
    print(f"10 boxes : {cell_s:6.2f} s wall, {cell_cpu:6.2f} s CPU  T_f {cell.t_f:.6f} s  "
          f"{cell.simulations} simulations, {pairs} pairs")
    print(f"ratio    : {cell_s / bare_s:.2f}x wall, {cell_cpu / bare_cpu:.2f}x CPU "
          "(target <= 2x)")
    runs = counter["runs"] or 1
    print(f"clearance: {counter['runs'] / args.repeat:.0f} runs judged per plan, "
          f"{counter['queries'] / runs:.0f} distance computations per run "
          f"(every tick and pair: {ticks * pairs})")
    print(f"closest  : {m.bodies[0]} / {m.bodies[1]} {1e3 * m.peak:.1f} mm at {m.time:.3f} s")
    print(f"same T_f : {bare.t_f == cell.t_f}")


if __name__ == "__main__":
    main()
