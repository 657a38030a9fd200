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
import warnings
from dataclasses import dataclass
from html import escape
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from planner.core.extras import require
from planner.core.io import atomic_write_text
from planner.output.geometry import (
    choose_geometry,
    collada_parts,
    fixed,
    geometry_colours,
    material,
    meshcat_parts,
    translate,
)
from planner.output.geometry import rgb as rgb_int
from planner.output.html_page import PAGE
from planner.reference.polynomial import ORDER_NAMES

if TYPE_CHECKING:
    from planner.model.robot import RobotModel
    from planner.output.result import PlanResult

logger = logging.getLogger(__name__)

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
    obstacles: tuple = ()
    closest: tuple | None = None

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
        obstacles, closest = (), None
        cm = problem.collision
        if cm is not None:
            obstacles = tuple(cm.obstacle_objects())
            clear = [m for m in result.feasibility.margins if m.quantity == "clearance"]
            if clear and math.isfinite(clear[0].time):
                k = min(len(ro.t) - 1, int(round(clear[0].time / problem.settings.dt)))
                closest = cm.closest_points(ro.q[k], clear[0].bodies)
        return cls(ro.t, ro.q, p_base @ R.T + p, caption, float(result.t_f), active, at,
                   obstacles, closest)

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
    """The standalone HTML page animating ``motion`` of ``robot``.

    Raises:
        MissingExtra: meshcat is not installed (``pip install 'cl-planner[html]'``).
    """
    require("html")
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


# ------------------------------------------------------------------ colours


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
                root[name].set_object(fixed(g, M), material(c))
            else:
                for j, (g, M, c) in enumerate(parts):
                    root[name][f"part{j}"].set_object(fixed(g, M), material(c))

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
        cell = [np.asarray(o.placement.translation)[None] for o in self.motion.obstacles]
        points = np.vstack([*swept, *cell, reference, actual])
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
        vis["paths"]["goal"].set_transform(translate(goal))
        vis["paths"]["goal_halo"].set_object(
            mg.Sphere(7.0 * radius),
            mg.MeshBasicMaterial(color=REFERENCE_RGB, opacity=0.25, transparent=True),
        )
        vis["paths"]["goal_halo"].set_transform(translate(goal))

        self._draw_cell(vis, radius)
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

    def _draw_cell(self, vis, radius: float) -> None:
        """The scene's obstacles (translucent, in their colours) and the closest approach
        of the motion (two red dots and the segment between them)."""
        import meshcat.geometry as mg

        for obj in self.motion.obstacles:
            parts = meshcat_parts(obj) or []
            rgba = tuple(float(c) for c in obj.meshColor)
            for j, (g, M) in enumerate(parts):
                node = vis["cell"][obj.name.replace("/", "_")][f"part{j}"]
                node.set_object(fixed(g, M), mg.MeshLambertMaterial(
                    color=rgb_int(rgba), opacity=rgba[3], transparent=rgba[3] < 1.0))
                node.set_transform(obj.placement.homogeneous)
        if self.motion.closest is not None:
            a, b = self.motion.closest
            for label, pt in (("a", a), ("b", b)):
                vis["cell"]["closest"][label].set_object(
                    mg.Sphere(2.5 * radius), mg.MeshBasicMaterial(color=0xE53935))
                vis["cell"]["closest"][label].set_transform(translate(pt))
            vis["cell"]["closest"]["segment"].set_object(mg.Line(
                mg.PointsGeometry(np.array([a, b]).T.astype(np.float32)),
                mg.LineBasicMaterial(color=0xE53935)))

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
        vis.set_transform(translate(-target))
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
        return PAGE.format(
            title=escape(self.caption or "cl-planner motion"),
            caption=escape(self.caption),
            player=json.dumps(self.player).replace("</", "<\\/"),
            bar=BAR_PX,
            reference=f"#{REFERENCE_RGB:06x}",
            actual=f"#{ACTUAL_RGB:06x}",
            bundle=bundle,
            scene=scene,
        )


