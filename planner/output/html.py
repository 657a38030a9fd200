"""Standalone animated meshcat page of a plan's simulated motion.

The page is one HTML file that opens from ``file://`` with no server and no network: it
holds meshcat's JavaScript viewer and the scene (robot geometry, a
``meshcat.animation.Animation`` of the *simulated* joint motion, the reference and the
simulated end-effector paths, the camera). The scene is built with meshcat's own Python
API (:class:`meshcat.Visualizer`) on a window object that keeps the commands in memory
instead of sending them to a server, so no port is opened and no process is started.

The robot geometry comes from Pinocchio's ``GeometryModel`` of the URDF (visual or
collision elements), reduced like the kinematic model when joints are locked. Primitives
(box, cylinder, sphere, capsule, cone, ellipsoid) keep their URDF colours; meshes (STL,
Collada, OBJ) are embedded from their files. A mesh that cannot be found or read is left
out with a warning. See ``docs/visualisation.md``.

Opening ``page.html#t=1.2`` freezes the animation at t = 1.2 s of the motion.
"""

from __future__ import annotations

import base64
import json
import logging
import math
import os
import re
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from html import escape
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from planner.core.exceptions import ConfigError, option
from planner.core.io import atomic_write_text
from planner.reference.polynomial import ORDER_NAMES

if TYPE_CHECKING:
    from planner.model.robot import RobotModel
    from planner.output.result import PlanResult

logger = logging.getLogger(__name__)

GEOMETRY_KINDS = ("visual", "collision")
# With geometry=None, visual meshes larger than this in total are replaced by lighter
# collision meshes (UR5: 6.7 MB of Collada visuals against 0.27 MB of STL collisions).
LEAN_MESH_BYTES = 2_000_000
FPS = 30.0
MAX_FRAMES = 1800
MAX_PATH_POINTS = 600
FOV_DEG = 75.0  # vertical field of view of meshcat's default camera
ASPECT = 1.45  # shape of the 3-D view the camera is framed for (800 x 600 window less
# the control bar: 1.49); wider windows add room at the sides
BACKGROUND = (0.97, 0.97, 0.96)  # near white: the URDF and Collada colours stand out
REFERENCE_RGB = 0xC2188F
ACTUAL_RGB = 0x1F1F1F
GRID_RGB = 0xD2D4D8  # faint against the background
DEFAULT_RGBA = (0.55, 0.58, 0.62, 1.0)  # no colour in the URDF or the mesh: mid grey
PATH_RADIUS = 0.004  # path tubes, as a fraction of the scene's diagonal
FILL = 0.9  # the camera frames the swept volume in this fraction of the view
BAR_PX = 64  # height of the page's control bar below the 3-D view


@dataclass(frozen=True)
class Motion:
    """What the page animates.

    Attributes:
        t: sample times in [s], increasing, starting at 0.
        q: joint values per DOF at those times in [rad] or [m], shape (len(t), nv).
        reference: reference end-effector positions in the world frame in [m], (n, 3).
        caption: one line shown on the page.
        t_f: end of the reference motion in [s]; the rest is the settle phase.
        active: the active constraint, as text for the page.
        active_time: when the active constraint peaks in [s].
    """

    t: np.ndarray
    q: np.ndarray
    reference: np.ndarray
    caption: str = ""
    t_f: float | None = None
    active: str = ""
    active_time: float | None = None

    @classmethod
    def from_result(cls, result: PlanResult) -> Motion:
        """The recorded closed-loop motion of a plan and its polynomial reference."""
        problem = result.plan.problem
        robot = problem.robot
        ro = result.rollout
        n = min(MAX_PATH_POINTS, max(2, int(math.ceil(result.t_f * FPS * 4)) + 1))
        dt = result.t_f / (n - 1)
        p_base, _, _ = result.reference().sample(dt, n)
        R, p = robot.base_placement.rotation, robot.base_placement.translation
        order = ORDER_NAMES.get(problem.order, f"order {problem.order}")
        caption = f"{robot.name}: T_f = {result.t_f:.4f} s, {order} reference"
        a = result.active
        active = f"{a.joint} {a.quantity}, margin {100 * a.margin:.3g} % at t = {a.time:.3f} s"
        at = float(a.time) if math.isfinite(a.time) else None
        return cls(ro.t, ro.q, p_base @ R.T + p, caption, float(result.t_f), active, at)

    def loop_end(self) -> float:
        """Where the page's loop restarts in [s]: the settle phase is cut once the arm is
        at rest (every joint within 1 % of its range of motion from its final value),
        plus 0.3 s; at most the recorded end."""
        end = float(self.t[-1]) if len(self.t) else 0.0
        if self.t_f is None or len(self.t) < 3:
            return end
        q = np.asarray(self.q, dtype=float)
        span = np.ptp(q, axis=0)
        off = np.abs(q - q[-1]) > 0.01 * np.maximum(span, 1e-9)
        moving = np.nonzero(off.any(axis=1))[0]
        rest = float(self.t[moving[-1]]) if moving.size else 0.0
        return float(min(end, max(self.t_f, rest) + 0.3))


def export_html(
    result: PlanResult, path: str | os.PathLike, geometry: str | None = None
) -> Path:
    """Write the animated page of ``result`` to ``path`` (atomically).

    Args:
        result: a solved plan.
        path: output HTML file.
        geometry: ``"visual"`` or ``"collision"`` URDF elements; ``None`` picks visual
            unless its meshes exceed :data:`LEAN_MESH_BYTES` and the collision meshes
            are lighter (see :func:`choose_geometry`).

    Returns:
        The path written.
    """
    html = render_page(result.plan.problem.robot, Motion.from_result(result), geometry)
    atomic_write_text(path, html)
    return Path(path)


