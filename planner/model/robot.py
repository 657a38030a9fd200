"""Robot model: a URDF loaded into Pinocchio, with its joint limits and end-effector frame.

The URDF is read twice: by yourdfpy, which gives readable errors and the raw ``<limit>``
tags, and by Pinocchio, which supplies the dynamics. Joint coordinates that users see
(start configurations, time series, limits) are given per degree of freedom: one angle
in [rad] or one displacement in [m] for each revolute, continuous or prismatic joint.
A continuous joint has nq = 2 (cos, sin) and nv = 1 inside Pinocchio.
"""

from __future__ import annotations

import math
import os
import threading
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from planner.core import budget
from planner.core.exceptions import (
    ConfigError,
    FloatingBaseError,
    MissingLimit,
    NotWithinLimits,
    PlannerError,
    UnknownName,
    option,
)
from planner.model.dynamics import SingularDynamics, check_inertia, estimate_inertia
from planner.model.frames import (
    ancestors,
    chain_joints,
    frame_index,
    lock_joints,
    locks_outside,
    resolve_base,
    resolve_frame,
)
from planner.model.urdf import (
    MOVABLE_JOINTS,
    build_pinocchio_model,
    expand_all_joints,
    prepare_xml,
    read_urdf_text,
)

LIMIT_QUANTITIES = ("lower", "upper", "velocity", "effort")

# Serialises frame_pose(): the backend threads assemble their runs with it.
_DATA_LOCK = threading.Lock()


@dataclass(frozen=True)
class JointLimits:
    """Limits of every degree of freedom, in the order of Pinocchio's velocity vector.

    Attributes:
        names: joint name of each degree of freedom.
        lower: lower position limit in [rad] or [m]; ``-inf`` for continuous joints.
        upper: upper position limit in [rad] or [m]; ``+inf`` for continuous joints.
        velocity: symmetric velocity limit in [rad/s] or [m/s].
        effort: symmetric effort limit in [N·m] or [N].
    """

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray

    @property
    def has_position_limit(self) -> np.ndarray:
        """Boolean mask of the degrees of freedom that have a position limit."""
        return np.isfinite(self.lower) & np.isfinite(self.upper)

    def to_dict(self) -> dict:
        """Limits as plain lists, with ``None`` for a missing position limit."""

        def clean(a: np.ndarray) -> list:
            return [float(x) if math.isfinite(x) else None for x in a]

        return {
            "joints": list(self.names),
            "lower": clean(self.lower),
            "upper": clean(self.upper),
            "velocity": clean(self.velocity),
            "effort": clean(self.effort),
        }


