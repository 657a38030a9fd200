"""Benchmark of the fast simulation paths against a plain per-step reference loop.

Measures, in one run and on one machine:

1. rollouts per second: the planner's Python path (one GA-like generation of 15 motion
   times in lockstep, with early stop), its single-run path and the compiled kernel
   (planner/_kernel, the same generation with early stop, and single runs), against the
   plain loop (planner/oracle.py);
2. wall time of the whole planning (GA with the paper's settings) for planar3 at order 5
   and for the UR5 default task: the `plan` process with the Python backend (1 worker)
   and the compiled one (1 and 2 workers), and the GA with the plain loop as the
   evaluator (serial, every run simulated in full);
3. that the compiled, the Python and the plain paths give the same T_f (within the
   polish resolution, the finest step the search resolves) and the same limit margins;
4. the cost of a Pareto front (``plan --pareto time,energy``, planner/pareto.py) on
   planar3 and the UR5: simulations, wall time, seconds per simulation, front size and
   hypervolume, in this process and on 2 worker processes (the fronts must agree).
5. the timing laws and controllers (issues 12, 13): the median `plan` process wall time
   of the default ``poly`` plan, of ``--timing topp`` and ``--timing topp --controller
   osc``, and of the previous default (semi-implicit Euler, GA without a stall window),
   as ratios to the ``poly`` plan in the same run, for planar3 and the UR5 task, with
   ``plan --help`` as the floor of start-up and imports, and whether repeated runs give
   the same answer bit for bit (``--laws-only`` runs just this part). Each process's
   CPU time is reported beside its wall; ``--baseline DIR`` (another checkout, such as
   a worktree of main) runs that tree's ``plan`` right after this one's in every
   repetition and gives the medians of the per-repetition ratios.

Without a built kernel the compiled columns are left out.

The plain loop is :func:`planner.sim.oracle.plain_rollout`, the tests' oracle. Timings are the
best of
``--repeat`` runs (the machine is shared; the best run is the least disturbed one).

    python scripts/bench.py                 # everything (about five minutes)
    python scripts/bench.py --skip-plain-plan   # no GA run with the plain loop
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from planner import build as config  # noqa: E402
from planner.evaluation.evaluator import Evaluator  # noqa: E402
from planner.model.registry import resolve_robot  # noqa: E402
from planner.run import solve  # noqa: E402
from planner.sim.backends import available_backends  # noqa: E402
from planner.sim.oracle import plain_rollout  # noqa: E402
from planner.sim.simulator import simulate  # noqa: E402
from planner.spec import config as spec_config  # noqa: E402

COMPILED = "compiled" in available_backends()


class PlainEvaluator(Evaluator):
    """The search's evaluator with the plain loop: serial, cached, every run in full."""

    def simulate(self, references, problem=None, record=False, then=None):
        problem = problem or self.problem  # ``then`` unused: the evaluator judges the runs
        self.count(len(references))
        return [plain_rollout(problem, r.duration) for r in references]


