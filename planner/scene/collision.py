"""Collision model of a robot in its work cell, and the clearance of a simulated motion.

Bodies: the robot's ``<collision>`` elements (Pinocchio ``GeometryModel``, reduced like
the robot model when joints are locked), each mesh replaced by its convex hull (coal's
qhull): the hull contains the mesh, so every distance is at most the mesh's and the check
stays conservative, at 2-15 µs per pair instead of about 120 µs for a mesh BVH. The
obstacles of the :class:`~planner.scene.obstacles.Scene` are fixed to the world.

Pairs checked: every robot body with every obstacle, and every two robot bodies, except
bodies on the same joint (welded by fixed joints or by locking), bodies of adjacent links
(one link's joint is the other's parent), SRDF ``<disable_collisions>`` pairs, the
scene's ``ignore`` pairs, and pairs that no joint moves (the base against an obstacle:
their distance is the same along every motion).

Clearance of a run (:meth:`CollisionModel.clearance`), docs/modelling.md ("Clearance"):
the distance d_p(t) of pair p changes at most at the rate V_p = Σ_j v̄_j C_pj, v̄_j the
larger of joint j's velocity limit and the run's peak |q̇_j| [rad/s or m/s], C_pj a
lever arm that bounds the speed of any point of the pair's bodies, relative to each
other, per unit speed of joint j (:attr:`CollisionModel.levers`). Conservative
advancement: after computing d_p at tick k, the pair is next computed at tick
k + max(1, ⌊(d_p − θ) / (V_p h)⌋): in between d_p ≥ θ, the threshold. θ is the smallest
distance found so far minus a tolerance (2 mm + 20 % of its excess over the clearance),
never above the clearance, so the tick minimum is found to that tolerance and whether any
tick breaks the clearance exactly. Between two consecutive computed ticks,
d_p ≥ (d_k + d_{k+1} − V_p h) / 2; a contact between ticks is impossible when that is
positive, which is checked too.
"""

from __future__ import annotations

import heapq
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from planner.core.exceptions import ConfigError, option
from planner.model.robot import RobotModel
from planner.scene.obstacles import Obstacle, Scene

DEFAULT_CLEARANCE = 0.01  # [m]
# the smallest distance is found to within TOLERANCE[0] [m] + TOLERANCE[1] x its excess
# over the clearance (exactly when below the clearance); SEARCH_TOLERANCE for the GA's
# runs, which need only whether the clearance holds (and by how much when it does not)
TOLERANCE = (0.002, 0.2)
SEARCH_TOLERANCE = (0.002, 0.9)


@dataclass(frozen=True)
class ClearanceResult:
    """The clearance of one run.

    Attributes:
        distance: smallest distance found at the ticks [m] (negative: penetration).
        time: when [s].
        bodies: the two bodies of that pair.
        between: the smallest lower bound between two consecutive computed ticks [m].
        between_time: the start of that interval [s].
        between_bodies: its pair.
        contact: (time [s], body, body) of the first contact (d <= 0, at a tick or
            possible between two), or None.
        queries: distance computations made.
    """

    distance: float
    time: float
    bodies: tuple[str, str]
    between: float
    between_time: float
    between_bodies: tuple[str, str]
    contact: tuple[float, str, str] | None
    queries: int


def _convex(geometry):
    """The convex hull of a mesh geometry (the geometry itself otherwise)."""
    import coal

    if not isinstance(geometry, coal.BVHModelBase):
        return geometry
    pts = list(np.asarray(geometry.vertices(), dtype=float))
    return coal.Convex.convexHull(pts, False, "Qt")


def _shape(ob: Obstacle):
    import coal

    if ob.shape == "box":
        return coal.Box(*ob.size)
    if ob.shape == "sphere":
        return coal.Sphere(ob.size[0])
    if ob.shape == "cylinder":
        return coal.Cylinder(ob.size[0], ob.size[1])
    try:
        return coal.MeshLoader().load(ob.file, np.array(ob.scale))
    except Exception as exc:  # coal raises a bare RuntimeError or ValueError
        raise ConfigError(f"obstacle '{ob.name}': mesh '{ob.file}' cannot be read: "
                          f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}"
                          ) from None


def obstacle_placement(ob: Obstacle) -> pin.SE3:
    """Pose of an obstacle in the base frame."""
    return pin.SE3(pin.rpy.rpyToMatrix(*ob.rpy), np.array(ob.xyz, dtype=float))


