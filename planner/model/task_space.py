"""Task space: which end-effector components are controlled, and how they are measured.

The full task vector has six coordinates, ``x, y, z`` (position of the end-effector
frame in the base frame, [m]) and ``rx, ry, rz`` (orientation, [rad]). Orientation
coordinates are a chart around the start orientation R0::

    z_rot(R) = log3(R0) + log3(R R0^T)

so that for a planar arm turning about z, ``rz`` is the plain heading angle theta of
the paper. Orientation *errors* always come from the SO(3) log, ``log3(R_d R^T)``,
never from differences of angles. The Jacobian rows match Pinocchio's
LOCAL_WORLD_ALIGNED frame Jacobian, [linear; angular], rotated into the base frame.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from planner.core.exceptions import ConfigError, UnknownName, option
from planner.model.robot import RobotModel

COMPONENTS = ("x", "y", "z", "rx", "ry", "rz")


class _IndexCache(dict):
    """Row indices of a tuple of components, built once per tuple (read per tick)."""

    def __missing__(self, components: tuple[str, ...]) -> np.ndarray:
        rows = np.array([COMPONENTS.index(c) for c in components], dtype=int)
        rows.flags.writeable = False
        self[components] = rows
        return rows


_INDICES = _IndexCache()


class _SplitCache(dict):
    """Position rows (into the translation) and orientation rows (into the rotation
    vector) of a tuple of components, in component order, built once per tuple."""

    def __missing__(self, components: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        rows = _INDICES[components]
        split = (rows[rows < 3], rows[rows >= 3] - 3)
        self[components] = split
        return split


_SPLIT = _SplitCache()
_PLANAR = {0: ("y", "z", "rx"), 1: ("x", "z", "ry"), 2: ("x", "y", "rz")}


@dataclass(frozen=True)
class TaskSpace:
    """The controlled components of the end-effector pose.

    Attributes:
        components: names, a subset of :data:`COMPONENTS` in canonical order.
        rho0: orientation chart origin ``log3(R0)``, shape (3,).
        R0: start orientation, 3 x 3.
    """

    components: tuple[str, ...]
    R0: np.ndarray
    rho0: np.ndarray

    @classmethod
    def create(cls, components: Sequence[str], R0: np.ndarray) -> TaskSpace:
        """Task space with the given components around start orientation ``R0``."""
        comps = [c.strip().lower() for c in components if c.strip()]
        for c in comps:
            if c not in COMPONENTS:
                raise UnknownName("task component", c, COMPONENTS)
        if len(set(comps)) != len(comps):
            raise ConfigError(f"task components {comps} contain duplicates")
        if not comps:
            raise ConfigError(f"no task components given; choose from {', '.join(COMPONENTS)}")
        ordered = tuple(c for c in COMPONENTS if c in comps)
        R0 = np.asarray(R0, dtype=float)
        return cls(ordered, R0, np.asarray(pin.log3(R0), dtype=float))

    @property
    def indices(self) -> np.ndarray:
        """Row indices of the components in the 6-vector [x y z rx ry rz]."""
        return _INDICES[self.components].copy()

    @property
    def dim(self) -> int:
        """Number of controlled components."""
        return len(self.components)

    @property
    def position_mask(self) -> np.ndarray:
        """True for position components, False for orientation components."""
        return _INDICES[self.components] < 3

    @property
    def units(self) -> tuple[str, ...]:
        """Unit of each component."""
        return tuple("m" if i < 3 else "rad" for i in self.indices)

    def coordinates(self, pose: pin.SE3) -> np.ndarray:
        """All six chart coordinates of a pose (see the module docstring)."""
        rot = self.rho0 + pin.log3(pose.rotation @ self.R0.T)
        return np.concatenate([pose.translation, rot])

    def rotation_from_chart(self, rot: np.ndarray) -> np.ndarray:
        """Rotation matrix with chart coordinates ``rot`` (3,)."""
        return pin.exp3(np.asarray(rot, dtype=float) - self.rho0) @ self.R0

    def goal_pose(self, values: Sequence[float], start: pin.SE3) -> pin.SE3:
        """Goal pose from one value per controlled component.

        Uncontrolled position components keep their start values. With all three
        orientation components, the values are the absolute rotation vector of the goal
        in [rad]; with a subset, they are chart coordinates (for a planar arm: the
        heading angle).
        """
        values = np.asarray(values, dtype=float)
        if values.size != self.dim:
            raise ConfigError(
                f"the goal needs {self.dim} values ({', '.join(self.components)}), "
                f"got {values.size}; give {option('goal')} with {self.dim} values, or "
                f"{option('components')} to match the goal's"
            )
        if not np.all(np.isfinite(values)):
            raise ConfigError(f"goal values must be finite numbers, got {values.tolist()}")
        z = self.coordinates(start)
        z[self.indices] = values
        if all(c in self.components for c in ("rx", "ry", "rz")):
            R = pin.exp3(z[3:])
        else:
            R = self.rotation_from_chart(z[3:])
        return pin.SE3(R, z[:3])

    def error(self, pose: pin.SE3, target: pin.SE3) -> np.ndarray:
        """Selected rows of [p_target - p; log3(R_target R^T)]."""
        e = np.concatenate(
            [target.translation - pose.translation, pin.log3(target.rotation @ pose.rotation.T)]
        )
        return e[_INDICES[self.components]]

    def split_error(self, pose: pin.SE3, target: pin.SE3) -> tuple[float, float]:
        """Position error norm in [m] and orientation error norm in [rad] over the
        controlled components."""
        pos, rot = _SPLIT[self.components]
        # the rows of error() in its order, and its two norms (sqrt of the dot product,
        # as np.linalg.norm of a vector), without the rotation's log when no orientation
        # is controlled (its norm is 0 then)
        e_p = (target.translation - pose.translation)[pos]
        if not rot.size:
            return math.sqrt(e_p.dot(e_p)), 0.0
        e_r = pin.log3(target.rotation @ pose.rotation.T)[rot]
        return math.sqrt(e_p.dot(e_p)), math.sqrt(e_r.dot(e_r))


def infer_components(robot: RobotModel, q: np.ndarray) -> tuple[str, ...]:
    """Task components implied by the joint axes at configuration ``q``.

    All revolute axes parallel to one base axis (and prismatic axes perpendicular to
    it) make a planar arm: (x, y, rz) for axes along z, its first two position components
    with two joints (or one of them and the heading, when the frame lies on the last
    joint's axis so that only the first joint moves its position), the heading alone (rz)
    with one. One prismatic joint along the normal (a SCARA's vertical quill) adds that
    position component: (x, y, z, rz) for a SCARA. An arm of prismatic joints along
    base axes controls those axes. A spatial arm with six or more DOF gets all six
    components, one with three to five the position (x, y, z). Anything else is
    ambiguous.
    """
    axes = robot.joint_axes(q)
    revolute = [a for kind, a in axes if kind == "revolute"]
    prismatic = [a for kind, a in axes if kind == "prismatic"]
    if revolute:
        n = revolute[0]
        parallel = [abs(abs(float(np.dot(a, n))) - 1.0) < 1e-6 for a in prismatic]
        planar = all(np.linalg.norm(np.cross(a, n)) < 1e-6 for a in revolute) and all(
            par or abs(float(np.dot(a, n))) < 1e-6 for a, par in zip(prismatic, parallel,
                                                                     strict=True)
        ) and sum(parallel) <= 1
        if planar:
            k = int(np.argmax(np.abs(n)))
            if abs(abs(n[k]) - 1.0) < 1e-6:
                # A prismatic joint along the normal (a SCARA's quill) adds that position.
                lift = (COMPONENTS[k],) if any(parallel) else ()
                first, second, heading = _PLANAR[k]
                n_planar = robot.nv - len(lift)
                if n_planar == 1:
                    comps: tuple[str, ...] = (heading,)
                elif n_planar == 2:
                    comps = (first, second)
                    if not lift and not _moves_position(robot, q, robot.nv - 1):
                        comps = _best_conditioned(robot, q, [(first, heading), (second, heading)])
                else:
                    comps = _PLANAR[k]
                return tuple(c for c in COMPONENTS if c in comps + lift)
            raise ConfigError(
                f"the arm is planar with normal {np.round(n, 4).tolist()}, which is not a base "
                f"axis; give {option('components')} or a {option('base_frame')} whose axis "
                "matches"
            )
    elif prismatic:
        along = [int(np.argmax(np.abs(a))) for a in prismatic]
        aligned = all(abs(abs(a[k]) - 1.0) < 1e-6 for a, k in zip(prismatic, along, strict=True))
        if aligned and len(set(along)) == len(along):
            return tuple(COMPONENTS[k] for k in sorted(along))
    if robot.nv >= 6:
        return COMPONENTS
    if robot.nv >= 3:
        return COMPONENTS[:3]
    raise ConfigError(
        f"cannot infer the task components of this {robot.nv}-DOF arm; give "
        f"{option('components')}, a comma-separated subset of {','.join(COMPONENTS)}"
    )


def _moves_position(robot: RobotModel, q: np.ndarray, dof: int) -> bool:
    """Whether DOF ``dof`` moves the frame's position at ``q`` (a revolute joint whose
    axis passes through the frame does not)."""
    return bool(np.linalg.norm(robot.frame_jacobian(q)[:3, dof]) > 1e-9)


def _best_conditioned(
    robot: RobotModel, q: np.ndarray, choices: Sequence[tuple[str, ...]]
) -> tuple[str, ...]:
    """The one of ``choices`` whose Jacobian rows at ``q`` have the largest smallest
    singular value."""
    J = robot.frame_jacobian(q)
    sigma = [
        np.linalg.svd(J[[COMPONENTS.index(c) for c in comps]], compute_uv=False)[-1]
        for comps in choices
    ]
    return tuple(choices[int(np.argmax(sigma))])


def line_ends(task: TaskSpace, start: pin.SE3, goal: pin.SE3) -> tuple[np.ndarray, np.ndarray]:
    """Chart coordinates (6,) of the start and goal poses: the ends of the straight path.

    Raises:
        ConfigError: the goal orientation is a half turn from the start.
    """
    z0 = task.coordinates(start)
    zf = np.concatenate([goal.translation, z0[3:]])
    zf[3:] = task.rho0 + pin.log3(goal.rotation @ task.R0.T)
    if np.linalg.norm(zf[3:] - task.rho0) > np.pi - 1e-6:
        raise ConfigError(
            "the goal orientation is a half turn from the start; the rotation "
            "direction is ambiguous, pick a goal within 180 degrees"
        )
    return z0, zf


RANK_TOLERANCE = 1e-6  # [-] a singular value below this fraction of the largest is zero


def _full_rank(J: np.ndarray) -> bool:
    sigma = np.linalg.svd(J, compute_uv=False)
    return bool(sigma.size and sigma[-1] > RANK_TOLERANCE * max(1.0, sigma[0]))


def singular_components(s: np.ndarray, J_line: np.ndarray, components: Sequence[str]) -> str:
    """The phrase naming the components that depend on the others where the task
    Jacobian J (rows: ``components``) loses rank along the line, and the largest set
    that keeps full rank everywhere (dropping, one at a time, the component weighing most
    in the lost direction at the worst point)."""
    keep = list(range(len(components)))
    worst = int(np.argmin([np.linalg.svd(J, compute_uv=False)[-1] for J in J_line]))
    U = np.linalg.svd(J_line[worst])[0]
    lost = np.abs(U[:, -1])
    dependent = [components[i] for i in np.argsort(-lost) if lost[i] > 0.1]
    while len(keep) > 1 and not all(_full_rank(J[keep]) for J in J_line):
        rows = [J[keep] for J in J_line]
        k = int(np.argmin([np.linalg.svd(J, compute_uv=False)[-1] for J in rows]))
        weight = np.abs(np.linalg.svd(rows[k])[0][:, -1])
        keep.pop(int(np.argmax(weight)))
    phrase = (f" (at s = {s[worst]:.2f} of the line, the lost direction combines "
              f"{', '.join(dependent)})")
    if len(keep) < len(components):
        chosen = ",".join(components[i] for i in keep)
        phrase += f"; control {chosen} instead ({option('components', chosen)})"
    return phrase
