"""A user's joint trajectory read back from a file in one of the project's export forms
(:mod:`planner.output.trajectory`, :mod:`planner.output.ros2`), for ``--check-robust``
(docs/robustness.md):

- ``.csv``: a header row, then one row per sample: ``t`` [s], ``q_J`` for every joint J
  [rad or m], optionally ``qd_J`` [rad/s or m/s] (further columns, such as ``qdd_J`` and
  ``tau_J``, are ignored); a bracketed unit after a name (``q_joint1 [rad]``) is allowed;
- ``.json``: a ROS 2 ``trajectory_msgs/msg/JointTrajectory`` (``joint_names``,
  ``points`` with ``positions``, optionally ``velocities``, and ``time_from_start`` as
  ``{sec, nanosec}``);
- ``.yaml`` / ``.yml``: a ``control_msgs/action/FollowJointTrajectory`` goal (its
  ``trajectory``, laid out as the JSON).

Times must start at 0 and increase strictly; every number must be finite; every planned
joint must be there (others are an error, so that a file for another robot is not
checked by mistake). A bad file is one :class:`~planner.core.exceptions.ConfigError`
line naming what is wrong (exit 2).
"""

from __future__ import annotations

import csv
import io
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planner.core.exceptions import ConfigError

MAX_BYTES = 256 * 2**20  # [B] the largest trajectory file read
TRAJECTORY_SUFFIXES = (".csv", ".json", ".yaml", ".yml")


@dataclass(frozen=True)
class TrajectoryFile:
    """Joint samples read from a file.

    Attributes:
        joint_names: the joints, in the robot's DOF order.
        t: sample times [s], (N,), from 0, strictly increasing.
        q: positions [rad or m], (N, n).
        v: velocities [rad/s or m/s], (N, n), or None when the file has none.
        source: the file's path.
    """

    joint_names: tuple[str, ...]
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray | None
    source: str

    @property
    def duration(self) -> float:
        """The last sample's time [s]."""
        return float(self.t[-1])


def _bad(path, what: str) -> ConfigError:
    return ConfigError(f"--check-robust '{path}': {what}")


_UNIT = re.compile(r"\s*\[[^\]]*\]\s*$")


def _columns_csv(text: str, path) -> tuple[list[str], np.ndarray]:
    rows = [r for r in csv.reader(io.StringIO(text)) if r and any(c.strip() for c in r)]
    if len(rows) < 3:
        raise _bad(path, "a trajectory CSV needs a header row and at least two rows of "
                   "samples (t, q_JOINT, qd_JOINT ...)")
    header = [_UNIT.sub("", c).strip() for c in rows[0]]
    short = next((k for k, r in enumerate(rows[1:], start=2) if len(r) != len(header)), None)
    if short is not None:
        raise _bad(path, f"row {short} does not have the header's {len(header)} columns")
    try:
        table = np.array([[float(c) for c in r] for r in rows[1:]], dtype=float)
    except ValueError:
        raise _bad(path, "every row after the header must hold numbers only") from None
    return header, table


def _read_csv(text: str, path, dofs: tuple[str, ...]):
    header, table = _columns_csv(text, path)
    if header[0].lower() not in ("t", "time"):
        raise _bad(path, f"the first column must be the time t [s], not '{header[0]}'")
    col = {name: k for k, name in enumerate(header)}
    names = [n[2:] for n in header if n.startswith("q_")]
    q = _by_joint(path, names, dofs, lambda j: table[:, col[f"q_{j}"]])
    has_v = any(f"qd_{j}" in col for j in dofs)
    if has_v:
        missing = [j for j in dofs if f"qd_{j}" not in col]
        if missing:
            raise _bad(path, f"velocity columns qd_{missing[0]} ... missing (give qd_ of "
                       "every joint or of none)")
        v = np.column_stack([table[:, col[f"qd_{j}"]] for j in dofs])
    else:
        v = None
    return table[:, 0], q, v


def _by_joint(path, names, dofs, column) -> np.ndarray:
    extra = [n for n in names if n not in dofs]
    missing = [j for j in dofs if j not in names]
    if extra or missing:
        told = (f"joint '{extra[0]}' is not a planned joint of this robot" if extra else
                f"joint '{missing[0]}' is missing")
        raise _bad(path, f"{told}; the file must hold exactly the planned joints "
                   f"({', '.join(dofs)})")
    return np.column_stack([column(j) for j in dofs])


