"""Reading a URDF for Pinocchio: the file read within its budget, checked by yourdfpy for
readable errors, missing limit attributes completed and inertials checked, and the
Pinocchio model built with urdfdom's own messages captured."""

from __future__ import annotations

import contextlib
import io
import logging
import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping
from pathlib import Path

import pinocchio as pin

from planner.core.exceptions import (
    ConfigError,
    FloatingBaseError,
    MissingLimit,
    URDFError,
    option,
)

SUPPORTED_JOINTS = {"revolute", "continuous", "prismatic", "fixed"}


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
        if exc.kind == "missing":
            from planner.model.registry import missing_urdf_advice

            reason = missing_urdf_advice(path) or reason
        raise URDFError(path, reason) from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise URDFError(path, f"cannot read it as UTF-8 text ({exc})") from None


ALL_JOINTS = "*"  # a limit override for every movable joint: --limit '*.effort=VALUE'


MOVABLE_JOINTS = ("revolute", "prismatic", "continuous")


def expand_all_joints(
    overrides: Mapping[str, Mapping[str, float]], movable: Iterable[str]
) -> dict[str, dict[str, float]]:
    """The ``*`` entry applied to every joint of ``movable``; a joint's own entry wins."""
    common = dict(overrides.get(ALL_JOINTS, {}))
    out = {name: dict(common) for name in movable} if common else {}
    for joint, values in overrides.items():
        if joint != ALL_JOINTS:
            out[joint] = {**out.get(joint, {}), **values}
    return out


def prepare_xml(
    path: str, text: str, overrides: Mapping[str, Mapping[str, float]], allow_floating: bool
) -> tuple[str, str, dict[str, str], dict[str, str], MissingLimit | None]:
    """Check the URDF's structure and patch missing ``<limit>`` tags from overrides.

    Returns the XML text, the robot name, the type of every joint and the joint each
    ``<mimic>`` joint follows.
    """
    from planner.core.shape import ShapeError, check_xml

    try:  # depth and element count first: ET and urdfdom walk the tree recursively
        check_xml(text)
    except ShapeError as exc:
        raise URDFError(path, str(exc)) from None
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
    _check_joint_frames(path, root)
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
        parent_tag = joint.find("parent")
        if parent_tag is not None and child is not None and (
            parent_tag.get("link") == child.get("link")
        ):
            raise URDFError(
                path,
                f"joint '{name}' makes link '{child.get('link')}' its own parent: a "
                "kinematic cycle; give the joint another parent or child link",
            )
        if kind in ("floating", "planar") and not allow_floating:
            raise FloatingBaseError(name, kind)
        if kind not in SUPPORTED_JOINTS | {"floating", "planar"}:
            raise URDFError(path, f"joint '{name}' has unknown type '{kind}'")
        mimic = joint.find("mimic")
        if mimic is not None:
            mimics[name] = str(mimic.get("joint"))
        given = {**overrides.get(ALL_JOINTS, {}), **overrides.get(name, {})}
        problems += _complete_limit_tag(joint, name, kind, given)
    pending = _pending_limits(root, problems)
    roots = links - set(parent_joint)
    if len(roots) != 1:
        raise URDFError(path, f"expected one root link, found {sorted(map(str, roots))}")
    _check_connected(path, root, next(iter(roots)), links)
    xml = ET.tostring(root, encoding="unicode")
    return xml, root.get("name") or Path(path).stem, joint_types, mimics, pending