def best_of(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def spec_for(robot: str, order: int | None = None) -> dict:
    if robot == "planar3":
        layers = [spec_config.load_toml(spec_config.task_file("planar3")),
                  {"robot.urdf": str(ROOT / "urdf" / "planar3.urdf")}]
    else:
        src = resolve_robot(robot)
        task = spec_config.task_file(robot)
        if task is None:
            raise SystemExit(f"no default task file for {robot}")
        layers = [spec_config.load_toml(task),
                  {"robot.urdf": src.urdf, "robot.package_dirs": src.package_dirs}]
    if order is not None:
        layers.append({"task.order": order})
    return spec_config.merge(*layers)


def generation(problem_spec: dict, n: int = 15, seed: int = 0) -> list[float]:
    """Motion times like a mid-run GA generation: most near the optimum, a few far."""
    plan = config.build(problem_spec)
    s = plan.search
    rng = np.random.default_rng(seed)
    centre = s.t_min + 0.3 * (s.t_max - s.t_min)
    t = np.clip(centre * np.exp(rng.normal(0.0, 0.35, n)), s.t_min, s.t_max)
    return [float(x) for x in t]


def bench_rollouts(robot: str, repeat: int) -> dict:
    spec = spec_for(robot)
    durations = generation(spec)
    plain_problem = config.build(spec).problem

    def plain():
        for d in durations:
            plain_rollout(plain_problem, d)

    def fresh_problem(backend):
        return config.build({**spec, "simulation.backend": backend}).problem

    def generation_on(backend):
        problems = [fresh_problem(backend) for _ in range(repeat)]
        it = iter(problems)
        t = best_of(lambda: Evaluator(next(it)).evaluate_many(durations), repeat)
        return t, problems[0]

    def single_on(backend):
        p = fresh_problem(backend)
        b = p.new_backend()
        return best_of(lambda: [simulate(p.controller, p.reference(d), p.q0, p.settings,
                                         backend=b) for d in durations], repeat)

    steps = sum(plain_problem.settings.n_ticks(d) + 1 for d in durations)
    t_plain = best_of(plain, repeat)
    t_lock, lock_problem = generation_on("python")
    t_single = single_on("python")
    n = len(durations)
    compiled = {}
    if COMPILED:
        t_cc, cc_problem = generation_on("compiled")
        t_cc_single = single_on("compiled")
        pairs = list(zip(Evaluator(lock_problem).evaluate_many(durations),
                         Evaluator(cc_problem).evaluate_many(durations), strict=True))
        same = all(a.feasibility.g.tobytes() == b.feasibility.g.tobytes() for a, b in pairs)
        same_feasible = all(a.feasible == b.feasible for a, b in pairs)
        dg = max(float(np.max(np.abs(a.feasibility.g - b.feasibility.g))) for a, b in pairs)
        compiled = {
            "compiled_rollouts_per_s": n / t_cc,
            "compiled_single_rollouts_per_s": n / t_cc_single,
            "compiled_us_per_tick": 1e6 * t_cc_single / steps,
            "compiled_ratio": t_plain / t_cc,
            "compiled_single_ratio": t_plain / t_cc_single,
            "compiled_over_python": t_lock / t_cc,
            "compiled_same_verdicts_bitwise": same,
            "compiled_same_feasibility": same_feasible,
            "compiled_max_constraint_difference": dg,
        }
    return {
        "robot": robot,
        "rollouts": n,
        "ticks_full": steps,
        "plain_rollouts_per_s": n / t_plain,
        "lockstep_rollouts_per_s": n / t_lock,
        "single_rollouts_per_s": n / t_single,
        "plain_us_per_tick": 1e6 * t_plain / steps,
        "single_us_per_tick": 1e6 * t_single / steps,
        "lockstep_ratio": t_plain / t_lock,
        "single_ratio": t_plain / t_single,
        "early_stopped": sum(e.early_stop
                             for e in Evaluator(lock_problem).evaluate_many(durations)),
        **compiled,
    }


def _child_cpu() -> float:
    """CPU seconds (user + system) of the waited-for child processes so far."""
    import resource

    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run_process(args: list[str], root: Path = ROOT) -> tuple[float, float, str]:
    """Wall and CPU time [s] of one ``python -m planner ARGS`` process importing the
    tree at ``root``, and its stdout."""
    env = {**os.environ, "PYTHONPATH": str(root)}
    cpu0, t0 = _child_cpu(), time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "planner", *args], cwd=root, env=env,
                         capture_output=True, text=True, check=True).stdout
    return time.perf_counter() - t0, _child_cpu() - cpu0, out


def run_plan_cli(args: list[str], root: Path = ROOT) -> tuple[float, float, float, float]:
    """Wall time of the `plan` process, its own reported planning time, T_f, and the
    process's CPU time (all in s)."""
    wall, cpu, out = run_process([*args, "--quiet"], root)
    t_f = float(out.split("T_f = ")[1].split()[0])
    solve_wall = float(out.split(" simulations, ")[1].split()[0])
    return wall, solve_wall, t_f, cpu


