"""Robot model: a URDF loaded into Pinocchio, with its joint limits and end-effector frame.

The URDF is read twice: by yourdfpy, which gives readable errors and the raw ``<limit>``
tags, and by Pinocchio, which supplies the dynamics. Joint coordinates that users see
(start configurations, time series, limits) are given per degree of freedom: one angle
in [rad] or one displacement in [m] for each revolute, continuous or prismatic joint.
A continuous joint has nq = 2 (cos, sin) and nv = 1 inside Pinocchio.
"""

from __future__ import annotations

import contextlib
import io
import logging
import math
import os
import threading
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from planner.core.exceptions import (
    ConfigError,
    FloatingBaseError,
    MissingLimit,
    NotWithinLimits,
    UnknownName,
    URDFError,
    option,
)

LIMIT_QUANTITIES = ("lower", "upper", "velocity", "effort")
_SUPPORTED_JOINTS = {"revolute", "continuous", "prismatic", "fixed"}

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
    data: pin.Data = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.data = self.model.createData()
        self._continuous = np.array(
            [self.model.joints[j].nq == 2 for j in self._dof_joint_ids()], dtype=bool
        )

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

        Raises:
            URDFError, FloatingBaseError, MissingLimit, UnknownName, ConfigError.
        """
        path = str(path)
        text = read_urdf_text(path)
        overrides = _check_overrides(limit_overrides or {})
        xml, robot_name, joint_types, mimics = _prepare_xml(
            path, text, overrides, allow_floating
        )
        overrides = _expand_all_joints(
            overrides, [n for n, k in joint_types.items() if k in _MOVABLE]
        )
        full_model = _build_pinocchio_model(path, xml)
        pkg = list(package_dirs or [])
        pkg.append(str(Path(path).resolve().parent))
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
        overrides = _expand_all_joints(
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
    ) -> RobotModel:
        for unknown in set(overrides) - set(joint_types):
            raise UnknownName("joint in a limit override", unknown, list(joint_types))
        if keep is not None:
            locked = {**locks_outside(full_model, keep(full_model), overrides), **locked}
        model, lock_ids, q_ref = _lock_joints(full_model, locked)
        frame_name, frame_id = _resolve_frame(model, frame)
        moving = _ancestors(model, model.frames[frame_id].parentJoint)
        idle = locks_outside(model, moving, overrides)
        if idle:
            locked = {**locked, **idle}
            model, lock_ids, q_ref = _lock_joints(full_model, locked)
            frame_id = _frame_index(model, frame_name)
        for joint, mimicked in (mimics or {}).items():
            if model.existJointName(joint):
                raise ConfigError(
                    f"joint '{joint}' mimics joint '{mimicked}' (<mimic>), which Pinocchio "
                    f"ignores, and it moves frame '{frame_name}'; lock it with "
                    f"{option('lock', f'{joint}=VALUE')} or remove the <mimic> tag"
                )
        limits = _collect_limits(model, joint_types, overrides)
        _check_inertia(model, path or name)
        base_name, base_placement = _resolve_base(model, base_frame)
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
        for k, j in enumerate(self._dof_joint_ids()):
            iq = self.model.idx_qs[j]
            if self.model.joints[j].nq == 2:
                q[iq] = math.cos(values[k])
                q[iq + 1] = math.sin(values[k])
            else:
                q[iq] = values[k]
        return q

    def dofs_from_q(self, q: np.ndarray) -> np.ndarray:
        """One value per degree of freedom from a Pinocchio configuration (or a batch
        of configurations stacked along the first axis)."""
        q = np.asarray(q, dtype=float)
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
        """Placement of the end-effector frame in the base frame (safe to call from the
        threads of the compiled backend: another thread's call cannot come between the
        forward kinematics and the read of ``data``)."""
        with _DATA_LOCK:
            pin.framesForwardKinematics(self.model, self.data, q)
            return self.base_placement.actInv(self.data.oMf[self.frame_id])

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


def read_urdf_text(path: str) -> str:
    """The text of a URDF file, checked to be a regular file of at most
    :data:`planner.core.budget.MAX_URDF_BYTES` before any read (a pipe never blocks).

    Raises:
        URDFError: missing, a folder, a device, pipe or socket, too large, or not UTF-8.
    """
    from planner.core.budget import MAX_URDF_BYTES
    from planner.core.io import InputFileError, read_input_file

    try:
        data = read_input_file(path, MAX_URDF_BYTES)
    except InputFileError as exc:
        reason = "this is a folder, not a URDF file" if exc.kind == "folder" else exc.reason
        raise URDFError(path, reason) from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise URDFError(path, f"cannot read it as UTF-8 text ({exc})") from None


ALL_JOINTS = "*"  # a limit override for every movable joint: --limit '*.effort=VALUE'
_MOVABLE = ("revolute", "prismatic", "continuous")


def _expand_all_joints(
    overrides: Mapping[str, Mapping[str, float]], movable: Iterable[str]
) -> dict[str, dict[str, float]]:
    """The ``*`` entry applied to every joint of ``movable``; a joint's own entry wins."""
    common = dict(overrides.get(ALL_JOINTS, {}))
    out = {name: dict(common) for name in movable} if common else {}
    for joint, values in overrides.items():
        if joint != ALL_JOINTS:
            out[joint] = {**out.get(joint, {}), **values}
    return out