def render_page(robot: RobotModel, motion: Motion, geometry: str | None = None) -> str:
    """The standalone HTML page animating ``motion`` of ``robot``."""
    with warnings.catch_warnings():
        # meshcat 0.3.2 imports its server module, which uses a deprecated pyzmq API.
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat

    kind, geom_model = choose_geometry(robot, geometry)
    window = _MemoryWindow()
    vis = meshcat.Visualizer(window=window)
    scene = _Scene(robot, geom_model, motion, kind)
    scene.draw(vis)
    window.caption = f"{motion.caption} (geometry: {kind})" if motion.caption else kind
    end = float(motion.t[-1]) if len(motion.t) else 0.0
    window.player = {
        "end": end,
        "loop_end": motion.loop_end(),
        "t_f": end if motion.t_f is None else float(motion.t_f),
        "fps": scene.fps,
        "active": motion.active,
        "active_time": motion.active_time,
    }
    return vis.static_html()


# ------------------------------------------------------------------ geometry


def choose_geometry(robot: RobotModel, geometry: str | None) -> tuple[str, pin.GeometryModel]:
    """The geometry kind used and its model (reduced like ``robot.model``).

    ``None`` picks the visual elements, unless their meshes exceed
    :data:`LEAN_MESH_BYTES` and the collision meshes are lighter. A requested kind the
    URDF does not have falls back to the other one with a warning.

    Raises:
        ConfigError: ``geometry`` is not one of :data:`GEOMETRY_KINDS` or ``None``.
    """
    if geometry is not None and geometry not in GEOMETRY_KINDS:
        raise ConfigError(
            f"{option('html_geometry')} '{geometry}' is not known; choose "
            f"{' or '.join(GEOMETRY_KINDS)}"
        )
    if geometry is not None:
        chosen = load_geometry(robot, geometry)
        if chosen.ngeoms:
            return geometry, chosen
        other = "collision" if geometry == "visual" else "visual"
        logger.warning(
            "warning: %s has no %s elements in its URDF; the page shows its %s geometry",
            robot.name,
            geometry,
            other,
        )
        return other, load_geometry(robot, other)
    visual = load_geometry(robot, "visual")
    heavy = mesh_bytes(visual)
    if heavy <= LEAN_MESH_BYTES and visual.ngeoms:
        return "visual", visual
    collision = load_geometry(robot, "collision")
    if collision.ngeoms and (visual.ngeoms == 0 or mesh_bytes(collision) < heavy):
        return "collision", collision
    return "visual", visual


def mesh_bytes(geom_model: pin.GeometryModel) -> int:
    """Total size in [bytes] of the distinct mesh files of a geometry model."""
    files = {o.meshPath for o in geom_model.geometryObjects if _is_mesh_file(o.meshPath)}
    return sum(os.path.getsize(f) for f in files if os.path.isfile(f))


def load_geometry(robot: RobotModel, kind: str) -> pin.GeometryModel:
    """Pinocchio's geometry model of the URDF's ``kind`` elements, matching ``robot.model``.

    Elements whose mesh file cannot be found are dropped with a warning.
    """
    gtype = pin.GeometryType.VISUAL if kind == "visual" else pin.GeometryType.COLLISION
    xml = robot.urdf_xml
    missing: list[str] = []
    while True:
        try:
            geom = pin.buildGeomFromUrdfString(
                robot.full_model, xml, gtype, package_dirs=list(robot.package_dirs)
            )
            break
        except ValueError as exc:
            # Pinocchio reports a package:// or relative path it cannot resolve as "Mesh
            # ... could not be found", and an absolute or file:// path (which it does not
            # check) as coal's "Could not load resource ...".
            match = re.search(r"Mesh (.+) could not be found", str(exc)) or re.search(
                r"Could not load resource ([^\n]+)", str(exc)
            )
            if match is None:
                raise
            names = _mesh_filenames(xml, kind, match.group(1).strip())
            if not names or set(names) <= set(missing):
                raise
            for name in names:
                missing.append(name)
                readable = os.path.isfile(_strip_file_scheme(name))
                logger.warning(
                    "warning: mesh '%s' of %s (%s geometry) %s; the page shows the robot "
                    "without it (for package:// paths, add the folder that holds the "
                    "package with --package-dir, package_dirs in Python, or to "
                    "ROS_PACKAGE_PATH)",
                    name,
                    robot.name,
                    kind,
                    "cannot be read as a mesh" if readable else "was not found",
                )
                xml = _drop_mesh(xml, kind, name)
    if robot.locked_joint_ids:
        _, geom = pin.buildReducedModel(
            robot.full_model, geom, robot.locked_joint_ids, robot.q_lock_reference
        )
    return geom


def _strip_file_scheme(filename: str) -> str:
    return filename[len("file://"):] if filename.startswith("file://") else filename


def _mesh_filenames(xml: str, kind: str, reported: str) -> list[str]:
    """The mesh filenames of the URDF's ``kind`` elements that Pinocchio reported as
    ``reported``: the name as written, without ``file://``, or resolved to a path
    ending with it."""
    root = ET.fromstring(xml)
    found = []
    for mesh in root.iterfind(f"link/{kind}/geometry/mesh"):
        name = mesh.get("filename") or ""
        plain = _strip_file_scheme(name)
        tail = plain.lstrip("./")
        if reported in (name, plain) or (tail and reported.endswith("/" + tail)):
            found.append(name)
    return list(dict.fromkeys(found))


