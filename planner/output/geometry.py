"""The robot's geometry for the HTML page: visual or collision geometry loaded through
Pinocchio, missing meshes dropped with a warning, URDF and Collada colours, and each
geometry object as meshcat parts."""

from __future__ import annotations

import io
import logging
import math
import os
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from planner.core.exceptions import ConfigError, option
from planner.model.frames import reduce_model
from planner.model.urdf import capture_fd2

if TYPE_CHECKING:
    from planner.model.robot import RobotModel

logger = logging.getLogger(__name__)



GEOMETRY_KINDS = ("visual", "collision")


# With geometry=None, visual meshes larger than this in total are replaced by lighter
# collision meshes (UR5: 6.7 MB of Collada visuals against 0.27 MB of STL collisions).
LEAN_MESH_BYTES = 2_000_000


DEFAULT_RGBA = (0.55, 0.58, 0.62, 1.0)  # no colour in the URDF or the mesh: mid grey


def choose_geometry(robot: RobotModel, geometry: str | None) -> tuple[str, pin.GeometryModel]:
    """The geometry kind used and its model (reduced like ``robot.model``).

    ``None`` picks the visual elements, unless their meshes exceed
    :data:`LEAN_MESH_BYTES` and the collision meshes are lighter. A requested kind the
    URDF does not have falls back to the other one with a warning.

    Meshes that cannot be found (or read) are counted, and one warning says how many and
    which ``--package-dir`` to give (:func:`missing_mesh_warning`). The page then shows the
    other kind if none of its meshes is missing, else the kind chosen with a capsule along
    each joint segment of every link left without geometry (:func:`add_capsules`), so
    the motion is always visible.

    Raises:
        ConfigError: ``geometry`` is not one of :data:`GEOMETRY_KINDS` or ``None``.
    """
    if geometry is not None and geometry not in GEOMETRY_KINDS:
        raise ConfigError(
            f"{option('html_geometry')} '{geometry}' is not known; choose "
            f"{' or '.join(GEOMETRY_KINDS)}"
        )
    loaded: dict[str, tuple[pin.GeometryModel, list[str], tuple[int, int]]] = {}

    def get(kind: str) -> tuple[pin.GeometryModel, list[str], tuple[int, int]]:
        if kind not in loaded:
            loaded[kind] = _load_geometry(robot, kind)
        return loaded[kind]

    kind = _pick_kind(robot, geometry, get)
    geom, missing, total = get(kind)
    if not missing:
        return kind, geom
    missing_kind = kind
    other = "collision" if kind == "visual" else "visual"
    other_geom, other_missing, _ = get(other)
    if other_geom.ngeoms and not other_missing:
        shown = f"its {other} geometry instead"
        kind, geom = other, other_geom
    else:
        added = add_capsules(robot, geom)
        shown = (f"its {kind} geometry with {added} capsules along the joints of the links "
                 "left without one" if added else f"its {kind} geometry without them")
    logger.warning("%s", missing_mesh_warning(robot, missing_kind, missing, total, shown))
    return kind, geom


def _pick_kind(robot: RobotModel, geometry: str | None, get) -> str:
    """The kind asked for (or the other one if the URDF has none), or the default rule."""
    if geometry is not None:
        if get(geometry)[0].ngeoms or get(geometry)[1]:
            return geometry
        other = "collision" if geometry == "visual" else "visual"
        logger.warning(
            "warning: %s has no %s elements in its URDF; the page shows its %s geometry",
            robot.name,
            geometry,
            other,
        )
        return other
    visual = get("visual")[0]
    heavy = mesh_bytes(visual)
    if heavy <= LEAN_MESH_BYTES and visual.ngeoms:
        return "visual"
    collision = get("collision")[0]
    if collision.ngeoms and (visual.ngeoms == 0 or mesh_bytes(collision) < heavy):
        return "collision"
    return "visual"


def missing_mesh_warning(robot: RobotModel, kind: str, missing: list[str],
                         counts: tuple[int, int], shown: str) -> str:
    """The one warning line for the meshes of ``kind`` that could not be used
    (``counts``: mesh elements dropped, mesh elements of that kind)."""
    packages = sorted({m[len("package://"):].split("/", 1)[0] for m in missing
                       if m.startswith("package://")})
    unreadable = sum(os.path.isfile(strip_file_scheme(m)) for m in missing)
    what = "were not found" if not unreadable else (
        "cannot be read as meshes" if unreadable == len(missing)
        else f"were not found or cannot be read ({unreadable} unreadable)")
    if packages:
        names = ", ".join(f"'{p}/'" for p in packages)
        fix = (f"give the folder that holds {names} with --package-dir DIR (package_dirs in "
               "Python, or add it to ROS_PACKAGE_PATH)")
    else:
        fix = "check the mesh paths in the URDF (relative to the URDF's folder)"
    return (f"warning: {counts[0]} of {counts[1]} {kind} meshes of {robot.name} {what} "
            f"(first: '{missing[0]}'); {fix}; the page shows {shown}")