def bench_plan(robot: str, order: int | None, repeat: int, plain_plan: bool) -> dict:
    spec = spec_for(robot, order)
    cli = (["--urdf", "urdf/planar3.urdf"] if robot == "planar3" else ["--robot", robot])
    if order is not None:
        cli += ["--order", str(order)]
    res: dict = {"robot": robot, "order": order or config.build(spec).problem.order}
    variants = [("python", 1), ("compiled", 1), ("compiled", 2)]
    if not COMPILED:
        variants = [("python", 1), ("python", 2)]
    for backend, w in variants:
        args = [*cli, "--workers", str(w), "--backend", backend]
        runs = [run_plan_cli(args) for _ in range(repeat)]
        key = f"{backend}_w{w}"
        res[f"cli_wall_{key}"] = min(r[0] for r in runs)
        res[f"solve_wall_{key}"] = min(r[1] for r in runs)
        res[f"t_f_{key}"] = runs[0][2]
    results = {}
    for backend in available_backends():
        plan = config.build({**spec, "simulation.backend": backend})
        results[backend] = solve(plan)
        res[f"t_f_{backend}"] = results[backend].t_f
        res[f"simulations_{backend}"] = results[backend].simulations
        res[f"solve_in_process_{backend}"] = results[backend].wall_time_s
    fast = results["python"]
    if "compiled" in results:
        cc = results["compiled"]
        res["compiled_t_f_bitwise_equal"] = cc.t_f == fast.t_f
        res["compiled_delta_t_f"] = abs(cc.t_f - fast.t_f)
        res["compiled_max_margin_difference"] = float(
            np.max(np.abs(cc.feasibility.g - fast.feasibility.g)))
        res["compiled_same_active"] = (cc.active.joint, cc.active.quantity) == (
            fast.active.joint, fast.active.quantity)
    res["polish_resolution"] = fast.plan.search.polish_resolution
    if plain_plan:
        plan_ref = config.build(spec)
        ev = PlainEvaluator(plan_ref.problem)
        t0 = time.perf_counter()
        ref = solve(plan_ref, evaluator=ev)
        res["plain_solve_wall"] = time.perf_counter() - t0
        res["t_f_plain"] = ref.t_f
        res["simulations_plain"] = ev.simulations
        res["delta_t_f"] = abs(ref.t_f - fast.t_f)
    # Same margins: the plan's chosen T_f simulated by the plain loop.
    problem = fast.plan.problem
    plain_check = problem.check(plain_rollout(problem, fast.t_f))
    res["max_margin_difference"] = float(np.max(np.abs(plain_check.g - fast.feasibility.g)))
    res["same_active"] = plain_check.active.joint == fast.feasibility.active.joint and (
        plain_check.active.quantity == fast.feasibility.active.quantity)
    return res


def bench_front(robot: str, repeat: int, population: int = 24,
                generations: int = 8) -> dict:
    """Wall time of one time-energy front (best of ``repeat``), serial and 2 workers."""
    from planner import run as pareto

    spec = spec_for(robot, 5 if robot == "planar3" else None)
    spec.update({"search.population": population, "search.generations": generations})
    out: dict = {"robot": robot, "population": population, "generations": generations}
    fronts = {}
    for workers in (1, 2):
        best = float("inf")
        for _ in range(repeat):
            plan = config.build(spec)
            t = time.perf_counter()
            fronts[workers] = pareto.front(plan, ("time", "energy"), workers=workers)
            best = min(best, time.perf_counter() - t)
        out[f"wall_{workers}"] = best
    r = fronts[1]
    out.update(simulations=len(r.evaluated), points=len(r.points),
               hypervolume=r.hypervolume, min_t_f=r.points[r.min_time_index].t_f,
               min_time=r.points[r.min_time_index].objectives.time,
               s_per_simulation=out["wall_1"] / len(r.evaluated),
               same_front=bool(np.array_equal(r.values, fronts[2].values)))


LAWS = (
    # the default before the converged integrator and the stall window (issues 12, 13)
    ("euler_full_ga", ["--integrator", "euler", "--stall-generations", "50"]),
    ("poly", []),
    ("topp", ["--timing", "topp"]),
    ("topp_osc", ["--timing", "topp", "--controller", "osc"]),
)