@dataclass
class RobotModel:
    """A fixed-base arm ready for simulation.

    Build it with :meth:`from_urdf`. ``model`` may be a reduced model when joints are
    locked; ``full_model`` is the model before locking (the HTML exporter reduces the
    geometry the same way).
    """

    name: str
    urdf_path: str
    urdf_xml: str
    package_dirs: list[str]
    full_model: pin.Model
    model: pin.Model
    limits: JointLimits
    frame_name: str
    frame_id: int
    locked: dict[str, float] = field(default_factory=dict)
    locked_joint_ids: list[int] = field(default_factory=list)
    q_lock_reference: np.ndarray | None = None
    base_frame: str = "world"
    base_placement: pin.SE3 = field(default_factory=pin.SE3.Identity)
    auto_locked: dict[str, float] = field(default_factory=dict)
    estimated_inertia: tuple[str, ...] = ()  # links whose mass came from their geometry
    inertia_density: float | None = None  # [kg/m^3] of that estimate
    data: pin.Data = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.data = self.model.createData()
        self._continuous = np.array(
            [self.model.joints[j].nq == 2 for j in self._dof_joint_ids()], dtype=bool
        )
        # where each DOF sits in q (computed once: q_from_dofs runs per tick in Python)
        self._iq = np.array([self.model.idx_qs[j] for j in self._dof_joint_ids()], dtype=int)

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_urdf(
        cls,
        path: str | os.PathLike,
        *,
        frame: str | None = None,
        base_frame: str | None = None,
        locked: Mapping[str, float] | None = None,
        limit_overrides: Mapping[str, Mapping[str, float]] | None = None,
        package_dirs: Sequence[str] | None = None,
        allow_floating: bool = False,
        chain: str | None = None,
        srdf: str | os.PathLike | None = None,
        group: str | None = None,
        inertia_from_geometry: float | None = None,
    ) -> RobotModel:
        """Load a URDF file.

        Args:
            path: URDF file.
            frame: end-effector frame name; ``None`` picks the tip of the chain.
            base_frame: frame the task is expressed in; ``None`` or ``"world"`` is the
                world. It must be fixed to the world.
            locked: joint name to value in [rad] or [m], for joints removed from the
                model with ``pinocchio.buildReducedModel``.
            limit_overrides: joint name to ``{quantity: value}`` with quantities in
                :data:`LIMIT_QUANTITIES`; the name ``"*"`` (:data:`ALL_JOINTS`) applies
                to every movable joint, a joint's own entry winning.
            package_dirs: folders searched for ``package://`` meshes.
            allow_floating: accept a floating root joint (never used by the planner).
            chain: ``"ROOT_LINK..TIP_FRAME"``: plan the joints between the two only (the
                others are locked at 0 or mid-range); the tip is the default frame.
            srdf, group: plan the joints of this SRDF group only (its chain's tip link is
                the default frame).
            inertia_from_geometry: density [kg/m^3]: links without mass get the solid
                inertia of their geometry (:func:`planner.model.dynamics.estimate_inertia`).

        Raises:
            URDFError, FloatingBaseError, MissingLimit, UnknownName, ConfigError.
        """
        path = str(path)
        text = read_urdf_text(path)
        overrides = _check_overrides(limit_overrides or {})
        xml, robot_name, joint_types, mimics, pending = prepare_xml(
            path, text, overrides, allow_floating
        )
        try:
            return cls._load(path, xml, robot_name, joint_types, mimics, pending, overrides,
                             package_dirs, chain, srdf, group, frame, base_frame, locked,
                             inertia_from_geometry)
        except PlannerError as exc:
            # missing limits come first, unless the dynamics are singular too (one message)
            if pending is None or isinstance(exc, SingularDynamics | MissingLimit):
                raise
            raise pending from None

    @classmethod
    def _load(cls, path, xml, robot_name, joint_types, mimics, pending, overrides,
              package_dirs, chain, srdf, group, frame, base_frame, locked,
              inertia_from_geometry) -> RobotModel:
        """:meth:`from_urdf` after the XML checks."""
        overrides = expand_all_joints(
            overrides, [n for n, k in joint_types.items() if k in MOVABLE_JOINTS]
        )
        full_model = build_pinocchio_model(path, xml)
        if full_model.nv > budget.MAX_MODEL_DOF:
            raise ConfigError(
                f"the URDF has {full_model.nv} degrees of freedom; the planner reads up to "
                f"{budget.MAX_MODEL_DOF}: describe the arm to plan in a URDF of its own"
            )
        pkg = list(package_dirs or [])
        pkg.append(str(Path(path).resolve().parent))
        estimated = ()
        if inertia_from_geometry is not None:
            estimated = tuple(estimate_inertia(full_model, xml, pkg, inertia_from_geometry))
        keep, frame = _selection(chain, srdf, group, frame, full_model)
        return cls._from_model(
            robot_name,
            path,
            xml,
            pkg,
            full_model,
            joint_types,
            frame=frame,
            base_frame=base_frame,
            locked=dict(locked or {}),
            overrides=overrides,
            mimics=mimics,
            keep=keep,
            estimated=estimated,
            density=inertia_from_geometry,
            pending=pending,
        )

    @classmethod
    def from_model(
        cls,
        model: pin.Model,
        *,
        name: str | None = None,
        frame: str | None = None,
        base_frame: str | None = None,
        locked: Mapping[str, float] | None = None,
        limit_overrides: Mapping[str, Mapping[str, float]] | None = None,
    ) -> RobotModel:
        """Wrap a Pinocchio model built elsewhere (``example_robot_data.load``,
        ``pinocchio.buildModelFromUrdf``, a model built in code).

        Its limits are the model's ``lowerPositionLimit``, ``upperPositionLimit``,
        ``velocityLimit`` and ``effortLimit``, overridden by ``limit_overrides``. It has no
        URDF text, so the HTML export cannot draw it.

        Args:
            model: a fixed-base model whose joints have one degree of freedom each (a
                continuous joint has nq = 2, nv = 1).
            name: the robot's name; default ``model.name``.
            frame, base_frame, locked, limit_overrides: as in :meth:`from_urdf`.

        Raises:
            FloatingBaseError, MissingLimit, UnknownName, ConfigError.
        """
        if not isinstance(model, pin.Model):
            raise ConfigError(f"expected a pinocchio.Model, got {type(model).__name__}")
        joint_types = {
            model.names[j]: model.joints[j].shortname() for j in range(1, model.njoints)
        }
        overrides = expand_all_joints(
            _check_overrides(limit_overrides or {}),
            [model.names[j] for j in range(1, model.njoints) if model.joints[j].nv == 1],
        )
        return cls._from_model(
            name or model.name or "robot",
            "",
            "",
            [],
            model.copy(),
            joint_types,
            frame=frame,
            base_frame=base_frame,
            locked=dict(locked or {}),
            overrides=overrides,
        )

    @classmethod
    def _from_model(
        cls,
        name: str,
        path: str,
        xml: str,
        package_dirs: list[str],
        full_model: pin.Model,
        joint_types: Mapping[str, str],
        *,
        frame: str | None,
        base_frame: str | None,
        locked: dict[str, float],
        overrides: Mapping[str, Mapping[str, float]],
        mimics: Mapping[str, str] | None = None,
        keep: Callable[[pin.Model], Iterable[str]] | None = None,
        estimated: tuple[str, ...] = (),
        density: float | None = None,
        pending: MissingLimit | None = None,
    ) -> RobotModel:
        for unknown in set(overrides) - set(joint_types):
            raise UnknownName("joint in a limit override", unknown, list(joint_types))
        _check_fixed_overrides(overrides, joint_types)
        _check_locks(full_model, locked, overrides)
        if keep is not None:
            locked = {**locks_outside(full_model, keep(full_model), overrides), **locked}
        model, lock_ids, q_ref = lock_joints(full_model, locked)
        frame_name, frame_id = resolve_frame(model, frame)
        moving = ancestors(model, model.frames[frame_id].parentJoint)
        idle = locks_outside(model, moving, overrides)
        if idle:
            locked = {**locked, **idle}
            model, lock_ids, q_ref = lock_joints(full_model, locked)
            frame_id = frame_index(model, frame_name)
        if model.nv > budget.MAX_PLANNED_DOF:
            raise ConfigError(
                f"{model.nv} joints to plan; the planner plans up to {budget.MAX_PLANNED_DOF}: "
                f"pick one arm with {option('chain', 'ROOT..TIP')} or {option('group')}, or "
                f"lock joints with {option('lock', 'JOINT=VALUE')}"
            )
        for joint, mimicked in (mimics or {}).items():
            if model.existJointName(joint):
                raise ConfigError(
                    f"joint '{joint}' mimics joint '{mimicked}' (<mimic>), which Pinocchio "
                    f"ignores, and it moves frame '{frame_name}'; lock it with "
                    f"{option('lock', f'{joint}=VALUE')} or remove the <mimic> tag"
                )
        try:
            limits, missing = _collect_limits(model, joint_types, overrides), pending
        except MissingLimit as exc:
            limits, missing = None, pending or exc
        check_inertia(model, path or name, missing)
        base_name, base_placement = resolve_base(model, base_frame)
        robot = cls(
            name=name,
            urdf_path=path,
            urdf_xml=xml,
            package_dirs=package_dirs,
            full_model=full_model,
            model=model,
            limits=limits,
            frame_name=frame_name,
            frame_id=frame_id,
            locked=locked,
            locked_joint_ids=lock_ids,
            q_lock_reference=q_ref,
            base_frame=base_name,
            base_placement=base_placement,
            auto_locked=idle,
            estimated_inertia=estimated,
            inertia_density=density if estimated else None,
        )
        return robot

    # --------------------------------------------------------------- properties
    @property
    def nq(self) -> int:
        """Dimension of Pinocchio's configuration vector."""
        return self.model.nq

    @property
    def nv(self) -> int:
        """Number of degrees of freedom."""
        return self.model.nv

    @property
    def dof_names(self) -> tuple[str, ...]:
        """Joint name of each degree of freedom."""
        return self.limits.names

    @property
    def continuous(self) -> np.ndarray:
        """Boolean mask of the continuous (nq = 2) degrees of freedom."""
        return self._continuous

    def _dof_joint_ids(self) -> list[int]:
        return [j for j in range(1, self.model.njoints) if self.model.joints[j].nv == 1]

    # --------------------------------------------------------- coordinates
    def q_from_dofs(self, values: Sequence[float] | np.ndarray) -> np.ndarray:
        """Pinocchio configuration from one value per degree of freedom.

        Args:
            values: angle in [rad] or displacement in [m] of every degree of freedom.
        """
        values = np.asarray(values, dtype=float).reshape(-1)
        if values.size != self.nv:
            raise ConfigError(
                f"expected {self.nv} joint values ({', '.join(self.dof_names)}), got {values.size}"
            )
        q = np.empty(self.nq)
        if not self._continuous.any():
            q[self._iq] = values
            return q
        for k, iq in enumerate(self._iq):
            if self._continuous[k]:
                q[iq] = math.cos(values[k])
                q[iq + 1] = math.sin(values[k])
            else:
                q[iq] = values[k]
        return q

    def dofs_from_q(self, q: np.ndarray) -> np.ndarray:
        """One value per degree of freedom from a Pinocchio configuration (or a batch
        of configurations stacked along the first axis)."""
        q = np.asarray(q, dtype=float)
        if not self._continuous.any():  # one value per DOF where it sits in q (a copy)
            return q[..., self._iq]
        out = np.empty(q.shape[:-1] + (self.nv,))
        for k, j in enumerate(self._dof_joint_ids()):
            iq = self.model.idx_qs[j]
            if self.model.joints[j].nq == 2:
                out[..., k] = np.arctan2(q[..., iq + 1], q[..., iq])
            else:
                out[..., k] = q[..., iq]
        return out

    def check_within_limits(self, dofs: np.ndarray, what: str) -> None:
        """Raise :class:`NotWithinLimits` if a joint value is outside its limits."""
        lim = self.limits
        for k, name in enumerate(lim.names):
            if not lim.lower[k] <= dofs[k] <= lim.upper[k]:
                raise NotWithinLimits(what, name, dofs[k], lim.lower[k], lim.upper[k])

    def neutral_dofs(self) -> np.ndarray:
        """Zero for every degree of freedom, or mid-range where zero is outside limits."""
        lim = self.limits
        inside = (lim.lower <= 0.0) & (lim.upper >= 0.0)  # always so for continuous joints
        with np.errstate(invalid="ignore"):  # -inf + inf of a continuous joint, unused
            middle = 0.5 * (lim.lower + lim.upper)
        return np.where(inside, 0.0, middle)

    # --------------------------------------------------------- kinematics
    def frame_pose(self, q: np.ndarray) -> pin.SE3:
        """Placement of the end-effector frame in the base frame (safe from the compiled
        backend's threads: no other call comes between the kinematics and the read)."""
        with _DATA_LOCK:  # that frame only (the same numbers as every frame's update)
            pin.forwardKinematics(self.model, self.data, q)
            return self.base_placement.actInv(pin.updateFramePlacement(self.model, self.data,
                                                                       self.frame_id))

    def frame_jacobian(self, q: np.ndarray) -> np.ndarray:
        """6 x nv frame Jacobian [linear; angular] in LOCAL_WORLD_ALIGNED axes, rotated
        into the base frame. Also updates ``data.oMf[frame_id]``."""
        J = pin.computeFrameJacobian(
            self.model, self.data, q, self.frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        ).reshape(6, self.nv)
        if self.base_frame != "world":
            Rt = self.base_placement.rotation.T
            J = np.vstack((Rt @ J[:3], Rt @ J[3:]))
        return J

    def joint_axes(self, q: np.ndarray) -> list[tuple[str, np.ndarray]]:
        """Kind ("revolute" or "prismatic") and unit axis in the base frame of every DOF."""
        J = np.reshape(pin.computeJointJacobians(self.model, self.data, q), (6, self.nv))
        R_base_T = self.base_placement.rotation.T
        out = []
        for k in range(self.nv):
            lin, ang = J[:3, k], J[3:, k]
            if np.linalg.norm(ang) > 0.5:
                out.append(("revolute", R_base_T @ ang / np.linalg.norm(ang)))
            else:
                out.append(("prismatic", R_base_T @ lin / np.linalg.norm(lin)))
        return out