def robot_geometry(robot: RobotModel) -> pin.GeometryModel:
    """The robot's collision geometry, matching ``robot.model``."""
    if not robot.urdf_xml:
        raise ConfigError(
            f"robot '{robot.name}' was given as a pinocchio.Model, which has no collision "
            f"geometry; give its URDF to plan with {option('scene')}"
        )
    try:
        geom = pin.buildGeomFromUrdfString(robot.full_model, robot.urdf_xml,
                                           pin.GeometryType.COLLISION,
                                           package_dirs=list(robot.package_dirs))
    except ValueError as exc:
        raise ConfigError(f"collision geometry of '{robot.name}': "
                          f"{str(exc).splitlines()[0]}; give {option('package_dir')}") from None
    if robot.locked_joint_ids:
        _, geom = pin.buildReducedModel(robot.full_model, geom, robot.locked_joint_ids,
                                        robot.q_lock_reference)
    return geom


def srdf_pairs(path: str | Path) -> set[frozenset[str]]:
    """The ``<disable_collisions link1 link2>`` pairs of an SRDF file."""
    try:
        root = ET.parse(str(path)).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ConfigError(f"SRDF '{path}' cannot be read: {exc}") from None
    return {frozenset((e.get("link1", ""), e.get("link2", "")))
            for e in root.iter("disable_collisions")}


def default_srdf(robot: RobotModel) -> str | None:
    """The SRDF beside the URDF (``../srdf/<robot name>.srdf``, the layout of
    example-robot-data and ROS description packages), if there is one."""
    if not robot.urdf_path:
        return None
    f = Path(robot.urdf_path).resolve().parent.parent / "srdf" / f"{robot.name}.srdf"
    return str(f) if f.is_file() else None


