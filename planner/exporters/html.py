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

from ..exceptions import ConfigError, option
from ..io import atomic_write_text
from ..trajectory import ORDER_NAMES

if TYPE_CHECKING:
    from ..result import PlanResult
    from ..robot import RobotModel

logger = logging.getLogger(__name__)

GEOMETRY_KINDS = ("visual", "collision")
# With geometry=None, visual meshes larger than this in total are replaced by lighter
# collision meshes (UR5: 6.7 MB of Collada visuals against 0.27 MB of STL collisions).
LEAN_MESH_BYTES = 2_000_000
FPS = 30.0
MAX_FRAMES = 1800
MAX_PATH_POINTS = 600
FOV_DEG = 75.0  # vertical field of view of meshcat's default camera
ASPECT = 4.0 / 3.0  # window shape the camera is framed for; wider windows add room
BACKGROUND = (0.84, 0.87, 0.91)
REFERENCE_RGB = 0xC2188F
ACTUAL_RGB = 0x202020
GRID_RGB = 0x9DA3AC
DEFAULT_RGBA = (0.75, 0.75, 0.78, 1.0)


@dataclass(frozen=True)
class Motion:
    """What the page animates.

    Attributes:
        t: sample times in [s], increasing, starting at 0.
        q: joint values per DOF at those times in [rad] or [m], shape (len(t), nv).
        reference: reference end-effector positions in the world frame in [m], (n, 3).
        caption: one line shown on the page.
    """

    t: np.ndarray
    q: np.ndarray
    reference: np.ndarray
    caption: str = ""

    @classmethod
    def from_result(cls, result: PlanResult) -> Motion:
        """The recorded closed-loop motion of a plan and its polynomial reference."""
        problem = result.plan.problem
        robot = problem.robot
        ro = result.rollout
        n = min(MAX_PATH_POINTS, max(2, int(math.ceil(result.t_f * FPS * 4)) + 1))
        dt = result.t_f / (n - 1)
        p_base, _, _ = problem.reference(result.t_f).sample(dt, n)
        R, p = robot.base_placement.rotation, robot.base_placement.translation
        order = ORDER_NAMES.get(problem.order, f"order {problem.order}")
        caption = f"{robot.name}: T_f = {result.t_f:.4f} s, {order} reference"
        return cls(ro.t, ro.q, p_base @ R.T + p, caption)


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
    scene = _Scene(robot, geom_model, motion)
    scene.draw(vis)
    window.caption = f"{motion.caption} (geometry: {kind})" if motion.caption else kind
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
            match = re.search(r"Mesh (.+) could not be found", str(exc))
            if match is None or match.group(1) in missing:
                raise
            missing.append(match.group(1))
            logger.warning(
                "warning: mesh '%s' of %s (%s geometry) was not found; the page shows the "
                "robot without it (for package:// paths, add the folder that holds the "
                "package with --package-dir, package_dirs in Python, or to ROS_PACKAGE_PATH)",
                match.group(1),
                robot.name,
                kind,
            )
            xml = _drop_mesh(xml, kind, match.group(1))
    if robot.locked_joint_ids:
        _, geom = pin.buildReducedModel(
            robot.full_model, geom, robot.locked_joint_ids, robot.q_lock_reference
        )
    return geom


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

    def __init__(self, robot: RobotModel, geom_model: pin.GeometryModel, motion: Motion):
        self.robot = robot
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
        for i, obj in enumerate(self.geom.geometryObjects):
            parts = None
            try:
                parts = meshcat_parts(obj)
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
            rgba = obj.meshColor if obj.meshColor is not None else DEFAULT_RGBA
            if len(parts) == 1:
                g, M = parts[0]
                root[name].set_object(_fixed(g, M), _material(rgba))
            else:
                for j, (g, M) in enumerate(parts):
                    root[name][f"part{j}"].set_object(_fixed(g, M), _material(rgba))

        anim = Animation(default_framerate=self.fps)
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        corners = self._corners()
        for k, dofs in enumerate(self.frame_q):
            poses = self.placements(dofs)
            with anim.at_frame(root, k) as frame:
                for i, name in names:
                    frame[name].set_transform(poses[i])
            for i, _ in names:
                pts = corners[i] @ poses[i][:3, :3].T + poses[i][:3, 3]
                lo, hi = np.minimum(lo, pts.min(axis=0)), np.maximum(hi, pts.max(axis=0))
        first = self.placements(self.frame_q[0])
        for i, name in names:
            root[name].set_transform(first[i])

        step = max(1, int(math.ceil(len(self.motion.t) / MAX_PATH_POINTS)))
        rows = np.r_[np.arange(0, len(self.motion.t), step), len(self.motion.t) - 1]
        actual = self.tip_path(self.motion.q[rows])
        reference = np.asarray(self.motion.reference, dtype=float)
        paths = (("reference", reference, REFERENCE_RGB), ("actual", actual, ACTUAL_RGB))
        for label, pts, rgb in paths:
            vis["paths"][label].set_object(
                mg.Line(
                    mg.PointsGeometry(pts.T.astype(np.float32)),
                    mg.LineBasicMaterial(color=rgb),
                )
            )
            lo, hi = np.minimum(lo, pts.min(axis=0)), np.maximum(hi, pts.max(axis=0))
        size = float(np.linalg.norm(hi - lo))
        goal = reference[-1]
        vis["paths"]["goal"].set_object(
            mg.Sphere(max(0.01, 0.012 * size)), mg.MeshPhongMaterial(color=REFERENCE_RGB)
        )
        vis["paths"]["goal"].set_transform(_translate(goal))

        self._frame_camera(vis, lo, hi)
        vis["floor"].set_object(_floor_grid(lo, hi))
        vis["/Grid"].set_property("visible", False)
        vis["/Background"].set_property("top_color", list(BACKGROUND))
        vis["/Background"].set_property("bottom_color", list(BACKGROUND))
        vis["/Axes"].set_property("visible", False)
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

    def _frame_camera(self, vis, lo: np.ndarray, hi: np.ndarray) -> None:
        """Aim meshcat's orbit camera at the centre of the swept volume.

        meshcat 0.3.2 orbits about the world origin and offers no command for the orbit
        target, so the scene (robot, paths, grid) is shifted to put its centre there.
        """
        centre = 0.5 * (lo + hi)
        extent = hi - lo
        radius = max(0.5 * float(np.linalg.norm(extent)), 0.05)
        if extent[2] < 0.3 * max(extent[0], extent[1]):
            view = np.array([0.12, -0.6, 1.0])  # flat motion: from above, tilted
        else:
            view = np.array([1.2, 0.9, 0.6])
        view /= np.linalg.norm(view)
        eye = _fit_distance(view, 0.5 * extent, radius) * view
        shift = _translate(-centre)
        vis.set_transform(shift)
        # The camera sits in /Cameras/default/rotated, turned +90 deg about x (y up).
        vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(eye[0]), float(eye[2]), float(-eye[1])]
        )


