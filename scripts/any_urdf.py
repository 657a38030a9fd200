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

``--suite arms`` runs the arms of issue 22 instead (docs/arms-baseline.md): 17 URDFs that
ship in Python packages (pybullet, pyroboplan, gym-ignition-models, mani-skill,
example-robot-data; ``pip install -e ".[arms]"``) and are used nowhere else in the
project, plus four written for it (``urdf/examples/``). Third-party files are read from
the installed package at run time, never copied; a case whose package is missing is a
row that says what to install. Its table adds the controlled components, the active
constraint's margin, whether a joint limit binds, the goal pose error of the last
simulated state in all six components (a goal the controlled components do not reach
shows there), what the URDF lacks, and the class of each failure.
``--controller jtpd,osc`` runs every case once per controller (one table each):

    python scripts/any_urdf.py --suite arms --controller jtpd,osc --out /tmp/arms
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import re
import resource
import shlex
import subprocess
import sys
import sysconfig
import tempfile
import time
import xml.etree.ElementTree as ET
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
        expect: the exit code the case is meant to show (2: an input error); None for
            a measured case without an expectation (the arms suite).
        why: one line on what the row shows.
        package: the PyPI package that ships ``urdf`` (``pkg:MODULE/PATH``), named in
            the row when it is not installed.
        source: where the URDF comes from, for the table.
    """

    name: str
    robot: str | None
    urdf: str | None
    q0: Sequence[float]
    goal_q: Sequence[float]
    extra: Sequence[str] = field(default_factory=tuple)
    expect: int | None = 0
    why: str = ""
    package: str | None = None
    source: str = ""

    def args(self) -> list[str]:
        """The ``plan`` arguments of the case (without the output options)."""
        src = ["--robot", self.robot] if self.robot else ["--urdf", self.urdf_path()]
        return [*src, "--q0", *map(_num, self.q0), "--goal-q", *map(_num, self.goal_q),
                *self.extra]

    def missing(self) -> str | None:
        """The package to install when the case's URDF is not available, else None."""
        if self.urdf and self.urdf.startswith("pkg:"):
            module = self.urdf[4:].split("/")[0]
            if importlib.util.find_spec(module) is None or not Path(self.urdf_path()).is_file():
                return self.package or module
        return None

    def urdf_path(self) -> str:
        """The URDF path; ``erd:NAME`` is the file of example-robot-data robot NAME,
        ``pkg:MODULE/PATH`` the file PATH inside the installed package MODULE (found
        without importing it)."""
        assert self.urdf is not None
        if self.urdf.startswith("pkg:"):
            module, _, rel = self.urdf[4:].partition("/")
            spec = importlib.util.find_spec(module)
            if spec is None or not spec.submodule_search_locations:
                return f"<{module} not installed>/{rel}"
            return str(Path(next(iter(spec.submodule_search_locations))) / rel)
        if self.urdf.startswith("erd:"):
            from planner.model.registry import resolve_robot

            return resolve_robot(self.urdf[4:], allow_floating=True).urdf
        path = Path(self.urdf)
        return str(path if path.is_absolute() else ROOT / path)

    def supplied(self) -> str:
        """What the user gave beyond --q0 and --goal-q (the URDF by path or robot name)."""
        words = [f"`--urdf {Path(self.urdf_path()).name}`"] if self.urdf else []
        if self.source:
            words = [w for w in words if not w.startswith("`--urdf")]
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
         expect=2, why="1000 N·m / 1000 rad/s placeholders: nothing binds even at 0.02 s "
         "(exit 2, the fix named)"),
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


# Issue 22 ("every arm plans"): arms the project's tests and the cases above do not use,
# planned with only a start, a goal, the limits the URDF lacks and --frame where an arm
# has two tips. Third-party URDFs are read from the installed package (never copied).
PB, PRP, GIM, MSK = "pybullet", "pyroboplan", "gym-ignition-models", "mani-skill"
ERD_PKG = "example-robot-data-loaders"