def _check_connected(path: str, root: ET.Element, base: str, links: set) -> None:
    """Every link hangs from the root link: links in a loop of joints (a -> b -> a)
    are not, and Pinocchio would drop them without a word (then: "unknown frame")."""
    children: dict = {}
    for joint in root.findall("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is not None and child is not None:
            children.setdefault(parent.get("link"), []).append(child.get("link"))
    reached, stack = {base}, [base]
    while stack:
        for child in children.get(stack.pop(), []):
            if child not in reached:
                reached.add(child)
                stack.append(child)
    loose = sorted(str(n) for n in links - reached)
    if loose:
        shown = ", ".join(f"'{n}'" for n in loose[:5]) + (", ..." if len(loose) > 5 else "")
        raise URDFError(
            path,
            f"link{'s' if len(loose) > 1 else ''} {shown} cannot be reached from the root "
            f"link '{base}': {'their' if len(loose) > 1 else 'its'} joints form a "
            "kinematic cycle; make each link the child of one joint on a path from the root",
        )


PLACEHOLDER_LIMIT = "1.0"  # lets Pinocchio build a model whose limits are still reported


def _pending_limits(
    root: ET.Element, problems: list[tuple[str, list[str], float | None]]
) -> MissingLimit | None:
    """The :class:`MissingLimit` of every limit still missing or unusable, with placeholder
    values written into the XML so the model can be built and its dynamics checked too:
    the caller reports both in one message before anything uses a limit."""
    if not problems:
        return None
    by_name = {j.get("name"): j for j in root.iter("joint")}
    for name, quantities, _ in problems:
        limit = by_name[name].find("limit")
        if limit is None:
            limit = ET.SubElement(by_name[name], "limit")
        for q in quantities:
            limit.set(q, {"lower": "-1.0", "upper": PLACEHOLDER_LIMIT}.get(q, PLACEHOLDER_LIMIT))
        for q in ("lower", "upper", "velocity", "effort"):  # what urdfdom requires
            if q not in limit.attrib and (q in ("velocity", "effort")
                                          or by_name[name].get("type") != "continuous"):
                limit.set(q, "-1.0" if q == "lower" else PLACEHOLDER_LIMIT)
    (joint, quantities, value), *more = problems
    return MissingLimit(joint, list(quantities), value, more)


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
            if not math.isfinite(m) or m < 0 or m > MAX_INERTIA:
                raise URDFError(
                    path,
                    f"link '{name}' has mass {raw!r}; give a finite mass from 0 to "
                    f"{MAX_INERTIA:g} [kg] in its <inertial><mass value=...>",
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
        if tensor is not None:
            _check_inertia_tensor(path, str(name), tensor.attrib)


MAX_OFFSET = 1e6
"""[m] an ``<origin xyz>`` beyond it is no arm (and squared, it overflows)."""

PSD_SLACK = 1e-6
"""[kg m^2] how far below zero the smallest eigenvalue of an inertia tensor may be."""

MAX_INERTIA = 1e9
"""[kg m^2] a moment of inertia (or a mass in [kg]) beyond it is no arm."""


def _numbers(text: str | None) -> list[float] | None:
    try:
        return [float(x) for x in (text or "").split()]
    except ValueError:
        return None


def _check_joint_frames(path: str, root: ET.Element) -> None:
    """A zero, huge or non-finite joint axis and a huge joint origin are refused, naming
    the joint (Pinocchio would build a joint that moves nothing, and the planner then
    said "moves no mass")."""
    for joint in root.findall("joint"):
        name = joint.get("name") or "?"
        axis = joint.find("axis")
        if axis is not None and joint.get("type") in MOVABLE_JOINTS:
            v = _numbers(axis.get("xyz"))
            norm = math.sqrt(sum(x * x for x in v)) if v and len(v) == 3 else math.nan
            if not 1e-6 <= norm <= 1e6:
                raise URDFError(
                    path,
                    f"joint '{name}': <axis xyz={axis.get('xyz')!r}> is not a usable "
                    "direction (zero, huge or not 3 finite numbers); give a unit vector "
                    "such as \"0 0 1\"",
                )
        origin = joint.find("origin")
        if origin is not None:
            v = _numbers(origin.get("xyz"))
            if v is not None and not all(math.isfinite(x) and abs(x) <= MAX_OFFSET for x in v):
                raise URDFError(
                    path,
                    f"joint '{name}': <origin xyz={origin.get('xyz')!r}> is beyond "
                    f"{MAX_OFFSET:g} m or not finite; give the offset in metres",
                )


def _check_inertia_tensor(path: str, name: str, attrib: Mapping[str, str]) -> None:
    """A negative moment (``izz="-0.125"``) or a tensor that is not positive
    semi-definite is no rigid body: Pinocchio would simulate it, and the dynamics (and
    the messages that follow) would be nonsense."""
    import numpy as np

    v = {k: float(attrib.get(k, 0.0)) for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")}
    for key, value in v.items():
        if abs(value) > MAX_INERTIA:
            raise URDFError(
                path,
                f"link '{name}': inertia {key}={attrib.get(key)!r} is beyond {MAX_INERTIA:g} "
                "kg m^2, no arm's; give it in kg m^2 in its <inertial><inertia>",
            )
    for key in ("ixx", "iyy", "izz"):
        if v[key] < -PSD_SLACK:  # iCub's -5.4e-20 is rounding, not a negative moment
            raise URDFError(
                path,
                f"link '{name}': inertia {key}={attrib.get(key)!r} is negative; a moment of "
                "inertia is >= 0 [kg m^2], fix its <inertial><inertia>",
            )
    tensor = np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]],
                       [v["ixz"], v["iyz"], v["izz"]]])
    eig = np.linalg.eigvalsh(tensor)
    # vendors' tiny links are often slightly off (TIAGo's antenna: -3.5e-08 kg m^2),
    # which does not matter to the dynamics; a tensor off by more is refused
    if eig[0] < -max(1e-6 * abs(eig[-1]), PSD_SLACK):
        raise URDFError(
            path,
            f"link '{name}': its inertia tensor is not positive semi-definite (eigenvalues "
            f"{', '.join(f'{e:.3g}' for e in eig)} [kg m^2]); the products ixy, ixz, iyz "
            "are too large for the moments: fix its <inertial><inertia>",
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


def build_pinocchio_model(path: str, xml: str) -> pin.Model:
    err = io.StringIO()
    try:
        with capture_fd2(err):
            return pin.buildModelFromXML(xml)
    except ValueError:
        detail = " ".join(err.getvalue().split())
    _validate_with_yourdfpy(path, xml)  # as patched with the limit overrides
    raise URDFError(path, detail or "Pinocchio rejected it")


@contextlib.contextmanager
def capture_fd2(sink: io.StringIO):
    """Capture what C++ code (urdfdom) writes to file descriptor 2 (its "Error: ...
    .cpp" lines must not reach the terminal: the planner says what matters itself)."""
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