# ---------------------------------------------------------------------- helpers


def _check_fixed_overrides(
    overrides: Mapping[str, Mapping[str, float]], joint_types: Mapping[str, str]
) -> None:
    """A limit on a fixed joint would be silently ignored: refuse it."""
    movable = sorted(n for n, k in joint_types.items() if k in MOVABLE_JOINTS)
    for joint, values in overrides.items():
        if joint_types.get(joint) == "fixed":
            quantity = next(iter(values), "QUANTITY")
            raise ConfigError(
                f"{option('limit', f'{joint}.{quantity}=VALUE')}: joint '{joint}' is fixed "
                f"and has no limits; drop it, or name a movable joint: {', '.join(movable)}"
            )


def _check_locks(
    model: pin.Model, locked: Mapping[str, float], overrides: Mapping[str, Mapping[str, float]]
) -> None:
    """A joint locked outside its position limits (``--lock joint1=99``) is a robot that
    cannot be: refuse it, with the limits (an override given wins)."""
    for name, value in locked.items():
        if not model.existJointName(name):
            continue  # lock_joints names the valid joints
        j = model.getJointId(name)
        if model.joints[j].nq != 1:
            continue  # continuous: any angle
        iq = model.idx_qs[j]
        given = overrides.get(name, {})
        lo = float(given.get("lower", model.lowerPositionLimit[iq]))
        hi = float(given.get("upper", model.upperPositionLimit[iq]))
        v = float(value)
        if math.isfinite(v) and not lo <= v <= hi:
            raise ConfigError(
                f"{option('lock', f'{name}={v:g}')}: {v:g} is outside the limits "
                f"[{lo:g}, {hi:g}] of joint '{name}'; lock it within them"
            )