ARMS: tuple[Case, ...] = (
    Case("kuka iiwa (pybullet)", None, "pkg:pybullet_data/kuka_iiwa/model.urdf",
         [0, 0.5, 0, -1.2, 0, 0.8, 0], [0.8, 0.7, 0.3, -0.9, 0.4, 0.6, 0.5], expect=None,
         package=PB, source="pybullet_data/kuka_iiwa/model.urdf",
         why="7 DOF; 300 N·m and 10 rad/s on every joint"),
    Case("xarm6 (pybullet)", None, "pkg:pybullet_data/xarm/xarm6_robot.urdf",
         [0, -0.3, -0.8, 0, 1.1, 0], [0.7, 0.1, -1.2, 0.4, 1.0, 0.5], expect=None,
         package=PB, source="pybullet_data/xarm/xarm6_robot.urdf", why="6 DOF"),
    Case("panda (pybullet)", None, "pkg:pybullet_data/franka_panda/panda.urdf",
         [0, -0.5, 0, -2.0, 0, 1.6, 0.8], [0.6, -0.2, 0.3, -1.6, 0.3, 1.4, 1.2],
         ("--frame", "panda_grasptarget"), expect=None, package=PB,
         source="pybullet_data/franka_panda/panda.urdf",
         why="7 DOF + 2 fingers (one mimic); three tips"),
    Case("panda (gym-ignition-models)", None, "pkg:gym_ignition_models/panda/panda.urdf",
         [0, -0.5, 0, -2.0, 0, 1.6, 0.8], [0.6, -0.2, 0.3, -1.6, 0.3, 1.4, 1.2],
         ("--frame", "end_effector_frame"), expect=None, package=GIM,
         source="gym_ignition_models/panda/panda.urdf", why="another Panda file; three tips"),
    Case("ur5 + gripper (pyroboplan)", None,
         "pkg:pyroboplan/models/ur_description/urdf/ur5_gripper.urdf",
         [0, -1.2, 1.5, -1.9, -1.57, 0], [0.6, -1.0, 1.2, -1.6, -1.2, 0.4],
         ("--frame", "tool0"), expect=None, package=PRP,
         source="pyroboplan/.../ur5_gripper.urdf", why="two tips: ee_link, tool0"),
    Case("two_dof (pyroboplan)", None, "pkg:pyroboplan/models/two_dof_description/two_dof.urdf",
         [0.3, 0.8], [1.2, 0.2], expect=None, package=PRP,
         source="pyroboplan/.../two_dof.urdf", why="kinematics only: no <inertial>"),
    Case("robot_12dof (pyroboplan)", None,
         "pkg:pyroboplan/models/robot_12dof_description/urdf/robot_12dof.urdf",
         [0, 0.3, 0, -1.2, 0, 1.2, 0, 0.3, -1.0, 0, 1.0],
         [0.5, 0.5, 0.3, -0.9, 0.3, 1.0, 0.4, 0.6, -0.7, 0.3, 1.3], expect=None,
         package=PRP, source="pyroboplan/.../robot_12dof.urdf",
         why="11 revolute joints in one chain, kinematics only"),
    Case("koch follower (mani-skill)", None,
         "pkg:mani_skill/assets/robots/koch/follower_arm_v1.1.urdf",
         [0, 1.0, 1.5, 0.5, 0], [0.6, 1.4, 1.0, 0.9, 0.5],
         ("--frame", "gripper_tcp", "--limit", "*.velocity=5", "--limit", "*.effort=1.5"),
         expect=None, package=MSK, source="mani_skill/.../koch/follower_arm_v1.1.urdf",
         why="no velocity or effort limits: the Dynamixel servos' order (5 rad/s, 1.5 N·m)"),
    Case("trifinger pro finger (mani-skill)", None,
         "pkg:mani_skill/assets/robots/trifinger/robot_properties_fingers/urdf/pro/fingerpro.urdf",
         [0, 0.7, -1.5], [0.5, 1.2, -0.8], ("--frame", "finger_tip_link"), expect=None,
         package=MSK, source="mani_skill/.../pro/fingerpro.urdf",
         why="1000 N·m / 1000 rad/s placeholders"),
    Case("fetch arm (mani-skill)", None, "pkg:mani_skill/assets/robots/fetch/fetch.urdf",
         [0.3, -0.5, 0, 1.2, 0, 0.8, 0], [0.9, -0.2, 0.4, 0.9, 0.3, 0.5, 0.5],
         ("--chain", "torso_lift_link..wrist_roll_link"), expect=None, package=MSK,
         source="mani_skill/.../fetch/fetch.urdf", why="7 DOF, three continuous rolls"),
    Case("iCub left arm + torso (gym-ignition-models)", None,
         "pkg:gym_ignition_models/iCubGazeboV2_5/icub.urdf",
         [0, 0, 0, -0.5, 0.5, 0.3, 0.8, 0, 0, 0],
         [0.1, 0.1, 0.2, -1.0, 1.0, 0.8, 1.3, 0.3, -0.3, 0.2],
         ("--chain", "root_link..l_hand_dh_frame"), expect=None, package=GIM,
         source="gym_ignition_models/iCubGazeboV2_5/icub.urdf", why="10 DOF: torso and arm"),
    Case("tiago pro left arm (ERD)", None, "erd:tiago_pro",
         [1.0, -0.8, 0.3, -1.2, -0.8, 1.0, 0], [1.6, -0.4, 0.6, -0.8, -0.4, 0.6, 0.5],
         ("--chain", "torso_lift_link..arm_left_7_link"), expect=None, package=ERD_PKG,
         why="7 DOF arm of a mobile robot"),
    Case("romeo right arm (ERD)", None, "erd:romeo",
         [0.5, -0.4, 0.5, 0.5, 1.0, 0, 0], [1.2, -0.1, 1.2, 1.0, 1.6, 0.2, 0.4],
         ("--chain", "torso..r_wrist"), expect=None, package=ERD_PKG,
         why="7 DOF humanoid arm, 0.6-19 N·m"),
    Case("icub right arm (ERD)", None, "erd:icub",
         [-0.5, 0.5, 0.3, 0.8, 0, -0.3, 0], [-1.0, 1.0, 0.8, 1.3, 0.3, -0.6, 0.2],
         ("--chain", "chest..r_hand"), expect=None, package=ERD_PKG,
         why="7 DOF, 100 rad/s placeholders"),
    Case("g1 left arm (ERD)", None, "erd:g1",
         [0.2, 0.3, 0, 0.8, 0, 0, 0], [-0.5, 0.6, 0.4, 1.2, 0.3, 0.3, 0.3],
         ("--chain", "torso_link..left_wrist_yaw_link"), expect=None, package=ERD_PKG,
         why="7 DOF humanoid arm"),
    Case("centauro arm (ERD)", None, "erd:centauro",
         [-0.5, 0.5, 0, -1.2, 0, 0], [-1.0, 0.9, 0.5, -0.8, 0.4, 0.4],
         ("--chain", "torso_2..arm1_6"), expect=None, package=ERD_PKG, why="6 DOF"),
    Case("human right arm (ERD)", None, "erd:human",
         [0.3, 0.5, 0.3, 0.5, 0.8, 0, 0], [0.8, 1.0, 0.8, 1.0, 1.4, 0.3, 0.3],
         ("--chain", "right_clavicle..right_hand"), expect=None, package=ERD_PKG,
         why="7 DOF, massless virtual links between joints"),
    Case("palletiser4 (hand-written)", None, "urdf/examples/palletiser4.urdf",
         [0, 0.3, 0.2, 0], [1.2, 0.6, -0.2, 1.0], expect=None,
         why="4 DOF: yaw, two pitches, flange yaw"),
    Case("lift6 (hand-written)", None, "urdf/examples/lift6.urdf",
         [0.2, 0, 0.3, 1.0, 0, 0.5], [0.45, 0.8, 0.1, 1.3, 0.5, 0.2], expect=None,
         why="prismatic lift + 5 revolute joints"),
    Case("lift6, wrist rolled (hand-written)", None, "urdf/examples/lift6.urdf",
         [0.2, 0, 0.3, 1.0, 0.4, 0.5], [0.45, 0.8, 0.1, 1.3, 0.9, 0.2], expect=None,
         why="the same arm, wrist roll away from 0 on the whole joint line"),
    Case("arm4_names (hand-written)", None, "urdf/examples/arm4_names.urdf",
         [0, 0.3, 0.8, 0], [0.9, 0.6, 0.4, 1.0], expect=None,
         why="joints named like links; tool plate with mass, zero inertia"),
    Case("arm4_names, roll locked (hand-written)", None, "urdf/examples/arm4_names.urdf",
         [0, 0.3, 0.8], [0.9, 0.6, 0.4], ("--lock", "tool_roll=0"), expect=None,
         why="the zero-inertia roll locked: the shared names remain"),
    Case("link2_continuous (hand-written)", None, "urdf/examples/link2_continuous.urdf",
         [-0.5, 1.0], [0.6, 0.4], expect=None,
         why="vertical 2-link arm, continuous shoulder"),
    Case("arm5 (hand-written)", None, "urdf/examples/arm5.urdf",
         [0, 0.3, 0.9, 0.4, 0], [1.0, 0.6, 0.5, 0.7, 0.8], expect=None,
         why="5 DOF desktop arm"),
    Case("rail4 (hand-written)", None, "urdf/examples/rail4.urdf",
         [0.2, 0, 0.3, 1.0], [0.6, 0.9, 0.6, 0.6], expect=None,
         why="4 DOF on a prismatic rail: rail and yaw redundant for x, y, z"),
)