def mesh_bytes(geom_model: pin.GeometryModel) -> int:
    """Total size in [bytes] of the distinct mesh files of a geometry model."""
    files = {o.meshPath for o in geom_model.geometryObjects if is_mesh_file(o.meshPath)}
    return sum(os.path.getsize(f) for f in files if os.path.isfile(f))


def load_geometry(robot: RobotModel, kind: str) -> pin.GeometryModel:
    """Pinocchio's geometry model of the URDF's ``kind`` elements, matching ``robot.model``.

    Elements whose mesh file cannot be found are dropped (:func:`choose_geometry` warns).
    """
    return _load_geometry(robot, kind)[0]


def _load_geometry(
    robot: RobotModel, kind: str
) -> tuple[pin.GeometryModel, list[str], tuple[int, int]]:
    """:func:`load_geometry`, the mesh filenames dropped, and (elements dropped, mesh
    elements) of the URDF's ``kind`` elements."""
    gtype = pin.GeometryType.VISUAL if kind == "visual" else pin.GeometryType.COLLISION
    xml = robot.urdf_xml
    meshes = ET.fromstring(xml).findall(f"link/{kind}/geometry/mesh") if xml else []
    xml = drop_huge_meshes(robot, kind, xml) if xml else xml
    missing: list[str] = []
    while True:
        try:
            with capture_fd2(io.StringIO()):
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
            names = mesh_filenames(xml, kind, match.group(1).strip())
            if not names or set(names) <= set(missing):
                raise
            for name in names:
                missing.append(name)
                xml = drop_mesh(xml, kind, name)
    if robot.locked_joint_ids:
        _, geom = reduce_model(
            robot.full_model, robot.locked_joint_ids, robot.q_lock_reference, geom
        )
    dropped = sum(m.get("filename") in missing for m in meshes)
    return geom, missing, (dropped, len(meshes))


CAPSULE_PREFIX = "capsule"


def add_capsules(robot: RobotModel, geom: pin.GeometryModel) -> int:
    """Add to ``geom`` a capsule along every segment of each joint of ``robot.model`` that
    carries no geometry object: from the joint's origin to each child joint's origin and
    to the end-effector frame (the base: from the world origin to the first joints).
    The radius is 8 % of the longest segment, within 5 to 40 mm. Returns how many."""
    import coal

    model = robot.model
    carried = {o.parentJoint for o in geom.geometryObjects}
    segments: list[tuple[int, np.ndarray]] = []
    for j in range(model.njoints):
        if j in carried:
            continue
        ends = [np.asarray(model.jointPlacements[c].translation) for c in range(1, model.njoints)
                if model.parents[c] == j]
        if model.frames[robot.frame_id].parentJoint == j:
            ends.append(np.asarray(model.frames[robot.frame_id].placement.translation))
        segments += [(j, e) for e in ends if np.linalg.norm(e) > 1e-6]
    if not segments:
        return 0
    longest = max(float(np.linalg.norm(e)) for _, e in segments)
    radius = min(max(0.08 * longest, 0.005), 0.04)
    for k, (j, end) in enumerate(segments):
        length = float(np.linalg.norm(end))
        z = end / length
        x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
        x /= np.linalg.norm(x)
        R = np.column_stack((x, np.cross(z, x), z))
        placement = pin.SE3(R, end / 2.0)
        frame = next((f for f in range(len(model.frames))
                      if model.frames[f].parentJoint == j), 0)
        obj = pin.GeometryObject(f"{CAPSULE_PREFIX}_{j}_{k}", j, frame, placement,
                                 coal.Capsule(radius, length / 2.0))
        obj.meshColor = np.array(DEFAULT_RGBA)
        geom.addGeometryObject(obj)
    return len(segments)


def drop_huge_meshes(robot: RobotModel, kind: str, xml: str) -> str:
    """The URDF without the ``kind`` meshes whose file is beyond
    :data:`planner.core.budget.MAX_MESH_BYTES`, each with a warning: the size is read
    before the file (Pinocchio's loader would read a 3 GB file whole)."""
    from planner.core.budget import MAX_MESH_BYTES

    names = {m.get("filename") or "" for m in ET.fromstring(xml).iterfind(
        f"link/{kind}/geometry/mesh")}
    for name in sorted(names):
        path = resolve_mesh(name, robot) if name else None
        try:
            size = os.stat(path).st_size if path is not None else 0
        except OSError:
            continue
        if size > MAX_MESH_BYTES:
            logger.warning(
                "warning: mesh '%s' of %s (%s geometry) is %d MiB, beyond the limit of %d "
                "MiB for --html; the page shows the robot without it (give a smaller "
                "mesh, or --html-geometry %s)", name, robot.name, kind, size // 1024**2,
                MAX_MESH_BYTES // 1024**2, "visual" if kind == "collision" else "collision",
            )
            xml = drop_mesh(xml, kind, name)
    return xml


