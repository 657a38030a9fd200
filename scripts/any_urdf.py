"""The "any URDF" check of docs/robots.md: arms the project has no task file for, planned
the way a new user would, with only a start and a goal configuration (plus what the URDF
lacks or gets wrong).

Every case runs ``python -m planner ... --json FILE --quiet`` in a subprocess from the
checkout (so the checkout's ``planner`` is used), one after the other, and the script
prints a Markdown table: robot, what the user supplied beyond ``--q0``/``--goal-q``,
T_f, active constraint, arrival time, wall and CPU time (user + system, all threads) of
the whole ``plan`` process, and the exit status with any warning. On a machine shared
with other work the wall time grows with the load; the CPU time does not, and it bounds
the wall time the run would take on one idle core. The JSON files and ``any_urdf.md``
go into ``--out DIR``, by default a new temporary folder (never into the checkout).

    python scripts/any_urdf.py                  # every case, about 2 minutes on 2 cores
    python scripts/any_urdf.py --only ur3,scara4 --out /tmp/any
    python scripts/any_urdf.py --commands       # print the commands, run nothing
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import resource
import shlex
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "urdf" / "examples"


@dataclass(frozen=True)
class Case:
    """One robot as a user would plan it.

    Attributes:
        name: row label.
        robot: ``--robot`` name, or None when ``urdf`` is given.
        urdf: URDF path (absolute, or relative to the checkout), or None.
        q0, goal_q: start and goal joint values [rad or m].
        extra: further ``plan`` options (what the user had to supply).
        expect: the exit code the case is meant to show (2: an input error).
        why: one line on what the row shows.
    """

    name: str
    robot: str | None
    urdf: str | None
    q0: Sequence[float]
    goal_q: Sequence[float]
    extra: Sequence[str] = field(default_factory=tuple)
    expect: int = 0
    why: str = ""

    def args(self) -> list[str]:
        """The ``plan`` arguments of the case (without the output options)."""
        src = ["--robot", self.robot] if self.robot else ["--urdf", self.urdf_path()]
        return [*src, "--q0", *map(_num, self.q0), "--goal-q", *map(_num, self.goal_q),
                *self.extra]

    def urdf_path(self) -> str:
        """The URDF path; ``erd:NAME`` is the file of example-robot-data robot NAME."""
        assert self.urdf is not None
        if self.urdf.startswith("erd:"):
            from planner.model.registry import resolve_robot

            return resolve_robot(self.urdf[4:], allow_floating=True).urdf
        path = Path(self.urdf)
        return str(path if path.is_absolute() else ROOT / path)

    def supplied(self) -> str:
        """What the user gave beyond --q0 and --goal-q (the URDF by path or robot name)."""
        words = [f"`--urdf {Path(self.urdf_path()).name}`"] if self.urdf else []
        words += [f"`{w}`" for w in _pairs(self.extra)]
        return ", ".join(words) if words else "—"


def _num(x: float) -> str:
    return f"{x:g}"


def _pairs(args: Sequence[str]) -> list[str]:
    """Options with their values, one string each."""
    out: list[str] = []
    for a in args:
        if a.startswith("--") or not out:
            out.append(a)
        else:
            out[-1] += f" {a}"
    return out


BRAVO_LIMITS = ("--limit", "*.velocity=0.5", "--limit", "*.effort=9")

CASES: tuple[Case, ...] = (
    Case("ur3", "ur3", None, [0, -1.2, 1.5, -1.9, -1.57, 0], [0.6, -1.0, 1.2, -1.6, -1.2, 0.4]),
    Case("asr_twodof", "asr_twodof", None, [0.3, 1.2], [1.2, 0.6],
         why="2-DOF planar: x, y inferred"),
    Case("finger_edu (URDF limits)", "finger_edu", None, [0, 0.5, -1.0], [0.5, 0.9, -1.6],
         why="1000 N·m / 1000 rad/s placeholders: T_f at --t-min, with the warning"),
    Case("finger_edu", "finger_edu", None, [0, 0.5, -1.0], [0.5, 0.9, -1.6],
         ("--limit", "*.effort=0.36", "--limit", "*.velocity=10", "--t-min", "0.02"),
         why="the motors' 0.36 N·m and 10 rad/s"),
    Case("baxter left arm", "baxter", None, [0, 0.5, 0, 1.2, 0, 0, 0],
         [0.5, 0.8, 0, 0.75, 0, 0, 0.5], ("--chain", "left_arm_mount..left_wrist"),
         why="one arm of two, frame at the wrist centre"),
    Case("baxter left gripper", "baxter", None, [0, 0.5, 0, 1.2, 0, 0, 0],
         [0.5, 0.8, 0, 0.75, 0, 0, 0.5], ("--frame", "left_gripper"),
         why="the other 12 joints auto-locked; arrival binds (coupled inertia, warned)"),
    Case("bravo7_no_ee", "bravo7_no_ee", None, [0, 3.3, 1.3, 0, 1.7, 0],
         [0.6, 3.0, 1.3, 0, 2.0, 0.5], BRAVO_LIMITS,
         why="continuous joints 1, 4, 6 have no <limit>"),
    Case("bravo7_gripper", "bravo7_gripper", None, [0, 3.3, 1.3, 0, 1.7, 0],
         [0.6, 3.0, 1.3, 0, 2.0, 0.5], BRAVO_LIMITS,
         why="default frame: the grasping point; fingers auto-locked"),
    Case("double_pendulum_continuous (URDF limits)", "double_pendulum_continuous", None,
         [0.3, 0.5], [1.2, 1.0], expect=2,
         why="every zero limit reported in one run (exit 2)"),
    Case("double_pendulum_continuous", "double_pendulum_continuous", None, [0.3, 0.5],
         [1.2, 1.0], ("--limit", "*.velocity=5", "--limit", "*.effort=1"),
         why="frame on joint 2's axis: y and rx inferred"),
    Case("so100", "so100", None, [0, 1.5, -1.5, 0.5, 0], [0.6, 1.2, -1.0, 0.2, 0.4],
         ("--frame", "gripper"), why="gripper joint auto-locked"),
    Case("so101", "so101", None, [0, -1.0, 1.0, 0.5, 0], [0.6, -0.5, 0.6, 0.8, 0.5],
         ("--frame", "gripper_frame_link", "--limit", "*.velocity=4.7",
          "--limit", "*.effort=2.9"),
         why="the servos' 4.7 rad/s and 2.9 N·m instead of 10 / 10"),
    Case("allegro index finger", "allegro_right_hand", None, [0, 0.3, 0.3, 0.3],
         [0.2, 0.9, 0.8, 0.6], ("--chain", "palm_link..link_3.0_tip"),
         why="one finger of a hand"),
    Case("tiago arm", "tiago", None, [0.2, -1.3, -0.2, 1.9, -1.57, 1.37, 0],
         [0.7, -1.0, -0.5, 1.5, -1.2, 1.0, 0.5], ("--chain", "torso_lift_link..arm_7_link"),
         why="7-DOF arm of a mobile robot"),
    Case("pr2 right arm", None, "erd:pr2", [-0.5, 1.2, -1.0, -1.2, 0, -0.8, 0],
         [-0.1, 1.0, -1.3, -0.8, 0.3, -0.6, 0.5],
         ("--chain", "torso_lift_link..r_wrist_roll_link"),
         why="a free-flyer in the loader table: --urdf, base held fixed"),
    Case("scara4 (hand-written)", None, "urdf/examples/scara4.urdf", [0.3, 1.2, -0.05, 0],
         [1.2, 0.6, -0.15, 1.0], why="prismatic quill, continuous roll: x, y, z, rz inferred"),
    Case("gantry4 (hand-written)", None, "urdf/examples/gantry4.urdf", [0.1, 0.1, -0.05, 0],
         [0.8, 0.5, -0.3, 1.5], why="three prismatic axes, continuous yaw"),
    Case("arm6_gripper (hand-written)", None, "urdf/examples/arm6_gripper.urdf",
         [0, -0.3, 1.2, 0, 0.6708, 0], [0.6, 0, 1.3, 0, 0.2708, 0.5],
         why="continuous base, mimic finger: frame tcp, fingers auto-locked"),
)


@dataclass
class Outcome:
    """What one run gave."""

    case: Case
    code: int
    wall: float
    cpu: float
    data: dict | None
    message: str

    def row(self) -> list[str]:
        c = self.case
        if self.data is None:
            status = f"exit {self.code}: {self.message.split('; give ')[0]}"
            return [c.name, c.supplied(), "—", "—", "—", f"{self.wall:.1f}", f"{self.cpu:.1f}",
                    status]
        r = self.data["result"]
        a = r["active"]
        active = f"{a['joint']} {a['quantity']}"
        if a["joint"] == "end_effector":
            active = a["quantity"]
        arrival = "—" if r.get("arrival_time") is None else f"{r['arrival_time']:.3f}"
        warn = "; ".join(_short_warning(w) for w in r.get("warnings", []))
        status = f"exit {self.code}" + (f"; warning: {warn}" if warn else "")
        return [c.name, c.supplied(), f"{r['t_f']:.4f}", active, arrival,
                f"{self.wall:.1f}", f"{self.cpu:.1f}", status]


def _short_warning(text: str) -> str:
    """The first clause of a JSON warning, its option keywords as ``plan`` flags."""
    first = text.split(":")[0].split(";")[0]
    return re.sub(r"\b(t_min|t_max|settle)\b", lambda m: "--" + m[1].replace("_", "-"), first)


def run_case(case: Case, out: Path) -> Outcome:
    """Run ``plan`` for one case in a subprocess; the JSON goes to ``out``."""
    stem = "".join(ch if ch.isalnum() else "_" for ch in case.name).strip("_")
    json_path = out / f"{stem}.json"
    cmd = [sys.executable, "-m", "planner", *case.args(), "--json", str(json_path), "--quiet"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    data = None
    if proc.returncode == 0 and json_path.is_file():
        data = json.loads(json_path.read_text(encoding="utf-8"))
    lines = (proc.stderr or proc.stdout).strip().splitlines()
    message = lines[-1].removeprefix("plan: ").removeprefix("error: ") if lines else ""
    return Outcome(case, proc.returncode, wall, cpu, data, message)


def table(outcomes: Sequence[Outcome]) -> str:
    """The Markdown table of the outcomes."""
    head = ["robot", "supplied beyond --q0/--goal-q", "T_f [s]", "active constraint",
            "arrival [s]", "wall [s]", "CPU [s]", "status"]
    rows = [head, ["---"] * len(head), *(o.row() for o in outcomes)]
    return "\n".join("| " + " | ".join(cell.replace("|", "/") for cell in r) + " |"
                     for r in rows)


def machine_note() -> str:
    """CPU count, load, Python and the checkout's commit."""
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                                capture_output=True, text=True).stdout.strip()
    except OSError:
        commit = "?"
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "?"
    return (f"{os.cpu_count()} cores, load average {load} at the end, Python "
            f"{platform.python_version()}, commit {commit or '?'}")


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", metavar="DIR", help="folder for the JSON files and "
                        "any_urdf.md [default: a new temporary folder]")
    parser.add_argument("--only", metavar="NAMES", help="comma-separated case names "
                        "(prefixes) to run")
    parser.add_argument("--commands", action="store_true",
                        help="print each case's plan command and run nothing")
    args = parser.parse_args(argv)
    cases = list(CASES)
    if args.only:
        wanted = [w.strip() for w in args.only.split(",") if w.strip()]
        cases = [c for c in cases if any(c.name.startswith(w) for w in wanted)]
        if not cases:
            print(f"any_urdf.py: no case matches {args.only!r}", file=sys.stderr)
            return 2
    if args.commands:
        from planner.model.registry import resolve_robot

        erd = str(Path(resolve_robot("ur5").urdf).parents[2])  # example-robot-data's robots/
        print(f"# ERD={erd}")
        for c in cases:
            print(f"# {c.name}: {c.why}" if c.why else f"# {c.name}")
            line = shlex.join(["plan", *c.args()]).replace(str(ROOT) + "/", "")
            print(line.replace(erd, "$ERD"))
        return 0
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="any_urdf-"))
    out.mkdir(parents=True, exist_ok=True)
    outcomes = []
    for c in cases:
        o = run_case(c, out)
        print(f"{c.name}: exit {o.code}, {o.wall:.1f} s wall, {o.cpu:.1f} s CPU",
              file=sys.stderr)
        outcomes.append(o)
    text = table(outcomes) + "\n\n" + machine_note() + "\n"
    (out / "any_urdf.md").write_text(text, encoding="utf-8")
    print(text)
    print(f"wrote {out}", file=sys.stderr)
    unexpected = [o.case.name for o in outcomes if o.code != o.case.expect]
    if unexpected:
        print(f"unexpected exit codes: {', '.join(unexpected)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