def _fit_distance(view: np.ndarray, half: np.ndarray, radius: float) -> float:
    """Smallest camera distance in [m] along unit ``view`` from the box centre at which
    every corner of the box (half sizes ``half``) lies inside the middle 85 % of a
    :data:`ASPECT` (width / height) view with meshcat's vertical field of view."""
    corners = np.array(np.meshgrid(*np.stack([-half, half], axis=1), indexing="ij"))
    corners = corners.reshape(3, -1).T
    forward = -view
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    focal = 1.0 / math.tan(math.radians(FOV_DEG) / 2)

    def fits(distance: float) -> bool:
        d = corners - distance * view
        depth = d @ forward
        if np.any(depth <= 1e-6):
            return False
        spread = focal * np.maximum(np.abs(d @ right) / ASPECT, np.abs(d @ up)) / depth
        return bool(np.all(spread <= 0.85))

    lo, hi = 0.05 * radius, 20.0 * radius
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if fits(mid) else (mid, hi)
    return hi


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
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#caption {{ position: absolute; left: 8px; bottom: 8px; font: 13px sans-serif;
  color: #222; background: rgba(255, 255, 255, 0.75); padding: 3px 6px; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="caption">{caption} &middot;
<span style="color:{reference}">&#9473; reference path</span>
<span style="color:{actual}">&#9473; simulated path</span>
&middot; drag to orbit; add #t=SECONDS to the address to freeze a moment</div>
<script>
{bundle}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
(function () {{
  var scene = [
{scene}
  ];
  scene.forEach(function (text) {{
    var raw = atob(text);
    var bytes = new Uint8Array(raw.length);
    for (var i = 0; i < raw.length; i++) bytes[i] = raw.charCodeAt(i);
    viewer.handle_command_bytearray(bytes);
  }});
  function freezeAtFragment() {{
    var m = /(?:^#|[#&])t=([0-9.eE+-]+)/.exec(window.location.hash);
    if (m && isFinite(parseFloat(m[1]))) {{
      viewer.animator.pause();
      viewer.animator.seek(parseFloat(m[1]));
    }}
  }}
  freezeAtFragment();
  window.addEventListener("hashchange", freezeAtFragment);
}})();
</script>
</body>
</html>
"""