class CollisionModel:
    """Robot bodies and obstacles, the pairs to check, and their speed bounds.

    Args:
        robot: the robot.
        scene: the work cell.
        clearance: the smallest allowed distance [m].
    """

    def __init__(self, robot: RobotModel, scene: Scene, clearance: float = DEFAULT_CLEARANCE):
        if not (math.isfinite(clearance) and clearance >= 0):
            raise ConfigError(f"{option('clearance')} {clearance!r} must be >= 0 [m]")
        self.robot = robot
        self.scene = scene
        self.clearance = float(clearance)
        model = robot.model
        geom = robot_geometry(robot)
        for obj in geom.geometryObjects:
            obj.geometry = _convex(obj.geometry)
        self.n_robot = geom.ngeoms
        names = [model.frames[o.parentFrame].name for o in geom.geometryObjects]
        base = robot.base_placement
        for ob in scene.obstacles:
            if ob.name in names:
                raise ConfigError(f"{scene.source}: obstacle '{ob.name}' has the name of a "
                                  f"link of '{robot.name}'; rename it")
            obj = pin.GeometryObject(ob.name, 0, 0, base * obstacle_placement(ob), _shape(ob))
            obj.meshColor = np.array(ob.colour)
            if ob.shape == "mesh":
                obj.meshPath, obj.meshScale = ob.file, np.array(ob.scale)
            geom.addGeometryObject(obj)
            names.append(ob.name)
        self.names = names
        self.obstacle_names = {ob.name for ob in scene.obstacles}
        self.joint = [o.parentJoint for o in geom.geometryObjects]
        srdf = scene.srdf if scene.srdf is not None else default_srdf(robot)
        self.srdf = srdf or None
        skip = srdf_pairs(srdf) if srdf else set()
        skip |= {frozenset(p) for p in scene.ignore}
        known = set(names)
        for a, b in scene.ignore:
            for n in (a, b):
                if n not in known:
                    raise ConfigError(f"{scene.source}: ignore names '{n}', which is neither a "
                                      f"collision body nor an obstacle")
        parents = model.parents
        pairs = []
        for i in range(geom.ngeoms):
            for j in range(i + 1, geom.ngeoms):
                ji, jj = self.joint[i], self.joint[j]
                if ji == jj:
                    continue  # one body, or two that no joint moves
                if j < self.n_robot and (parents[ji] == jj or parents[jj] == ji):
                    continue  # adjacent links
                if frozenset((names[i], names[j])) in skip:
                    continue
                pairs.append((i, j))
        for i, j in pairs:
            geom.addCollisionPair(pin.CollisionPair(i, j))
        self.pairs = pairs
        self.geom = geom
        self.gdata = pin.GeometryData(geom)
        self.data = model.createData()
        self.levers = self._levers()

    # ------------------------------------------------------------------ bounds
    def _levers(self) -> np.ndarray:
        """C (pairs x nv): the speed of any point of a pair's bodies relative to each
        other is at most Σ_j |q̇_j| C_pj [m/s].

        For a revolute joint j above body g, a point x of g is at most R_jg from j's
        axis: the lengths of the joint placements from j down to g's joint (a prismatic
        joint adds its largest travel), plus g's placement and bounding radius (coal's
        local AABB). A prismatic joint moves every point below it at |q̇_j|. Only joints
        below the two bodies' common ancestor move them relative to each other.
        """
        model, geom = self.robot.model, self.geom
        radius = []
        for obj in geom.geometryObjects:
            g = obj.geometry
            g.computeLocalAABB()
            radius.append(float(np.linalg.norm(obj.placement.translation)
                                + np.linalg.norm(g.aabb_center) + g.aabb_radius))
        lim = self.robot.limits

        def travel(j: int) -> float:
            v = model.idx_vs[j]
            return float(max(abs(lim.lower[v]), abs(lim.upper[v]))) if model.joints[j].nv else 0.0

        def prismatic(j: int) -> bool:
            return "P" in model.joints[j].shortname().replace("JointModel", "")[:2]

        def chain(j: int) -> list[int]:
            out = []
            while j > 0:
                out.append(j)
                j = model.parents[j]
            return out  # from j up to the first joint

        def arms(body: int, stop: set[int]) -> dict[int, float]:
            """Lever arm of each joint above ``body`` and below the common ancestor."""
            out: dict[int, float] = {}
            reach = radius[body]
            for j in chain(self.joint[body]):
                if j in stop:
                    break
                out[j] = 1.0 if prismatic(j) else reach
                reach += float(np.linalg.norm(model.jointPlacements[j].translation))
                if prismatic(j):
                    reach += travel(j)
            return out

        C = np.zeros((len(self.pairs), model.nv))
        for p, (a, b) in enumerate(self.pairs):
            common = set(chain(self.joint[a])) & set(chain(self.joint[b]))
            for body in (a, b):
                for j, arm in arms(body, common).items():
                    if model.joints[j].nv == 1:
                        C[p, model.idx_vs[j]] += arm
        return C

    def travel_bounds(self, v: np.ndarray, dt: float) -> np.ndarray:
        """S (pairs x ticks) [m]: S[p, k] bounds how far pair p's distance can move over
        [0, t_k] (cumulative), so that over [t_a, t_b] it moves at most S[p, b] - S[p, a].

        Over the tick [t_i, t_i+1] joint j is taken to move at most at
        max(|q̇_j(t_i)|, |q̇_j(t_i+1)|) + δ_j, δ_j the largest change of q̇_j in one tick
        over the run: the speed is smooth within a tick (the torque is held), so it
        cannot leave the range of its two ends by more than one tick's change.
        """
        a = np.abs(v)
        n = len(v)
        if n < 2:
            return np.zeros((len(self.pairs), n))
        delta = np.max(np.abs(np.diff(v, axis=0)), axis=0)
        ends = (np.maximum(a[:-1], a[1:]) + delta) * dt  # (ticks-1, nv)
        # S = C E^T with E the cumulative joint travel (ticks, nv): the sum over the ticks
        # on the small (ticks, nv) array rather than on (pairs, ticks); without BLAS (tiny
        # products, whose threads only contend)
        E = np.zeros((n, ends.shape[1]))
        np.cumsum(ends, axis=0, out=E[1:])
        return np.einsum("pj,kj->pk", self.levers, E)

    # ------------------------------------------------------------------ distances
    def pair_names(self, p: int) -> tuple[str, str]:
        """The two bodies of pair ``p``."""
        a, b = self.pairs[p]
        return self.names[a], self.names[b]

    def _place(self, q: np.ndarray) -> None:
        pin.updateGeometryPlacements(self.robot.model, self.data, self.geom, self.gdata, q)

    def _distance(self, p: int) -> float:
        return float(pin.computeDistance(self.geom, self.gdata, p).min_distance)

    def _configurations(self, dofs: np.ndarray) -> np.ndarray:
        """Pinocchio configurations (ticks x nq) of per-DOF values (ticks x nv)."""
        robot = self.robot
        if robot.nq == robot.nv:
            return np.asarray(dofs, dtype=float)
        return np.array([robot.q_from_dofs(x) for x in dofs])

    def distances(self, q: np.ndarray) -> np.ndarray:
        """Distance of every pair [m] at configuration ``q`` (Pinocchio, nq)."""
        self._place(q)
        return np.array([self._distance(p) for p in range(len(self.pairs))])

    def obstacle_objects(self) -> list:
        """The obstacles' geometry objects (world placements, colours)."""
        return list(self.geom.geometryObjects)[self.n_robot:]

    def closest_points(self, dofs: np.ndarray, bodies: tuple[str, str]
                       ) -> tuple[np.ndarray, np.ndarray] | None:
        """The nearest points [m, world] of the pair of ``bodies`` at ``dofs``."""
        for p in range(len(self.pairs)):
            if set(self.pair_names(p)) == set(bodies):
                self._place(self.robot.q_from_dofs(dofs))
                r = pin.computeDistance(self.geom, self.gdata, p)
                return np.array(r.getNearestPoint1()), np.array(r.getNearestPoint2())
        return None

    def check_configuration(self, dofs: np.ndarray, what: str) -> None:
        """Raise ConfigError when two bodies are in contact, or closer than the
        clearance, at ``dofs`` (one value per DOF)."""
        if not self.pairs:
            return
        d = self.distances(self.robot.q_from_dofs(dofs))
        p = int(np.argmin(d))
        a, b = self.pair_names(p)
        if d[p] <= 0.0:
            raise ConfigError(f"the {what} is in collision: '{a}' and '{b}' touch "
                              f"(distance {d[p] * 1e3:.1f} mm)")
        if d[p] < self.clearance:
            raise ConfigError(
                f"the {what} is closer than the clearance: '{a}' and '{b}' are "
                f"{d[p] * 1e3:.1f} mm apart, {option('clearance')} is "
                f"{self.clearance * 1e3:g} mm")

    def clearance_of(self, q: np.ndarray, v: np.ndarray, dt: float,
                     tolerance: tuple[float, float] = TOLERANCE) -> ClearanceResult:
        """The clearance along a run (module docstring): ``q`` and ``v`` per tick
        (ticks x nv, per DOF), ``dt`` the tick [s]; the smallest distance within
        ``tolerance`` (:data:`TOLERANCE`) above the clearance, exact below it."""
        n, n_pairs = len(q), len(self.pairs)
        inf = float("inf")
        if n_pairs == 0 or n == 0:
            return ClearanceResult(inf, 0.0, ("", ""), inf, 0.0, ("", ""), None, 0)
        S = self.travel_bounds(v, dt)  # (pairs, ticks)
        rows = list(S)
        c = self.clearance
        qs = self._configurations(q)
        last_k = [-2] * n_pairs
        last_d = [0.0] * n_pairs
        best, best_k, best_p = inf, 0, 0
        low, low_k, low_p = inf, 0, 0
        contact = None
        queries = 0
        place, distance = self._place, self._distance
        pop, push = heapq.heappop, heapq.heappush
        tol0, tol1 = tolerance
        heap = [(0, p) for p in range(n_pairs)]
        while heap[0][0] < n:
            k, p = pop(heap)
            batch = [p]
            while heap and heap[0][0] == k:
                batch.append(pop(heap)[1])
            place(qs[k])
            ds = [distance(p) for p in batch]
            queries += len(batch)
            for p, d in zip(batch, ds, strict=True):
                if d < best:
                    best, best_k, best_p = d, k, p
                if last_k[p] == k - 1:
                    row = rows[p]
                    lb = (last_d[p] + d - (row[k] - row[k - 1])) / 2.0
                    if lb < low:
                        low, low_k, low_p = lb, k - 1, p
                    if contact is None and lb <= 0.0 < d:
                        contact = ((k - 1) * dt, *self.pair_names(p))
                if contact is None and d <= 0.0:
                    contact = (k * dt, *self.pair_names(p))
                last_k[p] = k
                last_d[p] = d
            theta = best if best <= c else max(c, best - tol0 - tol1 * (best - c))
            for p, d in zip(batch, ds, strict=True):
                row = rows[p]
                nxt = int(row.searchsorted(row[k] + (d - theta), "right")) - 1
                push(heap, (nxt if nxt > k else k + 1, p))
        return ClearanceResult(best, best_k * dt, self.pair_names(best_p), low, low_k * dt,
                               self.pair_names(low_p), contact, queries)