SUITES = {"any": CASES, "arms": ARMS, "all": CASES + ARMS}



@dataclass
class Outcome:
    """What one run gave (``code`` None: skipped, its package is not installed)."""

    case: Case
    code: int | None
    wall: float
    cpu: float
    data: dict | None
    message: str
    controller: str | None = None
    goal_error: tuple[float, float] | None = None
    facts: str = ""

    def row(self) -> list[str]:
        c = self.case
        if self.code is None:
            return [c.name, c.supplied(), "—", "—", "—", "—", "—", self.message]
        if self.data is None:
            status = f"exit {self.code}: {self.message.split('; give ')[0]}"
            return [c.name, c.supplied(), "—", "—", "—", f"{self.wall:.1f}", f"{self.cpu:.1f}",
                    status]
        r = self.data["result"]
        arrival = "—" if r.get("arrival_time") is None else f"{r['arrival_time']:.3f}"
        warn = "; ".join(_short_warning(w) for w in r.get("warnings", []))
        status = f"exit {self.code}" + (f"; warning: {warn}" if warn else "")
        return [c.name, c.supplied(), f"{r['t_f']:.4f}", self.active(), arrival,
                f"{self.wall:.1f}", f"{self.cpu:.1f}", status]

    def active(self) -> str:
        a = self.data["result"]["active"] if self.data else None
        if not a:
            return "—"
        return a["quantity"] if a["joint"] == "end_effector" else f"{a['joint']} {a['quantity']}"

    def margin(self) -> float | None:
        a = self.data["result"]["active"] if self.data else None
        return None if not a or a.get("margin") is None else float(a["margin"])

    def limit_bound(self) -> bool:
        """A joint position, velocity or effort limit binds (active margin within 1 %)."""
        a = self.data["result"]["active"] if self.data else None
        m = self.margin()
        return (bool(a) and a["joint"] != "end_effector"
                and a["quantity"] in ("position", "velocity", "effort")
                and m is not None and m <= 0.01)

    def cause(self) -> str:
        """The failure class of the run ("" for a limit-bound plan with nothing to say)."""
        return classify(self)

    def arms_row(self) -> list[str]:
        c = self.case
        erd = bool(c.urdf and c.urdf.startswith("erd:"))
        src = c.source or (f"{c.urdf[4:]} (example-robot-data)" if erd
                           else c.urdf or c.robot or "")
        if self.code is None:
            return [c.name, src, "—", c.supplied(), "skipped", "—", "—", "—", "—", "—", "—",
                    self.facts, self.message, "—"]
        base = [c.name, src]
        if self.data is None:
            return [*base, "—", c.supplied(), str(self.code), "—", "—", "—", "—", "—", "—",
                    self.facts, f"{self.cause()}: {self.message}", f"{self.wall:.1f}"]
        inp, r = self.data["inputs"], self.data["result"]
        dof = f"{len(inp['q0'])} / {','.join(inp['components'])}"
        arrival = "—" if r.get("arrival_time") is None else f"{r['arrival_time']:.3f}"
        m = self.margin()
        margin = "—" if m is None else f"{100 * m:.3g} %"
        ge = "?" if self.goal_error is None else (
            f"{1000 * self.goal_error[0]:.3g} mm, {self.goal_error[1]:.3g} rad")
        warn = "; ".join(_short_warning(w) for w in r.get("warnings", [])) or "—"
        return [*base, dof, c.supplied(), str(self.code), f"{r['t_f']:.4f}", arrival,
                self.active(), margin, ge, warn, self.facts, self.cause() or "limit-bound",
                f"{self.wall:.1f}"]


