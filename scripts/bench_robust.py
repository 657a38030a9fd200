"""Benchmark of the robust search (issue 25 item 4): its cost against the number of samples
N on each backend, and the robust plan's `plan` process as a whole.

1. Scaling (``--ns``, default 8, 32, 128, 256): the planar3 robust plan of
   docs/robustness.md (quintic, payload 0..0.5 kg, 10 % mass error, seed 1): its nominal
   T_f found once, then :func:`planner.search.robust.robust_search` over the N samples (+ 4
   corners) on the Python lockstep loop and on the compiled kernel's threads, in this
   process. Per row: sample simulations, robust T_f of each backend (they must agree),
   wall and CPU seconds (CPU: every thread of this process), CPU per simulation and the
   Python / compiled CPU ratio measured in the same run.
2. The process (``--cli-repeat``, default 3; 0 skips it): ``plan --robot planar3 --payload
   0..0.5 --mass-error 0.1 --samples 32`` run that many times in child processes with the
   tree of ``--tree`` (default this checkout) on its PYTHONPATH, the median wall and CPU
   (user + system of the child) reported, with ``plan --help`` as the floor of start-up
   and imports.

    python scripts/bench_robust.py                       # both parts (a few minutes)
    python scripts/bench_robust.py --ns 8,32 --cli-repeat 0
    python scripts/bench_robust.py --ns '' --tree /path/to/other/checkout

Walls on a shared machine are noisy; compare the CPU columns and the ratios.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

CLI_ARGS = ["--robot", "planar3", "--payload", "0..0.5", "--mass-error", "0.1",
            "--samples", "32", "--quiet"]


def scaling(ns: list[int], backends: list[str], python_up_to: int) -> list[dict]:
    """Part 1: robust_search per N and backend, in this process."""
    from planner.api import build_plan
    from planner.run import solve, uncertainty_of
    from planner.search.robust import robust_search, sample_runner
    from planner.sim.backends import CompiledBackend, PythonBackend

    base = dict(order=5, payload="0..0.5", mass_error=0.1, seed=1)
    nominal = solve(build_plan("planar3", samples=8, **base))
    rows = []
    for n in ns:
        plan = build_plan("planar3", samples=n, **base)
        p = plan.problem
        _, samples = uncertainty_of(plan)
        shape = tuple(nominal.search.best_shape)
        row = {"N": n, "samples": len(samples)}
        for name in backends:
            if name == "python" and n > python_up_to:
                continue
            backend = PythonBackend() if name == "python" else CompiledBackend()
            runner = sample_runner(p, samples, shape, backend=backend)
            wall, cpu = time.perf_counter(), time.process_time()
            out = robust_search(p, samples, nominal.t_f, plan.search.polish_resolution or 1e-4,
                                plan.search.t_max, runner=runner, shape=shape)
            wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
            row[name] = {"t_f": out.t_f, "simulations": out.simulations, "wall_s": wall,
                         "cpu_s": cpu, "cpu_per_sim_ms": 1e3 * cpu / out.simulations}
            print(f"  N {n:4d} {name:9s} T_f {out.t_f:.9f} s  {out.simulations:4d} sims  "
                  f"wall {wall:7.2f} s  CPU {cpu:7.2f} s", file=sys.stderr)
        rows.append(row)
    return rows


def child_times(args: list[str], tree: Path) -> tuple[float, float]:
    """Wall and CPU (user + system) seconds of one child process."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", "from planner.cli.plan import main; "
                    "raise SystemExit(main())", *args], cwd="/tmp", env=env, check=True,
                   stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def process(tree: Path, repeat: int) -> dict:
    """Part 2: the robust plan's process, median of ``repeat`` runs, and the start-up."""
    runs = [child_times(CLI_ARGS, tree) for _ in range(repeat)]
    floor = child_times(["--help"], tree)
    return {"tree": str(tree), "runs": runs,
            "median_wall_s": statistics.median(w for w, _ in runs),
            "median_cpu_s": statistics.median(c for _, c in runs),
            "help_wall_s": floor[0], "help_cpu_s": floor[1]}


def table(rows: list[dict]) -> str:
    lines = ["| N (+ corners) | sims | python T_f [s] | compiled T_f [s] | python CPU [s] | "
             "compiled CPU [s] | compiled wall [s] | compiled CPU / sim [ms] | "
             "python / compiled CPU |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        py, cc = r.get("python"), r.get("compiled")
        sims = (cc or py)["simulations"]

        def cell(x, key, fmt):
            return format(x[key], fmt) if x else "–"

        ratio = f"{py['cpu_s'] / cc['cpu_s']:.1f}" if py and cc else "–"
        lines.append(f"| {r['N']} (+{r['samples'] - r['N']}) | {sims} | "
                     f"{cell(py, 't_f', '.6f')} | {cell(cc, 't_f', '.6f')} | "
                     f"{cell(py, 'cpu_s', '.2f')} | {cell(cc, 'cpu_s', '.2f')} | "
                     f"{cell(cc, 'wall_s', '.2f')} | {cell(cc, 'cpu_per_sim_ms', '.2f')} | "
                     f"{ratio} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ns", default="8,32,128,256",
                        help="sample counts N of the scaling table, comma-separated ('' skips it)")
    parser.add_argument("--backends", default="python,compiled",
                        help="backends of the scaling table (python, compiled)")
    parser.add_argument("--python-up-to", type=int, default=256,
                        help="largest N run on the Python backend (it is the slow one)")
    parser.add_argument("--cli-repeat", type=int, default=3,
                        help="runs of the 32-sample plan process (0: skip)")
    parser.add_argument("--tree", type=Path, default=ROOT,
                        help="checkout whose planner the plan process imports")
    parser.add_argument("--json", type=Path, help="also write the numbers to this file")
    args = parser.parse_args(argv)
    ns = [int(x) for x in args.ns.split(",") if x.strip()]
    out: dict = {}
    if ns:
        out["scaling"] = scaling(ns, [b for b in args.backends.split(",") if b],
                                 args.python_up_to)
        print(table(out["scaling"]))
    if args.cli_repeat > 0:
        out["process"] = proc = process(args.tree.resolve(), args.cli_repeat)
        print(f"plan {' '.join(CLI_ARGS)} ({proc['tree']}): median of {args.cli_repeat}: "
              f"wall {proc['median_wall_s']:.2f} s, CPU {proc['median_cpu_s']:.2f} s "
              f"(runs: {', '.join(f'{w:.2f}/{c:.2f}' for w, c in proc['runs'])}); "
              f"plan --help: wall {proc['help_wall_s']:.2f} s, CPU {proc['help_cpu_s']:.2f} s")
    if args.json:
        from planner.core.io import atomic_write_text

        atomic_write_text(args.json, json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