def _drop_mesh(xml: str, kind: str, filename: str) -> str:
    root = ET.fromstring(xml)
    for link in root.iter("link"):
        for element in list(link.findall(kind)):
            mesh = element.find("geometry/mesh")
            if mesh is not None and mesh.get("filename") == filename:
                link.remove(element)
    return ET.tostring(root, encoding="unicode")


def _is_mesh_file(path: str) -> bool:
    return bool(path) and path.upper() not in _PRIMITIVE_TAGS


_PRIMITIVE_TAGS = {"BOX", "CYLINDER", "SPHERE", "CAPSULE", "CONE", "ELLIPSOID", "PLANE", ""}


# ------------------------------------------------------------------ colours


@dataclass(frozen=True)
class _Element:
    """One <visual> or <collision> element of a link in the URDF."""

    rgba: tuple[float, ...] | None  # its URDF material colour, if any
    mesh: str | None  # its mesh file name as written in the URDF


def _urdf_elements(xml: str) -> dict[str, dict[str, list[_Element]]]:
    """{link: {"visual": [...], "collision": [...]}} in URDF order, with the colours of
    inline and of named (robot-level) materials."""
    root = ET.fromstring(xml)
    named = {}
    for m in root.findall("material"):
        c = m.find("color")
        if m.get("name") and c is not None and c.get("rgba"):
            named[m.get("name")] = _rgba(c.get("rgba"))
    out: dict[str, dict[str, list[_Element]]] = {}
    for link in root.iter("link"):
        entry = out.setdefault(link.get("name", ""), {"visual": [], "collision": []})
        for kind in GEOMETRY_KINDS:
            for el in link.findall(kind):
                rgba = None
                mat = el.find("material")
                if mat is not None:
                    c = mat.find("color")
                    if c is not None and c.get("rgba"):
                        rgba = _rgba(c.get("rgba"))
                    else:
                        rgba = named.get(mat.get("name", ""))
                mesh = el.find("geometry/mesh")
                entry[kind].append(_Element(rgba, None if mesh is None else mesh.get("filename")))
    return out


def _rgba(text: str) -> tuple[float, ...] | None:
    try:
        values = tuple(float(x) for x in text.split())
    except ValueError:
        return None
    return values if len(values) == 4 else None


def resolve_mesh(filename: str, robot: RobotModel) -> Path | None:
    """The file of a URDF mesh name (``package://``, ``file://`` or relative), searched
    like Pinocchio does: package folders, ``ROS_PACKAGE_PATH``, the URDF's folder."""
    base = Path(robot.urdf_path).parent if robot.urdf_path else Path(".")
    if filename.startswith("file://"):
        candidates = [Path(filename[7:])]
    elif filename.startswith("package://"):
        rest = filename[len("package://"):]
        dirs = [*robot.package_dirs, *os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep)]
        tail = rest.split("/", 1)[1] if "/" in rest else rest
        candidates = [Path(d) / rest for d in dirs if d] + [Path(d) / tail for d in dirs if d]
    else:
        candidates = [base / filename]
    return next((c for c in candidates if c.is_file()), None)