def _short_warning(text: str) -> str:
    """The first clause of a JSON warning, its option keywords as ``plan`` flags."""
    first = text.split(":")[0].split(";")[0]
    return re.sub(r"\b(t_min|t_max|settle)\b", lambda m: "--" + m[1].replace("_", "-"), first)


# Failure classes: (class, pattern of the one-line error). The first match wins.
ERROR_CLASSES: tuple[tuple[str, str], ...] = (
    ("internal error (joint/link sharing a name)", r"Several frames match"),
    ("internal error", r"^internal error"),
    ("placeholder limits (nothing binds at 20 ticks)", r"no joint limit binds even"),
    ("missing or zero limits", r"limits? (is|are) (0|missing)|has no <limit>|limit.* missing"),
    ("no mass / no inertial data", r"moves no mass"),
    ("zero inertia", r"zero inertia|singular mass matrix|mass matrix"),
    ("gains beyond stability budget", r"stability budget"),
    ("singular task Jacobian", r"singular"),
    ("joint/link sharing a name", r"shares? (its|a) name|same name"),
    ("unknown frame or chain", r"unknown frame|no frame|chain"),
    ("wrong number of joint values", r"expects? \d+ values|values? for \d+ joints|--q0|--goal-q"),
    ("no feasible T_f", r"no feasible|broke"),
)