def _check_overrides(overrides: Mapping[str, Mapping[str, float]]) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    for joint, values in overrides.items():
        for quantity, value in values.items():
            if quantity not in LIMIT_QUANTITIES:
                raise UnknownName("limit quantity", quantity, LIMIT_QUANTITIES)
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise ConfigError(
                    f"limit override {joint}.{quantity} = {value!r} is not a number"
                ) from None
            if math.isnan(v) or (quantity in ("velocity", "effort") and v <= 0):
                raise ConfigError(
                    f"limit override {joint}.{quantity} = {value!r} must be a positive number"
                )
            out.setdefault(joint, {})[quantity] = v
    return out


def _selection(
    chain: str | None,
    srdf: str | os.PathLike | None,
    group: str | None,
    frame: str | None,
    model: pin.Model,
) -> tuple[Callable[[pin.Model], Iterable[str]] | None, str | None]:
    """The joints to keep (as a function of the model) and the default frame of a
    ``chain`` or an SRDF ``group``."""
    if chain is not None and (srdf is not None or group is not None):
        raise ConfigError(f"give {option('chain')} or {option('srdf')}/{option('group')}, not both")
    if chain is not None:
        root, sep, tip = str(chain).partition("..")
        if not sep or not root or not tip:
            raise ConfigError(
                f"{option('chain')} {chain!r}: expected ROOT_LINK..TIP_FRAME, for example "
                "left_arm_mount..left_gripper"
            )
        names = chain_joints(model, root, tip)
        return (lambda m: names), frame or tip
    if (srdf is None) != (group is None):
        raise ConfigError(f"{option('srdf')} and {option('group')} go together; give both")
    if srdf is None:
        return None, frame
    from planner.model.srdf import read_group

    chosen = read_group(srdf, str(group), model)
    return (lambda m: chosen.joints), frame or chosen.tip