def _read_points(msg: Any, path, dofs: tuple[str, ...]):
    if not isinstance(msg, dict) or "points" not in msg or "joint_names" not in msg:
        raise _bad(path, "not a joint trajectory: needs joint_names and points (a ROS "
                   "JointTrajectory, as plan --trajectory FILE.json writes), or a plan "
                   "JSON of plan --json")
    names = [str(n) for n in msg["joint_names"]]
    points = msg["points"]
    if not isinstance(points, list) or len(points) < 2:
        raise _bad(path, "a trajectory needs at least two points")
    try:
        t = np.array([int(p["time_from_start"]["sec"]) + 1e-9 * int(p["time_from_start"]
                      ["nanosec"]) for p in points], dtype=float)
        Q = np.array([[float(x) for x in p["positions"]] for p in points], dtype=float)
        vel = [p.get("velocities") or [] for p in points]
        V = (np.array([[float(x) for x in row] for row in vel], dtype=float)
             if all(len(row) == len(names) for row in vel) else None)
    except (KeyError, TypeError, ValueError):
        raise _bad(path, "every point needs positions (one number per joint) and "
                   "time_from_start {sec, nanosec}") from None
    if Q.ndim != 2 or Q.shape[1] != len(names):
        raise _bad(path, f"every point needs {len(names)} positions, one per joint name")
    if any(len(row) not in (0, len(names)) for row in vel):
        raise _bad(path, f"velocities, where given, need {len(names)} numbers per point")
    col = {n: k for k, n in enumerate(names)}
    q = _by_joint(path, names, dofs, lambda j: Q[:, col[j]])
    v = None if V is None else np.column_stack([V[:, col[j]] for j in dofs])
    return t, q, v


def read_trajectory(path: str | Path, dofs: tuple[str, ...]) -> TrajectoryFile:
    """The joint trajectory in ``path`` (module docstring), its columns in the order of
    ``dofs`` (the robot's planned joints).

    Raises:
        ConfigError: the file cannot be read, is in none of the forms, or its numbers are
            not a trajectory of these joints.
    """
    from planner.core.io import InputFileError, read_input_file

    suffix = Path(path).suffix.lower()
    if suffix not in TRAJECTORY_SUFFIXES:
        raise _bad(path, "a trajectory is read from .csv, .json (a ROS JointTrajectory) "
                   "or .yaml (a FollowJointTrajectory goal); convert a rosbag2 to one of "
                   "them")
    try:
        text = read_input_file(Path(path), MAX_BYTES).decode("utf-8")
    except InputFileError as exc:
        raise _bad(path, exc.reason) from None
    except UnicodeDecodeError:
        raise _bad(path, "not a text file (UTF-8)") from None
    dofs = tuple(dofs)
    if suffix == ".csv":
        t, q, v = _read_csv(text, path, dofs)
    else:
        try:
            if suffix == ".json":
                msg = json.loads(text)
            else:
                import yaml

                msg = yaml.safe_load(text)
        except ValueError as exc:  # json.JSONDecodeError is a ValueError
            raise _bad(path, f"not valid JSON ({exc})") from None
        except Exception as exc:  # noqa: BLE001 - yaml.YAMLError and its kin
            raise _bad(path, f"not valid YAML ({type(exc).__name__})") from None
        if suffix != ".json" and isinstance(msg, dict) and "trajectory" in msg:
            msg = msg["trajectory"]
        t, q, v = _read_points(msg, path, dofs)
    return _checked(TrajectoryFile(dofs, t, q, v, str(path)))


def _checked(traj: TrajectoryFile) -> TrajectoryFile:
    path = traj.source
    arrays = [traj.t, traj.q] + ([] if traj.v is None else [traj.v])
    if not all(np.all(np.isfinite(a)) for a in arrays):
        raise _bad(path, "every number must be finite (no NaN, inf or null)")
    if abs(traj.t[0]) > 1e-9:
        raise _bad(path, f"the first time must be 0 s, not {traj.t[0]:g} s")
    if np.any(np.diff(traj.t) <= 0.0):
        k = int(np.flatnonzero(np.diff(traj.t) <= 0.0)[0]) + 1
        raise _bad(path, f"the times must increase strictly (row {k + 1} at {traj.t[k]:g} s "
                   "does not)")
    return traj