def collada_colour(path: str | os.PathLike) -> tuple[float, ...] | None:
    """The diffuse colour that covers most triangles of a Collada file, or None."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError):
        return None
    ns = root.tag[: root.tag.index("}") + 1] if root.tag.startswith("{") else ""
    effects = {}
    for eff in root.iter(f"{ns}effect"):
        c = eff.find(f".//{ns}diffuse/{ns}color")
        if c is not None and c.text:
            effects[eff.get("id")] = _rgba(c.text)
    materials = {}
    for mat in root.iter(f"{ns}material"):
        inst = mat.find(f"{ns}instance_effect")
        if inst is not None:
            materials[mat.get("id")] = effects.get(inst.get("url", "").lstrip("#"))
    for inst in root.iter(f"{ns}instance_material"):  # symbol -> material bindings
        target = materials.get(inst.get("target", "").lstrip("#"))
        if inst.get("symbol") and target is not None:
            materials.setdefault(inst.get("symbol"), target)
    weight: dict[tuple[float, ...], float] = {}
    for tag in ("triangles", "polylist", "polygons"):
        for prim in root.iter(f"{ns}{tag}"):
            rgba = materials.get(prim.get("material", ""))
            if rgba is not None:
                weight[rgba] = weight.get(rgba, 0.0) + float(prim.get("count", 1))
    return max(weight, key=weight.get) if weight else None


def geometry_colours(robot: RobotModel, geom_model: pin.GeometryModel, kind: str) -> list[
    tuple[tuple[float, ...], str]
]:
    """Colour (RGBA) of every geometry object and where it comes from.

    In order: the element's own URDF material (``"urdf"``); for a collision element,
    the colour of its link's first coloured visual element (``"visual"``: its URDF
    material, else its Collada mesh's main colour); for a Collada mesh, its main diffuse
    colour (``"collada"``); else :data:`DEFAULT_RGBA` (``"default"``).
    """
    try:
        elements = _urdf_elements(robot.urdf_xml)
    except ET.ParseError:
        elements = {}
    cache: dict[str, tuple[float, ...] | None] = {}

    def mesh_colour(filename: str | None) -> tuple[float, ...] | None:
        if not filename or not filename.lower().endswith(".dae"):
            return None
        if filename not in cache:
            path = resolve_mesh(filename, robot)
            cache[filename] = collada_colour(path) if path is not None else None
        return cache[filename]

    out = []
    for obj in geom_model.geometryObjects:
        link, _, index = obj.name.rpartition("_")
        own = elements.get(link, {}).get(kind, [])
        el = own[int(index)] if index.isdigit() and int(index) < len(own) else None
        if el is not None and el.rgba is not None:
            out.append((el.rgba, "urdf"))
            continue
        if kind == "collision":
            found = None
            for v in elements.get(link, {}).get("visual", []):
                found = v.rgba or mesh_colour(v.mesh)
                if found is not None:
                    break
            if found is not None:
                out.append((found, "visual"))
                continue
        colour = mesh_colour(el.mesh if el is not None else None)
        if colour is None and obj.meshPath.lower().endswith(".dae"):
            colour = collada_colour(obj.meshPath)
        out.append((colour, "collada") if colour is not None else (DEFAULT_RGBA, "default"))
    return out


def _rgb(rgba) -> int:
    r, g, b = (min(255, max(0, round(255 * float(c)))) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def _material(rgba):
    import meshcat.geometry as mg

    alpha = float(rgba[3])
    return mg.MeshPhongMaterial(color=_rgb(rgba), opacity=alpha, transparent=alpha < 1.0)


def _rot_x(angle: float) -> np.ndarray:
    M = np.eye(4)
    M[:3, :3] = pin.utils.rotate("x", angle)
    return M


def _translate(p) -> np.ndarray:
    M = np.eye(4)
    M[:3, 3] = p
    return M


def _fixed(inner, matrix: np.ndarray):
    """``inner`` meshcat geometry drawn with a fixed transform inside its scene node."""
    import meshcat.geometry as mg

    class Fixed(mg.Geometry):
        def __init__(self):
            super().__init__()
            self.uuid = inner.uuid

        def lower(self, object_data):
            return inner.lower(object_data)

        def intrinsic_transform(self):
            # meshcat flattens this row by row; three.js reads matrices column by column.
            return matrix.T

    return Fixed()


def meshcat_parts(obj: pin.GeometryObject) -> list[tuple[object, np.ndarray]] | None:
    """meshcat geometries with their placement in the geometry frame; None if unsupported.

    Three.js cylinders and cones run along y, Pinocchio's (coal's) along z.
    """
    import coal
    import meshcat.geometry as mg

    g = obj.geometry
    along_z = _rot_x(math.pi / 2)
    if isinstance(g, coal.Box):
        return [(mg.Box((2.0 * np.asarray(g.halfSide)).tolist()), np.eye(4))]
    if isinstance(g, coal.Sphere):
        return [(mg.Sphere(float(g.radius)), np.eye(4))]
    if isinstance(g, coal.Ellipsoid):
        return [(mg.Ellipsoid(np.asarray(g.radii, dtype=float)), np.eye(4))]
    if isinstance(g, coal.Cylinder):
        return [(mg.Cylinder(2.0 * g.halfLength, float(g.radius)), along_z)]
    if isinstance(g, coal.Cone):
        cone = mg.Cylinder(2.0 * g.halfLength, radiusTop=0.0, radiusBottom=float(g.radius))
        return [(cone, along_z)]
    if isinstance(g, coal.Capsule):
        h, r = float(g.halfLength), float(g.radius)
        return [
            (mg.Cylinder(2.0 * h, r), along_z),
            (mg.Sphere(r), _translate([0.0, 0.0, h])),
            (mg.Sphere(r), _translate([0.0, 0.0, -h])),
        ]
    path = obj.meshPath
    if not _is_mesh_file(path):
        return None
    ext = Path(path).suffix.lower()
    loaders = {
        ".stl": _stl_geometry,
        ".dae": mg.DaeMeshGeometry.from_file,
        ".obj": mg.ObjMeshGeometry.from_file,
    }
    if ext not in loaders:
        return None
    mesh = loaders[ext](path)
    return [(mesh, np.diag([*np.asarray(obj.meshScale, dtype=float), 1.0]))]


_STL_FACET = np.dtype([("normal", "<f4", (3,)), ("vertices", "<f4", (3, 3)), ("attr", "<u2")])


def _stl_geometry(path: str):
    """meshcat geometry of an STL file; binary files with zero normals (as UR5's
    collision meshes have) get their facet normals computed, or they render black."""
    import io

    import meshcat.geometry as mg

    data = Path(path).read_bytes()
    n = int.from_bytes(data[80:84], "little") if len(data) >= 84 else -1
    if n < 0 or len(data) != 84 + 50 * n:  # ASCII STL: three.js reads its normals
        return mg.StlMeshGeometry.from_file(path)
    facets = np.frombuffer(data, dtype=_STL_FACET, count=n, offset=84).copy()
    bad = np.linalg.norm(facets["normal"], axis=1) < 0.5
    if bad.any():
        v = facets["vertices"][bad].astype(float)
        normal = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        length = np.linalg.norm(normal, axis=1, keepdims=True)
        unit = np.divide(normal, length, out=np.zeros_like(normal), where=length > 0)
        facets["normal"][bad] = unit
        data = data[:84] + facets.tobytes()
    return mg.StlMeshGeometry.from_stream(io.BytesIO(data))


# ------------------------------------------------------------------ scene


class _Scene:
    """Robot, paths, animation and camera of one page."""

    def __init__(
        self, robot: RobotModel, geom_model: pin.GeometryModel, motion: Motion,
        kind: str = "visual",
    ):
        self.robot = robot
        self.kind = kind
        self.geom = geom_model
        self.motion = motion
        self.model = robot.model
        self.data = robot.model.createData()
        self.geom_data = pin.GeometryData(geom_model)
        duration = float(motion.t[-1]) if len(motion.t) else 0.0
        fps = FPS if duration * FPS < MAX_FRAMES else (MAX_FRAMES - 1) / duration
        n = int(math.floor(duration * fps + 1e-9)) + 1
        self.fps = fps
        self.frame_times = np.minimum(np.arange(n) / fps, duration)
        self.frame_q = _interp_rows(self.frame_times, motion.t, motion.q)

    def placements(self, dofs: np.ndarray) -> list[np.ndarray]:
        """World placement (4 x 4) of every geometry object at joint values ``dofs``."""
        q = self.robot.q_from_dofs(dofs)
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateGeometryPlacements(self.model, self.data, self.geom, self.geom_data)
        return [M.homogeneous for M in self.geom_data.oMg]

    def tip_path(self, dofs: np.ndarray) -> np.ndarray:
        """World positions in [m] of the end-effector frame along ``dofs`` rows."""
        out = np.empty((len(dofs), 3))
        fid = self.robot.frame_id
        for k, row in enumerate(dofs):
            pin.framesForwardKinematics(self.model, self.data, self.robot.q_from_dofs(row))
            out[k] = self.data.oMf[fid].translation
        return out

    def draw(self, vis) -> None:
        import meshcat.geometry as mg
        from meshcat.animation import Animation

        root = vis["robot"]
        names = []
        colours = geometry_colours(self.robot, self.geom, self.kind)
        for i, obj in enumerate(self.geom.geometryObjects):
            parts = None
            rgba, source = colours[i]
            try:
                parts = collada_parts(obj) if source == "collada" and self.kind == "visual" \
                    else None
                parts = parts or [(g, M, rgba) for g, M in meshcat_parts(obj) or []] or None
            except (OSError, UnicodeDecodeError) as exc:
                logger.warning("warning: cannot read mesh '%s' (%s); left out", obj.meshPath, exc)
                continue
            if parts is None:
                logger.warning(
                    "warning: geometry '%s' (%s) cannot be drawn; left out",
                    obj.name,
                    type(obj.geometry).__name__,
                )
                continue
            name = f"{i:02d}_{obj.name}".replace("/", "_")
            names.append((i, name))
            if len(parts) == 1:
                g, M, c = parts[0]
                root[name].set_object(_fixed(g, M), _material(c))
            else:
                for j, (g, M, c) in enumerate(parts):
                    root[name][f"part{j}"].set_object(_fixed(g, M), _material(c))

        anim = Animation(default_framerate=self.fps)
        corners = self._corners()
        swept = []
        every = max(1, len(self.frame_q) // 240)  # the camera fit needs a few hundred poses
        for k, dofs in enumerate(self.frame_q):
            poses = self.placements(dofs)
            with anim.at_frame(root, k) as frame:
                for i, name in names:
                    frame[name].set_transform(poses[i])
            if k % every == 0 or k == len(self.frame_q) - 1:
                for i, _ in names:
                    swept.append(corners[i] @ poses[i][:3, :3].T + poses[i][:3, 3])
        first = self.placements(self.frame_q[0])
        for i, name in names:
            root[name].set_transform(first[i])

        step = max(1, int(math.ceil(len(self.motion.t) / MAX_PATH_POINTS)))
        rows = np.r_[np.arange(0, len(self.motion.t), step), len(self.motion.t) - 1]
        actual = self.tip_path(self.motion.q[rows])
        reference = np.asarray(self.motion.reference, dtype=float)
        points = np.vstack([*swept, reference, actual]) if swept else np.vstack([reference, actual])
        lo, hi = points.min(axis=0), points.max(axis=0)
        size = max(float(np.linalg.norm(hi - lo)), 0.05)
        radius = PATH_RADIUS * size
        paths = (("reference", reference, REFERENCE_RGB), ("actual", actual, ACTUAL_RGB))
        for label, pts, rgb in paths:
            # the centre line, and a tube around it that reads at any zoom
            vis["paths"][label].set_object(
                mg.Line(mg.PointsGeometry(pts.T.astype(np.float32)),
                        mg.LineBasicMaterial(color=rgb))
            )
            tube = tube_mesh(pts, radius)
            if tube is not None:
                vis["paths"][f"{label}_tube"].set_object(
                    mg.TriangularMeshGeometry(*tube), mg.MeshLambertMaterial(color=rgb)
                )
        goal = reference[-1]
        vis["paths"]["goal"].set_object(
            mg.Sphere(3.5 * radius), mg.MeshPhongMaterial(color=REFERENCE_RGB)
        )
        vis["paths"]["goal"].set_transform(_translate(goal))
        vis["paths"]["goal_halo"].set_object(
            mg.Sphere(7.0 * radius),
            mg.MeshBasicMaterial(color=REFERENCE_RGB, opacity=0.25, transparent=True),
        )
        vis["paths"]["goal_halo"].set_transform(_translate(goal))

        self._frame_camera(vis, points)
        vis["floor"].set_object(_floor_grid(lo, hi))
        vis["/Grid"].set_property("visible", False)
        vis["/Background"].set_property("top_color", list(BACKGROUND))
        vis["/Background"].set_property("bottom_color", list(BACKGROUND))
        vis["/Axes"].set_property("visible", False)
        vis["/Lights/AmbientLight/<object>"].set_property("intensity", 0.75)
        vis["/Lights/FillLight/<object>"].set_property("intensity", 0.5)
        # The page's own player drives the clock (play, pause, the time slider); meshcat's
        # animator only holds the clip and is seeked by it.
        vis.set_animation(anim, play=True, repetitions=math.inf)

    def _corners(self) -> list[np.ndarray]:
        """Corners (8 x 3) of each object's bounding box in its geometry frame in [m]."""
        out = []
        for obj in self.geom.geometryObjects:
            try:
                obj.geometry.computeLocalAABB()
                box = obj.geometry.aabb_local
                lo, hi = np.asarray(box.min_), np.asarray(box.max_)
            except (AttributeError, RuntimeError):
                lo = hi = np.zeros(3)
            box = np.array(np.meshgrid(*np.stack([lo, hi], axis=1), indexing="ij"))
            out.append(box.reshape(3, -1).T * np.asarray(obj.meshScale, dtype=float))
        return out

    def _frame_camera(self, vis, points: np.ndarray) -> None:
        """Frame the swept volume (every object's box at every pose, both paths).

        meshcat 0.3.2 orbits about the world origin and offers no command for the orbit
        target, so the scene (robot, paths, grid) is shifted to put the target there.
        """
        view, target, distance = frame_points(points)
        eye = distance * view
        vis.set_transform(_translate(-target))
        # The camera sits in /Cameras/default/rotated, turned +90 deg about x (y up).
        vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(eye[0]), float(eye[2]), float(-eye[1])]
        )