def _prepare_xml(
    path: str, text: str, overrides: Mapping[str, Mapping[str, float]], allow_floating: bool
) -> tuple[str, str, dict[str, str], dict[str, str]]:
    """Check the URDF's structure and patch missing ``<limit>`` tags from overrides.

    Returns the XML text, the robot name, the type of every joint and the joint each
    ``<mimic>`` joint follows.
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise URDFError(path, f"not well-formed XML ({exc})") from None
    if root.tag != "robot":
        raise URDFError(path, f"the root element is <{root.tag}>, a URDF needs <robot>")
    links = {e.get("name") for e in root.findall("link")}
    if not links:
        raise URDFError(path, "it has no <link> elements")
    _check_inertials(path, root)
    joint_types: dict[str, str] = {}
    parent_joint: dict[str, str] = {}
    mimics: dict[str, str] = {}
    problems: list = []
    for joint in root.findall("joint"):
        name = joint.get("name") or "?"
        kind = joint.get("type") or "?"
        joint_types[name] = kind
        child = joint.find("child")
        if child is not None:
            link = child.get("link")
            if link in parent_joint:
                raise URDFError(
                    path,
                    f"link '{link}' has two parents (joints '{parent_joint[link]}' and "
                    f"'{name}'): a closed kinematic loop, which this planner cannot simulate; "
                    "remove one of the joints",
                )
            parent_joint[str(link)] = name
        for end in ("parent", "child"):
            tag = joint.find(end)
            if tag is not None and tag.get("link") not in links:
                raise URDFError(
                    path, f"joint '{name}' names an unknown {end} link {tag.get('link')!r}"
                )
        if kind in ("floating", "planar") and not allow_floating:
            raise FloatingBaseError(name, kind)
        if kind not in _SUPPORTED_JOINTS | {"floating", "planar"}:
            raise URDFError(path, f"joint '{name}' has unknown type '{kind}'")
        mimic = joint.find("mimic")
        if mimic is not None:
            mimics[name] = str(mimic.get("joint"))
        given = {**overrides.get(ALL_JOINTS, {}), **overrides.get(name, {})}
        problems += _complete_limit_tag(joint, name, kind, given)
    MissingLimit.raise_all(problems)
    roots = links - set(parent_joint)
    if len(roots) != 1:
        raise URDFError(path, f"expected one root link, found {sorted(map(str, roots))}")
    xml = ET.tostring(root, encoding="unicode")
    return xml, root.get("name") or Path(path).stem, joint_types, mimics


def _complete_limit_tag(
    joint: ET.Element, name: str, kind: str, given: Mapping[str, float]
) -> list[tuple[str, list[str], float | None]]:
    """Fill a joint's missing ``<limit>`` values from the overrides ``given``, and return
    the values still missing or unusable as (joint, quantities, value) for
    :class:`MissingLimit` (urdfdom's own error for a ``<limit>`` without effort or velocity
    does not say how to fix it, and Pinocchio rejects a negative one without saying
    which)."""
    if kind not in ("revolute", "prismatic", "continuous"):
        return []
    problems: list[tuple[str, list[str], float | None]] = []
    limit = joint.find("limit")
    for q in ("velocity", "effort"):
        raw = None if limit is None else limit.get(q)
        if raw is None:
            continue
        if q in given:
            limit.set(q, repr(float(given[q])))
            continue
        try:
            value = float(raw)
        except ValueError:
            raise ConfigError(
                f"joint '{name}': <limit {q}=\"{raw}\"> is not a number; fix the URDF "
                f"or give {option('limit', f'{name}.{q}=VALUE')}"
            ) from None
        if value < 0 or math.isnan(value):
            problems.append((name, [q], value))
    if limit is not None or kind == "continuous":
        needed = ("velocity", "effort")
    else:
        needed = ("lower", "upper", "velocity", "effort")
    present = {} if limit is None else limit.attrib
    missing = [q for q in needed if q not in present and q not in given]
    if missing or problems:
        return problems + ([(name, missing, None)] if missing else [])
    if limit is None:
        limit = ET.SubElement(joint, "limit")
    for q in needed:
        if q not in present:
            limit.set(q, repr(float(given[q])))
    return []


def _check_inertials(path: str, root: ET.Element) -> None:
    """Refuse what urdfdom lets through: a NaN, infinite or negative mass (NaN becomes 0)
    and non-finite inertia values, naming the link."""
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        name = link.get("name")
        mass = inertial.find("mass")
        raw = None if mass is None else mass.get("value")
        if raw is not None:
            try:
                m = float(raw)
            except ValueError:
                m = math.nan
            if not math.isfinite(m) or m < 0:
                raise URDFError(
                    path,
                    f"link '{name}' has mass {raw!r}; give a finite mass >= 0 [kg] in its "
                    "<inertial><mass value=...>",
                )
        tensor = inertial.find("inertia")
        for key, raw in ({} if tensor is None else tensor.attrib).items():
            try:
                finite = math.isfinite(float(raw))
            except ValueError:
                finite = False
            if not finite:
                raise URDFError(
                    path, f"link '{name}': inertia {key}={raw!r} is not a finite number [kg m^2]"
                )


def _validate_with_yourdfpy(path: str, text: str) -> None:
    """Raise :class:`URDFError` with yourdfpy's reading of a file Pinocchio rejected
    (imported only then: yourdfpy and trimesh take most of a second to import)."""
    import yourdfpy

    log = logging.getLogger("yourdfpy")
    level = log.level
    log.setLevel(logging.CRITICAL)
    try:
        with contextlib.redirect_stderr(io.StringIO()):
            urdf = yourdfpy.URDF.load(
                io.BytesIO(text.encode("utf-8")), build_scene_graph=False, load_meshes=False
            )
    except Exception as exc:  # yourdfpy raises assorted types for broken files
        raise URDFError(path, f"invalid robot description ({exc})") from None
    finally:
        log.setLevel(level)
    for joint in urdf.robot.joints:
        if joint.parent not in urdf.link_map or joint.child not in urdf.link_map:
            raise URDFError(
                path,
                f"joint '{joint.name}' connects unknown link(s) {joint.parent!r} -> "
                f"{joint.child!r}",
            )


def _build_pinocchio_model(path: str, xml: str) -> pin.Model:
    err = io.StringIO()
    try:
        with _capture_fd2(err):
            return pin.buildModelFromXML(xml)
    except ValueError:
        detail = " ".join(err.getvalue().split())
    _validate_with_yourdfpy(path, xml)  # as patched with the limit overrides
    raise URDFError(path, detail or "Pinocchio rejected it")


@contextlib.contextmanager
def _capture_fd2(sink: io.StringIO):
    """Capture what C++ code (urdfdom) writes to file descriptor 2."""
    import tempfile

    try:
        saved = os.dup(2)
    except OSError:
        yield
        return
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            sink.write(tmp.read().decode(errors="replace"))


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


def locks_outside(
    model: pin.Model, keep: Iterable[str], overrides: Mapping[str, Mapping[str, float]]
) -> dict[str, float]:
    """Every movable joint not in ``keep``, with the value it is locked at: 0, or
    mid-range where 0 is outside its (overridden) position limits."""
    keep = set(keep)
    out = {}
    for j in range(1, model.njoints):
        name = model.names[j]
        if name in keep or model.joints[j].nv != 1:
            continue
        value = 0.0
        if model.joints[j].nq == 1:
            iq = model.idx_qs[j]
            lo = overrides.get(name, {}).get("lower", float(model.lowerPositionLimit[iq]))
            hi = overrides.get(name, {}).get("upper", float(model.upperPositionLimit[iq]))
            if math.isfinite(lo) and math.isfinite(hi) and not lo <= 0.0 <= hi:
                value = 0.5 * (lo + hi)
        out[name] = value
    return out


def _ancestors(model: pin.Model, joint: int) -> list[str]:
    names = []
    while joint > 0:
        names.append(model.names[joint])
        joint = model.parents[joint]
    return names


def find_frame(model: pin.Model, name: str) -> pin.Frame:
    """The link (or fixed frame) called ``name``.

    Raises:
        UnknownName: no such link or frame.
    """
    for frame in model.frames:
        if frame.name == name and frame.type in (pin.BODY, pin.OP_FRAME, pin.FIXED_JOINT):
            return frame
    raise UnknownName("link", name, [f.name for f in model.frames if f.type == pin.BODY])


def chain_joints(model: pin.Model, root: str, tip: str) -> list[str]:
    """Movable joints between link ``root`` and frame ``tip``, root side first.

    Raises:
        UnknownName: a name that is not a link or frame of the model.
        ConfigError: ``tip`` is not below ``root``.
    """
    top = find_frame(model, root).parentJoint
    j = find_frame(model, tip).parentJoint
    path = []
    while j > 0 and j != top:
        path.append(j)
        j = model.parents[j]
    if j != top:
        raise ConfigError(f"frame '{tip}' is not below link '{root}'; no chain joins them")
    return [model.names[k] for k in reversed(path)]


def _check_inertia(model: pin.Model, source: str) -> None:
    """Refuse a model whose joint-space inertia M(q) is singular at the neutral
    configuration (a joint that moves no mass, such as a zero-mass last link): ABA would
    divide by zero and every run would diverge."""
    data = model.createData()
    with np.errstate(all="ignore"):
        M = pin.crba(model, data, pin.neutral(model))
    M = np.triu(M) + np.triu(M, 1).T
    diag = np.diag(M)
    scale = max(1.0, float(np.max(np.abs(diag)))) if diag.size else 1.0
    dof = [j for j in range(1, model.njoints) if model.joints[j].nv == 1]
    for k, j in enumerate(dof):
        if not diag[k] > 1e-12 * scale:
            child = [f.name for f in model.frames if f.parentJoint == j and f.type == pin.BODY]
            link = f" (link '{child[0]}' and the links after it)" if child else ""
            raise URDFError(
                source,
                f"joint '{model.names[j]}' moves no mass{link}: zero mass or inertia about "
                "its axis makes the dynamics singular; give those links an <inertial> with "
                "positive mass and inertia, or lock the joint",
            )
    if diag.size and not np.linalg.eigvalsh(M)[0] > 1e-12 * scale:
        raise URDFError(
            source,
            "the joint-space inertia matrix is singular at the neutral configuration; give "
            "every moving link positive mass and inertia",
        )


def _lock_joints(
    model: pin.Model, locked: Mapping[str, float]
) -> tuple[pin.Model, list[int], np.ndarray | None]:
    if not locked:
        return model, [], None
    names = [model.names[j] for j in range(1, model.njoints)]
    q_ref = pin.neutral(model)
    ids = []
    for name, value in locked.items():
        if not model.existJointName(name):
            raise UnknownName("joint to lock", name, names)
        j = model.getJointId(name)
        joint = model.joints[j]
        iq = model.idx_qs[j]
        if joint.nq == 2:
            q_ref[iq], q_ref[iq + 1] = math.cos(value), math.sin(value)
        elif joint.nq == 1:
            q_ref[iq] = float(value)
        else:
            raise ConfigError(f"cannot lock joint '{name}': only 1-DOF joints can be locked")
        ids.append(j)
    reduced = _reduce(model, ids, q_ref)
    return reduced, ids, q_ref


_CLASH = "@link"


def _reduce(model: pin.Model, ids: list[int], q_ref: np.ndarray) -> pin.Model:
    """``pinocchio.buildReducedModel``, also when a link and a joint share a name (its
    frame lookup by name then fails): such links are renamed for the call only."""
    joints = set(model.names)
    clash = [i for i, f in enumerate(model.frames) if f.type != pin.FrameType.JOINT
             and f.name in joints]
    if not clash:
        return pin.buildReducedModel(model, ids, q_ref)
    work = model.copy()
    for i in clash:
        frame = work.frames[i]
        frame.name += _CLASH
        work.frames[i] = frame
    reduced = pin.buildReducedModel(work, ids, q_ref)
    for i, frame in enumerate(reduced.frames):
        if frame.name.endswith(_CLASH):
            frame.name = frame.name[: -len(_CLASH)]
            reduced.frames[i] = frame
    return reduced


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


def tip_frame(model: pin.Model) -> int:
    """Index of the frame at the tip of the kinematic chain.

    The tip is the last body or fixed frame attached to the deepest joint. Where the
    deepest joints are the fingers of one gripper (siblings on one parent joint), the tip
    is the single frame on the palm with nothing below it (a tool point). Any other tree
    with several branches of the same depth has no unique tip: :class:`ConfigError`.
    """
    leaves = set(range(1, model.njoints)) - {model.parents[j] for j in range(1, model.njoints)}
    if not leaves:
        raise ConfigError("the robot has no movable joint")
    deepest = max(_frame_depth_joint(model, j) for j in leaves)
    tips = [j for j in leaves if _frame_depth_joint(model, j) == deepest]
    candidates = [
        i
        for i, f in enumerate(model.frames)
        if f.parentJoint in tips and f.type in (pin.FrameType.BODY, pin.FrameType.OP_FRAME)
    ]
    if len({model.frames[i].parentJoint for i in candidates}) > 1:
        palm = _gripper_palm_frame(model, tips)
        if palm is not None:
            return palm
        names = sorted(model.frames[i].name for i in candidates)
        raise ConfigError(
            f"the kinematic tree has {len(tips)} branches of equal depth; "
            f"choose the end effector with {option('frame')} (for example {', '.join(names[:6])})"
        )
    if not candidates:
        return max(i for i, f in enumerate(model.frames) if f.parentJoint in tips)
    return max(candidates)


def _gripper_palm_frame(model: pin.Model, tips: list[int]) -> int | None:
    """The end effector of a gripper: when the deepest joints are siblings (fingers on one
    parent joint, the palm), the frame on the palm that nothing hangs below (a tool point
    such as ``tcp``), the farthest from the palm's joint if there are several (a sensor
    frame sits nearer the flange); None when there is none or two tie within 1 mm."""
    parents = {model.parents[j] for j in tips}
    if len(parents) != 1:
        return None
    palm = parents.pop()
    if palm == 0:
        return None
    has_child = {f.parentFrame for f in model.frames}
    leaves = [
        i for i, f in enumerate(model.frames)
        if f.parentJoint == palm and i not in has_child
        and f.type in (pin.FrameType.BODY, pin.FrameType.OP_FRAME)
    ]
    if not leaves:
        return None
    reach = sorted(((float(np.linalg.norm(model.frames[i].placement.translation)), i)
                    for i in leaves), reverse=True)
    if len(reach) > 1 and reach[0][0] - reach[1][0] < 1e-3:
        return None
    return reach[0][1]


def _frame_depth_joint(model: pin.Model, j: int) -> int:
    depth = 0
    while j > 0:
        depth += 1
        j = model.parents[j]
    return depth


def _resolve_frame(model: pin.Model, frame: str | None) -> tuple[str, int]:
    if frame is None:
        fid = tip_frame(model)
        return model.frames[fid].name, fid
    names = [f.name for f in model.frames]
    if frame not in names:
        raise UnknownName("frame", frame, names)
    return frame, _frame_index(model, frame)


def _frame_index(model: pin.Model, name: str) -> int:
    """Index of the frame ``name``; where a link and a joint share it, the link's."""
    matches = [i for i, f in enumerate(model.frames) if f.name == name]
    links = [i for i in matches if model.frames[i].type in (pin.BODY, pin.OP_FRAME)]
    return (links or matches)[0]


def _resolve_base(model: pin.Model, base_frame: str | None) -> tuple[str, pin.SE3]:
    if base_frame in (None, "world", "universe"):
        return "world", pin.SE3.Identity()
    names = [f.name for f in model.frames]
    if base_frame not in names:
        raise UnknownName("base frame", base_frame, ["world", *names])
    fid = names.index(base_frame)
    if model.frames[fid].parentJoint != 0:
        fixed = [f.name for f in model.frames if f.parentJoint == 0]
        raise ConfigError(
            f"base frame '{base_frame}' moves with joint "
            f"'{model.names[model.frames[fid].parentJoint]}'; pick a frame fixed to the "
            f"world: {', '.join(['world', *fixed])}"
        )
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    return base_frame, data.oMf[fid].copy()