def strip_file_scheme(filename: str) -> str:
    return filename[len("file://"):] if filename.startswith("file://") else filename


def mesh_filenames(xml: str, kind: str, reported: str) -> list[str]:
    """The mesh filenames of the URDF's ``kind`` elements that Pinocchio reported as
    ``reported``: the name as written, without ``file://``, or resolved to a path
    ending with it."""
    root = ET.fromstring(xml)
    found = []
    for mesh in root.iterfind(f"link/{kind}/geometry/mesh"):
        name = mesh.get("filename") or ""
        plain = strip_file_scheme(name)
        tail = plain.lstrip("./")
        if reported in (name, plain) or (tail and reported.endswith("/" + tail)):
            found.append(name)
    return list(dict.fromkeys(found))


def drop_mesh(xml: str, kind: str, filename: str) -> str:
    root = ET.fromstring(xml)
    for link in root.iter("link"):
        for element in list(link.findall(kind)):
            mesh = element.find("geometry/mesh")
            if mesh is not None and mesh.get("filename") == filename:
                link.remove(element)
    return ET.tostring(root, encoding="unicode")


def is_mesh_file(path: str) -> bool:
    return bool(path) and path.upper() not in _PRIMITIVE_TAGS


_PRIMITIVE_TAGS = {"BOX", "CYLINDER", "SPHERE", "CAPSULE", "CONE", "ELLIPSOID", "PLANE", ""}


@dataclass(frozen=True)
class _Element:
    """One <visual> or <collision> element of a link in the URDF."""

    rgba: tuple[float, ...] | None  # its URDF material colour, if any
    mesh: str | None  # its mesh file name as written in the URDF


def urdf_elements(xml: str) -> dict[str, dict[str, list[_Element]]]:
    """{link: {"visual": [...], "collision": [...]}} in URDF order, with the colours of
    inline and of named (robot-level) materials."""
    root = ET.fromstring(xml)
    named = {}
    for m in root.findall("material"):
        c = m.find("color")
        if m.get("name") and c is not None and c.get("rgba"):
            named[m.get("name")] = parse_rgba(c.get("rgba"))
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
                        rgba = parse_rgba(c.get("rgba"))
                    else:
                        rgba = named.get(mat.get("name", ""))
                mesh = el.find("geometry/mesh")
                entry[kind].append(_Element(rgba, None if mesh is None else mesh.get("filename")))
    return out


def parse_rgba(text: str) -> tuple[float, ...] | None:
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
            effects[eff.get("id")] = parse_rgba(c.text)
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
        elements = urdf_elements(robot.urdf_xml)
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


def rgb(rgba) -> int:
    r, g, b = (min(255, max(0, round(255 * float(c)))) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def material(rgba):
    import meshcat.geometry as mg

    alpha = float(rgba[3])
    return mg.MeshPhongMaterial(color=rgb(rgba), opacity=alpha, transparent=alpha < 1.0)


def rot_x(angle: float) -> np.ndarray:
    M = np.eye(4)
    M[:3, :3] = pin.utils.rotate("x", angle)
    return M


def translate(p) -> np.ndarray:
    M = np.eye(4)
    M[:3, 3] = p
    return M


def fixed(inner, matrix: np.ndarray):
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
    along_z = rot_x(math.pi / 2)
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
            (mg.Sphere(r), translate([0.0, 0.0, h])),
            (mg.Sphere(r), translate([0.0, 0.0, -h])),
        ]
    path = obj.meshPath
    if not is_mesh_file(path):
        return None
    ext = Path(path).suffix.lower()
    loaders = {
        ".stl": stl_geometry,
        ".dae": mg.DaeMeshGeometry.from_file,
        ".obj": mg.ObjMeshGeometry.from_file,
    }
    if ext not in loaders:
        return None
    mesh = loaders[ext](path)
    return [(mesh, np.diag([*np.asarray(obj.meshScale, dtype=float), 1.0]))]


_STL_FACET = np.dtype([("normal", "<f4", (3,)), ("vertices", "<f4", (3, 3)), ("attr", "<u2")])


def stl_geometry(path: str):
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