def _basis(view: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    forward = -view
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    return forward, right, np.cross(right, forward)


def _ndc(points: np.ndarray, view: np.ndarray, target: np.ndarray, distance: float):
    """Normalised device coordinates (x, y) and depths of ``points`` for a camera at
    ``target + distance * view`` looking at ``target``, z up, :data:`ASPECT` view."""
    forward, right, up = _basis(view)
    d = points - (target + distance * view)
    depth = d @ forward
    focal = 1.0 / math.tan(math.radians(FOV_DEG) / 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        return focal * (d @ right) / depth / ASPECT, focal * (d @ up) / depth, depth


def _fit(points: np.ndarray, view: np.ndarray, target: np.ndarray, radius: float) -> float:
    """Smallest distance at which every point is inside the middle :data:`FILL` of the
    view in both directions."""

    def fits(distance: float) -> bool:
        x, y, depth = _ndc(points, view, target, distance)
        return bool(np.all(depth > 1e-6) and np.all(np.maximum(abs(x), abs(y)) <= FILL))

    lo, hi = 0.05 * radius, 50.0 * radius
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if fits(mid) else (mid, hi)
    return hi


def frame_points(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Camera for ``points`` in [m]: (unit view direction from the target to the eye,
    target, distance in [m]).

    Motion in a horizontal plane is seen from above, tilted; a spatial one from the side
    whose view shows it largest, 25 degrees up, of twelve azimuths. The target is then
    moved so that the points are centred in the view, and the distance is the smallest at
    which they all fit in the middle :data:`FILL` of it.
    """
    points = np.asarray(points, dtype=float)
    points = points[np.isfinite(points).all(axis=1)]
    lo, hi = points.min(axis=0), points.max(axis=0)
    extent = hi - lo
    radius = max(0.5 * float(np.linalg.norm(extent)), 0.05)
    if extent[2] < 0.3 * max(extent[0], extent[1]):
        views = [np.array([0.12, -0.6, 1.0])]  # flat motion: from above, tilted
    else:
        up = math.radians(25)
        views = [np.array([math.cos(a) * math.cos(up), math.sin(a) * math.cos(up), math.sin(up)])
                 for a in np.radians(np.arange(0, 360, 30) - 60)]
    best = None
    for view in views:
        view = view / np.linalg.norm(view)
        target = 0.5 * (lo + hi)
        for _ in range(4):  # centre the points' projection
            distance = _fit(points, view, target, radius)
            x, y, depth = _ndc(points, view, target, distance)
            _, right, upv = _basis(view)
            scale = float(np.median(depth)) * math.tan(math.radians(FOV_DEG) / 2)
            target = target + right * (0.5 * (x.max() + x.min()) * scale * ASPECT)
            target = target + upv * (0.5 * (y.max() + y.min()) * scale)
        distance = _fit(points, view, target, radius)
        x, y, _ = _ndc(points, view, target, distance)
        area = float(np.ptp(x) * np.ptp(y))
        if best is None or area > best[0] + 1e-9:
            best = (area, view, target, distance)
    return best[1], best[2], best[3]


def tube_mesh(points: np.ndarray, radius: float, sides: int = 8):
    """Vertices (n * sides, 3) and triangles of a tube of ``radius`` around a polyline,
    or None for fewer than two distinct points."""
    pts = np.asarray(points, dtype=float)
    keep = np.r_[True, np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9 * max(radius, 1e-9)]
    pts = pts[keep]
    if len(pts) < 2:
        return None
    tangents = np.gradient(pts, axis=0)
    tangents /= np.maximum(np.linalg.norm(tangents, axis=1, keepdims=True), 1e-12)
    seed = np.array([0.0, 0.0, 1.0]) if abs(tangents[0][2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    normal = np.cross(tangents[0], seed)
    normal /= np.linalg.norm(normal)
    angles = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    rings = []
    for p, t in zip(pts, tangents, strict=True):
        normal = normal - (normal @ t) * t  # parallel transport of the ring's frame
        normal /= max(np.linalg.norm(normal), 1e-12)
        binormal = np.cross(t, normal)
        rings.append(p + radius * (np.outer(np.cos(angles), normal)
                                   + np.outer(np.sin(angles), binormal)))
    vertices = np.vstack(rings)
    faces = []
    for k in range(len(pts) - 1):
        a, b = k * sides, (k + 1) * sides
        for j in range(sides):
            j2 = (j + 1) % sides
            faces += [(a + j, b + j, b + j2), (a + j, b + j2, a + j2)]
    return vertices, np.asarray(faces, dtype=np.uint32)


def collada_parts(obj: pin.GeometryObject):
    """The triangles of a Collada mesh grouped by their material colour, as
    [(meshcat geometry, 4 x 4 placement, RGBA)], or None when the file cannot be read
    that way (trimesh needs pycollada for Collada; then the mesh is drawn in one colour).

    three.js's ColladaLoader in meshcat's viewer drops triangles when it keeps several
    materials of one file, so the colours are split out here instead.
    """
    try:
        import trimesh

        scene = trimesh.load(obj.meshPath, force="scene")
    except Exception:  # noqa: BLE001 - pycollada missing or an unreadable file
        return None
    import meshcat.geometry as mg

    by_colour: dict[tuple, list] = {}
    for node in scene.graph.nodes_geometry:
        T, name = scene.graph[node]
        mesh = scene.geometry[name]
        try:
            rgba = tuple(float(c) / 255 for c in mesh.visual.material.main_color)
        except AttributeError:
            rgba = DEFAULT_RGBA
        v = np.asarray(mesh.vertices, dtype=float) @ T[:3, :3].T + T[:3, 3]
        by_colour.setdefault(rgba, []).append((v, np.asarray(mesh.faces)))
    if not by_colour:
        return None
    scale = np.diag([*np.asarray(obj.meshScale, dtype=float), 1.0])
    parts = []
    for rgba, pieces in by_colour.items():
        offsets = np.cumsum([0] + [len(v) for v, _ in pieces[:-1]])
        vertices = np.vstack([v for v, _ in pieces])
        faces = np.vstack([f + o for (_, f), o in zip(pieces, offsets, strict=True)])
        parts.append((mg.TriangularMeshGeometry(vertices, faces), scale, rgba))
    return parts


def _floor_grid(lo: np.ndarray, hi: np.ndarray):
    """Grid lines on the plane z = lo[2] covering the swept area with a margin.

    It replaces meshcat's 20 m grid, whose long lines through the camera position are
    dropped by Chromium's software renderer.
    """
    import meshcat.geometry as mg

    span = float(max(hi[0] - lo[0], hi[1] - lo[1], 0.1))
    steps = (0.05, 0.1, 0.2, 0.25, 0.5, 1.0, 2.0, 5.0)
    step = next((s for s in steps if span / s <= 16), span / 16)
    margin = 0.25 * span
    xs = np.arange(math.floor((lo[0] - margin) / step), math.ceil((hi[0] + margin) / step) + 1)
    ys = np.arange(math.floor((lo[1] - margin) / step), math.ceil((hi[1] + margin) / step) + 1)
    xs, ys, z = xs * step, ys * step, float(lo[2])
    segments = [((x, ys[0], z), (x, ys[-1], z)) for x in xs]
    segments += [((xs[0], y, z), (xs[-1], y, z)) for y in ys]
    points = np.asarray(segments, dtype=np.float32).reshape(-1, 3)
    return mg.LineSegments(mg.PointsGeometry(points.T), mg.LineBasicMaterial(color=GRID_RGB))


def _interp_rows(t_new: np.ndarray, t: np.ndarray, values: np.ndarray) -> np.ndarray:
    values = np.asarray(values, dtype=float)
    if len(t) == 1:
        return np.repeat(values[:1], len(t_new), axis=0)
    return np.stack([np.interp(t_new, t, values[:, j]) for j in range(values.shape[1])], axis=1)


# ------------------------------------------------------------------ page


class _MemoryWindow:
    """Stands in for meshcat's server window: keeps the commands and writes the page.

    meshcat's server replays its scene tree to build ``static_html()``; replaying the
    commands in the order they were given reaches the same scene.
    """

    def __init__(self) -> None:
        self.messages: list[bytes] = []
        self.caption = ""
        self.player: dict = {"end": 0.0, "loop_end": 0.0, "t_f": 0.0, "fps": FPS,
                             "active": "", "active_time": None}
        self.web_url = None

    def send(self, command) -> None:
        import umsgpack

        self.messages.append(umsgpack.packb(command.lower()))

    def get_scene(self) -> str:
        import meshcat

        bundle_path = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
        bundle = bundle_path.read_text(encoding="utf-8")
        if "</script" in bundle.lower():  # pragma: no cover - would break the page
            raise RuntimeError("meshcat's viewer bundle cannot be inlined in a <script>")
        scene = ",\n".join(f'"{base64.b64encode(m).decode("ascii")}"' for m in self.messages)
        return _PAGE.format(
            title=escape(self.caption or "cl-planner motion"),
            caption=escape(self.caption),
            player=json.dumps(self.player).replace("</", "<\\/"),
            bar=BAR_PX,
            reference=f"#{REFERENCE_RGB:06x}",
            actual=f"#{ACTUAL_RGB:06x}",
            bundle=bundle,
            scene=scene,
        )


_PAGE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
body {{ margin: 0; font: 13px sans-serif; color: #222; background: #f7f7f5; }}
#meshcat-pane {{ width: 100vw; height: calc(100vh - {bar}px); overflow: hidden; }}
#bar {{ position: absolute; left: 0; right: 0; bottom: 0; height: {bar}px;
  box-sizing: border-box; padding: 5px 10px; background: #ffffff;
  border-top: 1px solid #d0d3d8; }}
#row1, #row2 {{ display: flex; align-items: center; gap: 10px; white-space: nowrap; }}
#row2 {{ margin-top: 4px; overflow: hidden; }}
#play {{ width: 34px; height: 24px; font-size: 14px; }}
#track {{ position: relative; flex: 1; height: 24px; }}
#slider {{ position: absolute; left: 0; right: 0; top: 0; width: 100%; margin: 0;
  height: 24px; background: transparent; }}
#settle {{ position: absolute; top: 9px; height: 6px; right: 0; background: #d8dbe0; }}
#tfmark, #activemark {{ position: absolute; top: 3px; width: 2px; height: 18px; }}
#tfmark {{ background: #777; }}
#activemark {{ background: #c62828; }}
#readout {{ font-variant-numeric: tabular-nums; min-width: 16em; }}
#phase.settle {{ color: #777; }}
#active.now {{ color: #c62828; font-weight: bold; }}
#caption {{ color: #444; overflow: hidden; text-overflow: ellipsis; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="bar">
<div id="row1">
<button id="play" title="play / pause (space)">&#10074;&#10074;</button>
<div id="track"><div id="settle" title="settle: the goal is held after T_f"></div>
<div id="tfmark" title="T_f: end of the reference"></div>
<div id="activemark" title="active constraint"></div>
<input id="slider" type="range" min="0" step="0.001" value="0"></div>
<span id="readout">t = <span id="time">0.000</span> s <span id="phase"></span></span>
<select id="speed" title="playback speed"><option value="0.25">0.25&times;</option>
<option value="0.5">0.5&times;</option><option value="1" selected>1&times;</option></select>
</div>
<div id="row2"><span id="active"></span>
<span id="caption">{caption} &middot;
<span style="color:{reference}">&#9473; reference path</span>
<span style="color:{actual}">&#9473; simulated path</span>
&middot; drag to orbit; #t=SECONDS in the address freezes a moment</span></div>
</div>
<script>
{bundle}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var player = {player};
(function () {{
  // meshcat sizes its canvas to the whole window height; fit it to the pane above the bar
  var pane = document.getElementById("meshcat-pane");
  function fitPane() {{ viewer.set_3d_pane_size(pane.offsetWidth, pane.offsetHeight); }}
  fitPane();
  window.addEventListener("resize", fitPane);
  var scene = [
{scene}
  ];
  scene.forEach(function (text) {{
    var raw = atob(text);
    var bytes = new Uint8Array(raw.length);
    for (var i = 0; i < raw.length; i++) bytes[i] = raw.charCodeAt(i);
    viewer.handle_command_bytearray(bytes);
  }});
  viewer.animator.pause();  // the clock below drives the clip
  var $ = function (id) {{ return document.getElementById(id); }};
  var slider = $("slider"), button = $("play");
  var end = player.end, loopEnd = player.loop_end > 0 ? player.loop_end : end;
  slider.max = end;
  var pct = function (t) {{ return (end > 0 ? 100 * t / end : 0) + "%"; }};
  $("settle").style.left = pct(player.t_f);
  $("tfmark").style.left = pct(player.t_f);
  if (player.active_time === null) $("activemark").style.display = "none";
  else $("activemark").style.left = pct(player.active_time);
  $("active").textContent = player.active ? "active constraint: " + player.active : "";
  var t = 0, playing = true, speed = 1, last = null;
  function show(time) {{
    t = Math.max(0, Math.min(end, time));
    viewer.animator.seek(t);
    slider.value = t;
    $("time").textContent = t.toFixed(3);
    var settling = t > player.t_f + 1e-9;
    $("phase").textContent = settling ? "settle (goal held since T_f = " +
      player.t_f.toFixed(3) + " s)" : "motion, T_f = " + player.t_f.toFixed(3) + " s";
    $("phase").className = settling ? "settle" : "";
    var near = player.active_time !== null && Math.abs(t - player.active_time) < 0.05;
    $("active").className = near ? "now" : "";
  }}
  function setPlaying(on) {{
    playing = on;
    button.innerHTML = on ? "&#10074;&#10074;" : "&#9654;";
    last = null;
  }}
  function tick(now) {{
    if (playing) {{
      if (last !== null) {{
        var next = t + speed * (now - last) / 1000;
        show(next > loopEnd ? 0 : next);
      }}
      last = now;
    }}
    requestAnimationFrame(tick);
  }}
  button.addEventListener("click", function () {{ setPlaying(!playing); }});
  slider.addEventListener("input", function () {{
    setPlaying(false);
    show(parseFloat(slider.value));
  }});
  $("speed").addEventListener("change", function () {{ speed = parseFloat(this.value); }});
  document.addEventListener("keydown", function (e) {{
    if (e.code === "Space" && e.target.tagName !== "SELECT") {{
      setPlaying(!playing);
      e.preventDefault();
    }}
  }});
  function freezeAtFragment() {{
    var m = /(?:^#|[#&])t=([0-9.eE+-]+)/.exec(window.location.hash);
    if (m && isFinite(parseFloat(m[1]))) {{
      setPlaying(false);
      show(parseFloat(m[1]));
    }}
  }}
  show(0);
  freezeAtFragment();
  window.addEventListener("hashchange", freezeAtFragment);
  requestAnimationFrame(tick);
}})();
</script>
</body>
</html>
"""