def bench_laws(repeat: int, baseline: Path | None = None,
               robots: tuple[str, ...] = ("planar3", "ur5"),
               laws: tuple[str, ...] | None = None) -> list[dict]:
    """`plan` process wall and CPU time (median of ``repeat``, default workers) of each of
    :data:`LAWS` (or the names in ``laws``), interleaved run by run so that load changes
    hit every variant alike, and of ``plan --help`` (interpreter start-up and imports).
    With ``baseline`` (another checkout, byte-compiled too) every process is also run
    from that tree right after this one's, and the ratios this / baseline are given."""
    out = []
    chosen = [(n, e) for n, e in LAWS if laws is None or n in laws]
    trees = [("", ROOT)] + ([("base_", baseline)] if baseline is not None else [])
    for robot in robots:
        cli = ["--robot", robot]
        runs: dict[str, list] = {t + n: [] for t, _ in trees for n, _ in chosen}
        helps: dict[str, list] = {t: [] for t, _ in trees}
        for _ in range(repeat):
            for tag, root in trees:
                helps[tag].append(run_process(["--help"], root)[:2])
            for name, extra in chosen:
                for tag, root in trees:
                    runs[tag + name].append(run_plan_cli([*cli, *extra], root))
        row: dict = {"robot": robot}
        for tag, _ in trees:
            row[f"{tag}wall_median_help"] = float(np.median([h[0] for h in helps[tag]]))
            row[f"{tag}cpu_median_help"] = float(np.median([h[1] for h in helps[tag]]))
            for name, _ in chosen:
                r = runs[tag + name]
                row[f"{tag}wall_median_{name}"] = float(np.median([x[0] for x in r]))
                row[f"{tag}cpu_median_{name}"] = float(np.median([x[3] for x in r]))
                row[f"{tag}wall_min_{name}"] = min(x[0] for x in r)
                row[f"{tag}t_f_{name}"] = r[0][2]
                row[f"{tag}same_answer_{name}"] = len({x[2] for x in r}) == 1
        for name, _ in chosen:
            if "wall_median_poly" in row:
                row[f"ratio_{name}"] = row[f"wall_median_{name}"] / row["wall_median_poly"]
            if baseline is not None:
                # per repetition (the two processes ran back to back), then the median
                pairs = zip(runs[name], runs["base_" + name], strict=True)
                ratios = [(a[0] / b[0], a[3] / b[3]) for a, b in pairs]
                row[f"wall_vs_base_{name}"] = float(np.median([x[0] for x in ratios]))
                row[f"cpu_vs_base_{name}"] = float(np.median([x[1] for x in ratios]))
        out.append(row)
        print(f"laws {robot} (median of {repeat}; `plan --help` {row['wall_median_help']:.2f} s "
              f"wall, {row['cpu_median_help']:.2f} s CPU):", flush=True)
        for name, extra in chosen:
            line = (f"  {name:14s} {row[f'wall_median_{name}']:6.2f} s wall "
                    f"{row[f'cpu_median_{name}']:6.2f} s CPU  T_f {row[f't_f_{name}']:.6f}  "
                    f"same answer every run: {row[f'same_answer_{name}']}")
            if f"ratio_{name}" in row:
                line += f"  x{row[f'ratio_{name}']:.2f} of poly"
            if baseline is not None:
                line += (f"\n  {'':14s} baseline {row[f'base_wall_median_{name}']:.2f} s wall "
                         f"{row[f'base_cpu_median_{name}']:.2f} s CPU  T_f "
                         f"{row[f'base_t_f_{name}']:.6f}; this / baseline: wall "
                         f"x{row[f'wall_vs_base_{name}']:.3f}, CPU "
                         f"x{row[f'cpu_vs_base_{name}']:.3f}")
            print(f"{line}  ({' '.join(extra)})", flush=True)
    return out