MIN_VELOCITY_LIMIT = 1e-6
"""[rad/s or m/s] a smaller velocity limit allows no motion at all (``1e-300`` was
blamed on the gains)."""


def _collect_limits(
    model: pin.Model,
    joint_types: Mapping[str, str],
    overrides: Mapping[str, Mapping[str, float]],
) -> JointLimits:
    names, lower, upper, vel, eff = [], [], [], [], []
    problems: list = []
    for j in range(1, model.njoints):
        joint = model.joints[j]
        name = model.names[j]
        if joint.nv != 1:
            kind = joint.shortname().replace("JointModel", "")
            if kind in ("FreeFlyer", "Planar"):
                raise FloatingBaseError(name, kind)
            raise ConfigError(
                f"joint '{name}' ({kind}) has {joint.nv} DOF: only 1-DOF joints "
                f"are supported; lock it with {option('lock', f'{name}=VALUE')}"
            )
        iv, iq = model.idx_vs[j], model.idx_qs[j]
        o = overrides.get(name, {})
        v = o.get("velocity", float(model.velocityLimit[iv]))
        e = o.get("effort", float(model.effortLimit[iv]))
        for quantity, value in (("velocity", v), ("effort", e)):
            if not (math.isfinite(value) and value > 0):
                problems.append((name, [quantity], value))
            elif quantity == "velocity" and value < MIN_VELOCITY_LIMIT:
                problems.append((name, [quantity], f"{value:g}, below the smallest usable "
                                 f"{MIN_VELOCITY_LIMIT:g}"))
        if joint.nq == 2:
            lo, hi = -math.inf, math.inf
        else:
            lo = o.get("lower", float(model.lowerPositionLimit[iq]))
            hi = o.get("upper", float(model.upperPositionLimit[iq]))
            if not lo < hi:
                problems.append((name, ["lower", "upper"], f"an empty range [{lo:g}, {hi:g}]"))
        names.append(name)
        lower.append(lo)
        upper.append(hi)
        vel.append(v)
        eff.append(e)
    MissingLimit.raise_all(problems)
    if not names:
        raise ConfigError("the robot has no movable joint left")
    return JointLimits(tuple(names), np.array(lower), np.array(upper), np.array(vel), np.array(eff))