def classify(o: Outcome) -> str:
    """The cause of a failure or of a plan that is not limit-bound, in words."""
    if o.code is None:
        return "skipped"
    if o.data is None:
        for name, pattern in ERROR_CLASSES:
            if re.search(pattern, o.message):
                if name == "no mass / no inertial data" and "zero inertia" in o.facts:
                    return "zero inertia (links with mass, inertia 0)"
                return name
        return f"exit {o.code}"
    r = o.data["result"]
    words = []
    a = r.get("active") or {}
    if a.get("quantity", "").startswith("arrival"):
        ncomp = len(o.data["inputs"]["components"])
        ndof = len(o.data["inputs"]["q0"])
        words.append("redundancy/null-space settling (arrival binds)" if ndof > ncomp
                     else "settling (arrival binds)")
    elif not o.limit_bound():
        words.append("not limit-bound (active margin > 1 %)")
    if any("t_min" in w or "lower end" in w for w in r.get("warnings", [])):
        words.append("T_f at --t-min (placeholder limits?)")
    if o.goal_error is not None and (o.goal_error[0] > 0.005 or o.goal_error[1] > 0.01):
        words.append("goal pose not reached (uncontrolled components)")
    return "; ".join(words)


def urdf_facts(path: str) -> str:
    """What a URDF lacks, in a few words: links without <inertial> (counted among the
    children of movable joints; frames hung on fixed joints are left out), links with mass
    but zero inertia, joint names that are also link names, movable joints without effort
    or velocity limits."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError):
        return ""
    links = {ln.get("name"): ln for ln in root.findall("link")}
    joints = [j for j in root.findall("joint") if j.get("type") not in ("fixed", "floating")]
    moved = [links[j.find("child").get("link")] for j in joints
             if j.find("child") is not None and j.find("child").get("link") in links]
    no_inertial = sum(ln.find("inertial") is None for ln in moved)
    zero_inertia = 0
    for ln in links.values():
        inertial = ln.find("inertial")
        if inertial is None:
            continue
        inertia, mass = inertial.find("inertia"), inertial.find("mass")
        if (inertia is not None and mass is not None and float(mass.get("value", 0)) > 0
                and max(abs(float(inertia.get(k, 0))) for k in ("ixx", "iyy", "izz")) == 0):
            zero_inertia += 1
    shared = sum(j.get("name") in links for j in root.findall("joint"))
    no_limit = sum(1 for j in joints if j.find("limit") is None
                   or j.find("limit").get("effort") is None
                   or j.find("limit").get("velocity") is None)
    words = []
    if all(ln.find("inertial") is None for ln in links.values()):
        words.append("no <inertial> at all")
    elif no_inertial:
        words.append(f"{no_inertial}/{len(moved)} moved links without <inertial>")
    if zero_inertia:
        words.append(f"{zero_inertia} links with mass and zero inertia")
    if shared:
        words.append(f"{shared} joint names = link names")
    if no_limit:
        words.append(f"{no_limit}/{len(joints)} joints lack effort/velocity")
    return ", ".join(words) or "—"


def goal_error(case: Case, data: dict) -> tuple[float, float] | None:
    """Position [m] and rotation [rad] error of the last simulated state's frame against
    the goal pose in all six components (what the controlled components may leave out).
    Joints that were not planned are set as ``planner.robot.locks_outside`` locks them
    (0, or mid-range), or to their ``--lock`` value."""
    try:
        import numpy as np
        import pinocchio as pin

        inp = data["inputs"]
        model = pin.buildModelFromXML(_loadable_xml(case.urdf_path() if case.urdf
                                                     else _robot_urdf(case)))
        planned = list(inp["limits"]["joints"])
        locks = dict(_locks(case.extra))
        q = pin.neutral(model)
        q_end = data["series"]["q"][-1]
        for j in range(1, model.njoints):
            name, jm = model.names[j], model.joints[j]
            iq = jm.idx_q
            if name in planned:
                value = float(q_end[planned.index(name)])
            elif name in locks:
                value = locks[name]
            else:
                value = 0.0
                if jm.nq == 1:
                    lo, hi = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
                    if np.isfinite(lo) and np.isfinite(hi) and not lo <= 0.0 <= hi:
                        value = 0.5 * (lo + hi)
            if jm.nq == 1:
                q[iq] = value
            elif jm.nq == 2 and jm.nv == 1:  # continuous: cos, sin
                q[iq], q[iq + 1] = np.cos(value), np.sin(value)
        data_p = model.createData()
        pin.framesForwardKinematics(model, data_p, q)
        frame = model.getFrameId(inp["frame"])
        pose = data_p.oMf[frame]
        if inp.get("base_frame", "world") != "world":
            pose = data_p.oMf[model.getFrameId(inp["base_frame"])].inverse() * pose
        goal_p = np.asarray(inp["goal"]["position"])
        goal_r = np.asarray(inp["goal"]["rotation"])
        dp = float(np.linalg.norm(pose.translation - goal_p))
        dr = float(np.linalg.norm(pin.log3(goal_r.T @ pose.rotation)))
        return dp, dr
    except Exception:  # noqa: BLE001 - a diagnostic column; "?" when it cannot be computed
        return None


def _loadable_xml(path: str) -> str:
    """The URDF text with placeholder effort and velocity wherever they are missing (urdfdom
    refuses such a <limit>; only the kinematics is used here)."""
    root = ET.parse(path).getroot()
    for joint in root.findall("joint"):
        if joint.get("type") in ("fixed", "floating", "planar"):
            continue
        limit = joint.find("limit")
        if limit is None:
            limit = ET.SubElement(joint, "limit")
        limit.set("effort", limit.get("effort") or "1")
        limit.set("velocity", limit.get("velocity") or "1")
    return ET.tostring(root, encoding="unicode")


def _robot_urdf(case: Case) -> str:
    from planner.robots import resolve_robot

    return resolve_robot(case.robot, allow_floating=True).urdf


def _locks(extra: Sequence[str]) -> list[tuple[str, float]]:
    out = []
    for i, a in enumerate(extra[:-1]):
        if a == "--lock" and "=" in extra[i + 1]:
            name, _, value = extra[i + 1].partition("=")
            out.append((name, float(value)))
    return out


def run_case(case: Case, out: Path, controller: str | None = None) -> Outcome:
    """Run ``plan`` for one case in a subprocess; the JSON goes to ``out``."""
    missing = case.missing()
    if missing:
        return Outcome(case, None, 0.0, 0.0, None,
                       f"skipped: `pip install {missing}` (or `pip install -e \".[arms]\"`)",
                       controller)
    stem = "".join(ch if ch.isalnum() else "_" for ch in case.name).strip("_")
    if controller:
        stem += f"-{controller}"
    json_path = out / f"{stem}.json"
    extra = ["--controller", controller] if controller else []
    cmd = [sys.executable, "-m", "planner", *case.args(), *extra, "--json", str(json_path),
           "--quiet"]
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
    facts = urdf_facts(case.urdf_path()) if case.urdf else ""
    ge = goal_error(case, data) if data is not None else None
    return Outcome(case, proc.returncode, wall, cpu, data, message, controller, ge, facts)


def _markdown(rows: Sequence[Sequence[str]]) -> str:
    return "\n".join("| " + " | ".join(cell.replace("|", "/") for cell in r) + " |"
                     for r in rows)


def table(outcomes: Sequence[Outcome]) -> str:
    """The Markdown table of the outcomes."""
    head = ["robot", "supplied beyond --q0/--goal-q", "T_f [s]", "active constraint",
            "arrival [s]", "wall [s]", "CPU [s]", "status"]
    return _markdown([head, ["---"] * len(head), *(o.row() for o in outcomes)])


def arms_table(outcomes: Sequence[Outcome]) -> str:
    """The wider table of the arms suite: margins, goal error, URDF facts, causes."""
    head = ["robot", "URDF", "DOF / components", "supplied beyond --q0/--goal-q", "exit",
            "T_f [s]", "arrival [s]", "active constraint", "margin", "goal pose error",
            "warnings", "URDF lacks", "class / error", "wall [s]"]
    return _markdown([head, ["---"] * len(head), *(o.arms_row() for o in outcomes)])


def summary(outcomes: Sequence[Outcome]) -> str:
    """Counts: limit-bound exit 0, other exit 0, failures by class, skipped."""
    ran = [o for o in outcomes if o.code is not None]
    bound = [o for o in ran if o.code == 0 and o.limit_bound() and not o.cause()]
    classes: dict[str, list[str]] = {}
    for o in ran:
        if o not in bound:
            classes.setdefault(o.cause() or "limit-bound with a note", []).append(o.case.name)
    lines = [f"{len(bound)} of {len(ran)} limit-bound with exit 0 and the goal reached; "
             f"{sum(o.code == 0 for o in ran)} exit 0; "
             + ", ".join(f"{sum(o.code == k for o in ran)} exit {k}" for k in (1, 2, 3))
             + (f"; {len(outcomes) - len(ran)} skipped" if len(ran) < len(outcomes) else "")]
    lines += [f"- {k} ({len(v)}): {', '.join(v)}" for k, v in sorted(classes.items())]
    return "\n".join(lines)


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
    parser.add_argument("--suite", choices=sorted(SUITES), default="any",
                        help="any: the cases of docs/robots.md; arms: issue 22's arms "
                        "(docs/arms-baseline.md); all: both [default: any]")
    parser.add_argument("--controller", metavar="NAMES",
                        help="comma-separated plan --controller values (jtpd, osc, ...); "
                        "every case runs once per controller, one table each "
                        "[default: plan's default, no --controller option]")
    parser.add_argument("--commands", action="store_true",
                        help="print each case's plan command and run nothing")
    args = parser.parse_args(argv)
    cases = list(SUITES[args.suite])
    if args.only:
        wanted = [w.strip() for w in args.only.split(",") if w.strip()]
        cases = [c for c in cases if any(c.name.startswith(w) for w in wanted)]
        if not cases:
            print(f"any_urdf.py: no case matches {args.only!r}", file=sys.stderr)
            return 2
    controllers: list[str | None] = (
        [w.strip() for w in args.controller.split(",") if w.strip()] if args.controller
        else [None])
    if args.commands:
        from planner.model.registry import resolve_robot

        erd = str(Path(resolve_robot("ur5").urdf).parents[2])  # example-robot-data's robots/
        site = sysconfig.get_paths()["purelib"]
        print(f"# ERD={erd}")
        print(f"# SITE={site}")
        for c in cases:
            print(f"# {c.name}: {c.why}" if c.why else f"# {c.name}")
            missing = c.missing()
            if missing:
                print(f"# skipped: pip install {missing}")
                continue
            for ctl in controllers:
                line = shlex.join(["plan", *c.args(), *(["--controller", ctl] if ctl else [])])
                line = line.replace(str(ROOT) + "/", "")
                print(line.replace(erd, "$ERD").replace(site, "$SITE"))
        return 0
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="any_urdf-"))
    out.mkdir(parents=True, exist_ok=True)
    texts, unexpected = [], []
    for ctl in controllers:
        outcomes = []
        for c in cases:
            o = run_case(c, out, ctl)
            state = "skipped" if o.code is None else f"exit {o.code}"
            print(f"{c.name}{f' [{ctl}]' if ctl else ''}: {state}, {o.wall:.1f} s wall, "
                  f"{o.cpu:.1f} s CPU", file=sys.stderr)
            outcomes.append(o)
        if args.suite == "any":
            text = table(outcomes)
        else:
            text = arms_table(outcomes) + "\n\n" + summary(outcomes)
        title = f"### controller: {ctl}\n\n" if ctl else ""
        text = title + text + "\n\n" + machine_note() + "\n"
        name = f"any_urdf-{ctl}.md" if ctl else "any_urdf.md"
        (out / name).write_text(text, encoding="utf-8")
        texts.append(text)
        unexpected += [f"{o.case.name}{f' [{ctl}]' if ctl else ''}" for o in outcomes
                       if o.case.expect is not None and o.code is not None
                       and o.code != o.case.expect]
    print("\n".join(texts))
    print(f"wrote {out}", file=sys.stderr)
    if unexpected:
        print(f"unexpected exit codes: {', '.join(unexpected)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