def byte_compile(root: Path = ROOT) -> bool:
    """Byte-compile the planner's modules before timing processes, as ``pip install``
    does for an installed package: under ``PYTHONDONTWRITEBYTECODE`` (set on this
    project's machines) an editable install would otherwise compile every module from
    source at every start. Returns whether every module compiled."""
    import compileall

    return bool(compileall.compile_dir(root / "planner", quiet=1))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--repeat", type=int, default=3, help="runs per timing (best is kept)")
    p.add_argument("--skip-plain-plan", action="store_true",
                   help="do not run the GA with the plain loop (saves about a minute)")
    p.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    p.add_argument("--laws-only", action="store_true",
                   help="only the timing-law / controller comparison (part 5)")
    p.add_argument("--baseline", metavar="DIR", type=Path,
                   help="another checkout (e.g. a worktree of main) whose `plan` runs right "
                   "after this tree's in every repetition of part 5, with ratios")
    p.add_argument("--robots", default="planar3,ur5",
                   help="robots of part 5, comma-separated [default: planar3,ur5]")
    p.add_argument("--laws", help="variants of part 5, comma-separated, of "
                   f"{', '.join(n for n, _ in LAWS)} [default: all]")
    a = p.parse_args()
    if a.baseline is not None and not (a.baseline / "planner" / "__init__.py").is_file():
        p.error(f"--baseline {a.baseline}: not a checkout of this project (no "
                "planner/__init__.py); give the folder holding planner/")
    info = {
        "cpus": os.cpu_count(),
        "load_before": os.getloadavg(),
        "python": platform.python_version(),
        "pinocchio": pin.__version__,
        "numpy": np.__version__,
        "machine": platform.machine(),
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "PYTHONDONTWRITEBYTECODE": os.environ.get("PYTHONDONTWRITEBYTECODE", ""),
        "byte_compiled": byte_compile(),
        "baseline": str(a.baseline) if a.baseline else None,
    }
    if a.baseline is not None:
        byte_compile(a.baseline)
    results = {"machine": info, "rollouts": [], "plans": []}
    laws = tuple(a.laws.split(",")) if a.laws else None
    results["laws"] = bench_laws(a.repeat, a.baseline, tuple(a.robots.split(",")), laws)
    for robot in ([] if a.laws_only else ("planar3", "ur5")):
        r = bench_rollouts(robot, a.repeat)
        results["rollouts"].append(r)
        line = (f"{robot}: plain {r['plain_rollouts_per_s']:.1f} rollouts/s "
                f"({r['plain_us_per_tick']:.1f} us/tick); Python lockstep+early stop "
                f"{r['lockstep_rollouts_per_s']:.1f}/s ({r['lockstep_ratio']:.2f}x), single "
                f"{r['single_rollouts_per_s']:.1f}/s ({r['single_ratio']:.2f}x)")
        if "compiled_ratio" in r:
            line += (f"; compiled +early stop {r['compiled_rollouts_per_s']:.1f}/s "
                     f"({r['compiled_ratio']:.2f}x), single "
                     f"{r['compiled_single_rollouts_per_s']:.1f}/s "
                     f"({r['compiled_single_ratio']:.2f}x, {r['compiled_us_per_tick']:.2f} "
                     f"us/tick); same feasibility as Python: "
                     f"{r['compiled_same_feasibility']} (constraints bit-equal: "
                     f"{r['compiled_same_verdicts_bitwise']}, largest difference "
                     f"{r['compiled_max_constraint_difference']:.1e})")
        print(line + f"; {r['early_stopped']}/{r['rollouts']} stopped early", flush=True)
    for robot, order in ([] if a.laws_only else (("planar3", 5), ("ur5", None))):
        r = bench_plan(robot, order, a.repeat, not a.skip_plain_plan)
        results["plans"].append(r)
        walls = ", ".join(
            f"{k[9:]} {r[k]:.2f} s (search {r['solve_wall_' + k[9:]]:.2f} s)"
            for k in r if k.startswith("cli_wall_"))
        line = f"plan {robot} order {r['order']}: CLI wall {walls}; T_f {r['t_f_python']:.6f} s"
        if "t_f_compiled" in r:
            line += (f"; compiled T_f {r['t_f_compiled']:.6f} s (bit-equal: "
                     f"{r['compiled_t_f_bitwise_equal']}, margins differ by "
                     f"{r['compiled_max_margin_difference']:.1e})")
        if "plain_solve_wall" in r:
            line += (f"; plain loop search {r['plain_solve_wall']:.2f} s, T_f "
                     f"{r['t_f_plain']:.6f} s (|dT_f| = {r['delta_t_f']:.2e} s)")
        line += f"; plain-loop margins differ by {r['max_margin_difference']:.1e}"
        print(line, flush=True)
        t_fs = {r[k] for k in r if k.startswith("t_f_") and k != "t_f_plain"}
        assert max(t_fs) - min(t_fs) <= r["polish_resolution"], "backends/workers disagree"
        if "delta_t_f" in r:
            assert r["delta_t_f"] <= r["polish_resolution"], "fast and plain T_f differ"
        assert r["max_margin_difference"] < 1e-6 and r["same_active"], "margins differ"
        if "compiled_same_active" in r:
            assert r["compiled_same_active"], "compiled path: other active constraint"
            assert r["compiled_max_margin_difference"] < 1e-6, "compiled margins differ"
    results["fronts"] = []
    for robot in ([] if a.laws_only else ("planar3", "ur5")):
        r = bench_front(robot, a.repeat)
        results["fronts"].append(r)
        print(f"front {robot} time,energy (population {r['population']}, {r['generations']} "
              f"generations): {r['simulations']} simulations, {r['wall_1']:.2f} s wall "
              f"({1e3 * r['s_per_simulation']:.1f} ms each), 2 workers {r['wall_2']:.2f} s; "
              f"{r['points']} points, hypervolume {r['hypervolume']:.4g}, min time "
              f"{r['min_time']:.6g} s at T_f {r['min_t_f']:.6f} s; same front on 2 "
              f"workers: {r['same_front']}", flush=True)
        assert r["same_front"], "the front depends on the workers"
    info["load_after"] = os.getloadavg()
    print(f"machine: {info}")
    if a.json:
        from planner.core.io import atomic_write_text

        atomic_write_text(a.json, json.dumps(results, indent=2, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
