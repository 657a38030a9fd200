"""Cross-check of a plan in an independent engine: MuJoCo (``plan --cross-check mujoco``).

The planned reference (the same p_d, R_d and rates, sampled at every controller tick)
is run again under the same torque law, computed at every tick from MuJoCo's own
kinematics and dynamics, and integrated by MuJoCo; the limits and the arrival are then
judged on MuJoCo's motion as on the planner's, and each limit's peak in both engines is
reported with their difference as a percentage of the limit.

The MuJoCo model is the plan's URDF (:attr:`RobotModel.urdf_xml`) with

* every ``<visual>`` and ``<collision>`` removed (only the inertial model matters, and
  meshes MuJoCo cannot read are never opened), and
  ``<mujoco><compiler discardvisual="true" fusestatic="false"/></mujoco>`` added, so that
  each link stays a body;
* every joint the plan locks made ``fixed`` at its locked value (its origin turned or
  shifted along its axis by that value);
* a site at the end-effector frame, placed in the body of the frame's parent joint as in
  Pinocchio (a URDF joint's frame is its child link's frame in both engines);
* joint damping, friction loss and stiffness 0, armature Pinocchio's (0 from a URDF),
  joint limits and contacts off (the limits are judged, not enforced), the gravity of
  the Pinocchio model, the integration step 1 / (rate x substeps), MuJoCo's RK4
  integrator, and the torque applied as a generalised force (``qfrc_applied``) held over
  each controller period (zero-order hold, as in the planner).

The torque law at every tick, from MuJoCo only: the site's position, rotation and
Jacobian (``mj_jacSite``, world-aligned as Pinocchio's LOCAL_WORLD_ALIGNED), the gravity
torque G(q) (``qfrc_bias`` at zero velocity), for ``osc`` also M(q) (``mj_fullM``),
c = qfrc_bias - G and J_dot q_dot (``mj_jacDot``); the orientation error log3(R_d R^T)
from MuJoCo's quaternion difference (``mju_subQuat``, turned into world axes). The
joint-space laws (``jpd``, ``ctc``) track the plan's joint reference q_d, qd_d, qdd_d
(:meth:`planner.control.base.Controller.feed`) with MuJoCo's G(q), and for ``ctc`` its
M(q) and c; ``jtc`` uses no model (its integral term I carried from tick to tick). The
formulas are those of docs/modelling.md (``planner/control/``).

Planner and MuJoCo integrate with different methods (Heun or RK4 against MuJoCo's RK4)
of the same step, so their peaks differ by the integration error (docs/cross-check.md).
"""

from __future__ import annotations

import math
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.core.exceptions import ConfigError

if TYPE_CHECKING:
    from planner.evaluation.problem import PlanningProblem
    from planner.model.robot import RobotModel
    from planner.output.result import PlanResult

ENGINES = ("mujoco",)
EXTRA = 'pip install "cl-planner[mujoco]"'
AGREEMENT = 0.5  # [% of the limit] the documented agreement of the two engines


def require_mujoco():
    """The ``mujoco`` module, or the one-line error naming the extra.

    Raises:
        ConfigError: mujoco is not installed (exit 2).
    """
    try:
        import mujoco
    except ImportError:
        raise ConfigError(f"--cross-check mujoco needs the mujoco package; {EXTRA}") from None
    return mujoco


# ------------------------------------------------------------------ the model
def _rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), \
        math.cos(y), math.sin(y)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def _matrix_rpy(R: np.ndarray) -> tuple[float, float, float]:
    """URDF roll, pitch, yaw (R = Rz(y) Ry(p) Rx(r)) of a rotation matrix."""
    p = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if abs(math.cos(p)) < 1e-12:  # gimbal lock: put all of the turn in yaw
        return 0.0, p, math.atan2(-R[0, 1], R[1, 1])
    return math.atan2(R[2, 1], R[2, 2]), p, math.atan2(R[1, 0], R[0, 0])


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    a = axis / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def _numbers(text: str | None, default: tuple[float, ...]) -> np.ndarray:
    return np.array([float(x) for x in text.split()]) if text else np.array(default)


def mujoco_urdf(robot: RobotModel) -> str:
    """The URDF text MuJoCo loads for ``robot`` (module docstring): no geometry, locked
    joints fixed at their values, the MuJoCo compiler options inside ``<robot>``."""
    if not robot.urdf_xml:
        raise ConfigError(
            "--cross-check mujoco needs the robot's URDF; a robot built from a "
            "pinocchio.Model has none"
        )
    root = ET.fromstring(robot.urdf_xml)
    for link in root.findall("link"):
        for tag in ("visual", "collision"):
            for e in link.findall(tag):
                link.remove(e)
    for joint in root.findall("joint"):
        name = joint.get("name")
        if name not in robot.locked:
            continue
        value = float(robot.locked[name])
        kind = joint.get("type")
        origin = joint.find("origin")
        if origin is None:
            origin = ET.SubElement(joint, "origin")
        xyz = _numbers(origin.get("xyz"), (0.0, 0.0, 0.0))
        R = _rpy_matrix(_numbers(origin.get("rpy"), (0.0, 0.0, 0.0)))
        axis_tag = joint.find("axis")
        axis = _numbers(None if axis_tag is None else axis_tag.get("xyz"), (1.0, 0.0, 0.0))
        if kind in ("revolute", "continuous"):
            R = R @ _axis_rotation(axis, value)
        elif kind == "prismatic":
            xyz = xyz + R @ (axis / np.linalg.norm(axis)) * value
        joint.set("type", "fixed")
        origin.set("xyz", " ".join(repr(float(x)) for x in xyz))
        origin.set("rpy", " ".join(repr(float(x)) for x in _matrix_rpy(R)))
        for tag in ("limit", "mimic", "dynamics", "axis", "safety_controller", "calibration"):
            for e in joint.findall(tag):
                joint.remove(e)
    for e in root.findall("mujoco"):
        root.remove(e)
    extra = ET.Element("mujoco")
    ET.SubElement(extra, "compiler", discardvisual="true", fusestatic="false")
    root.insert(0, extra)
    return ET.tostring(root, encoding="unicode")


@dataclass
class MujocoArm:
    """A compiled MuJoCo model of a plan's robot and the index maps to the planner's.

    Attributes:
        model, data: MuJoCo's model and data; ``gravity_data`` a second data for G(q).
        site: the end-effector site id; ``body``: its body id.
        qpos, dof: MuJoCo qpos and dof address of each planner DOF (in planner order).
    """

    mujoco: Any
    model: Any
    data: Any
    gravity_data: Any
    site: int
    body: int
    qpos: np.ndarray
    dof: np.ndarray


def build_arm(robot: RobotModel, step: float) -> MujocoArm:
    """MuJoCo model of ``robot`` integrated with RK4 at ``step`` [s] (module docstring).

    Raises:
        ConfigError: mujoco is missing, or it cannot load the URDF (its message, one line).
    """
    mujoco = require_mujoco()
    try:
        spec = mujoco.MjSpec.from_string(mujoco_urdf(robot))
    except Exception as exc:  # noqa: BLE001 - MuJoCo raises ValueError with its reason
        raise ConfigError(f"--cross-check mujoco: MuJoCo cannot load the URDF: "
                          f"{' '.join(str(exc).split())}") from None
    frame = robot.model.frames[robot.frame_id]
    parent = robot.model.names[frame.parentJoint]
    child = _child_link(robot, parent)
    body = spec.body(child)
    if body is None:
        raise ConfigError(f"--cross-check mujoco: MuJoCo has no body '{child}'")
    pl = frame.placement
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(pl.rotation).reshape(-1))
    body.add_site(name="cl_planner_tool", pos=pl.translation.copy(), quat=quat)
    try:
        model = spec.compile()
    except Exception as exc:  # noqa: BLE001
        raise ConfigError(f"--cross-check mujoco: MuJoCo cannot compile the URDF: "
                          f"{' '.join(str(exc).split())}") from None
    model.opt.timestep = step
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.opt.gravity[:] = np.asarray(robot.model.gravity.linear, dtype=float)
    off = mujoco.mjtDisableBit
    model.opt.disableflags |= int(off.mjDSBL_CONTACT) | int(off.mjDSBL_LIMIT) | \
        int(off.mjDSBL_EQUALITY) | int(off.mjDSBL_FRICTIONLOSS)
    model.dof_damping[:] = 0.0
    model.dof_frictionloss[:] = 0.0
    model.jnt_stiffness[:] = 0.0
    model.dof_armature[:] = 0.0
    qpos, dof = [], []
    for j, name in enumerate(robot.dof_names):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise ConfigError(f"--cross-check mujoco: MuJoCo has no joint '{name}'")
        qpos.append(int(model.jnt_qposadr[jid]))
        dof.append(int(model.jnt_dofadr[jid]))
        model.dof_armature[dof[-1]] = float(robot.model.armature[robot.model.joints[
            robot.model.getJointId(name)].idx_v])
        del j
    if model.nv != robot.nv:
        raise ConfigError(
            f"--cross-check mujoco: MuJoCo's model has {model.nv} degrees of freedom, the "
            f"plan's {robot.nv}"
        )
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "cl_planner_tool")
    return MujocoArm(mujoco, model, mujoco.MjData(model), mujoco.MjData(model), site,
                     int(model.site_bodyid[site]), np.array(qpos), np.array(dof))


def _child_link(robot: RobotModel, joint: str) -> str:
    root = ET.fromstring(robot.urdf_xml)
    for e in root.findall("joint"):
        if e.get("name") == joint:
            return str(e.find("child").get("link"))
    raise ConfigError(f"--cross-check mujoco: joint '{joint}' is not in the URDF")


# ------------------------------------------------------------------ the run
def _rotation_error(mujoco, R_d: np.ndarray, R: np.ndarray) -> np.ndarray:
    """log3(R_d R^T) in world axes, from MuJoCo's quaternion difference."""
    qd, q = np.zeros(4), np.zeros(4)
    mujoco.mju_mat2Quat(qd, np.ascontiguousarray(R_d).reshape(-1))
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).reshape(-1))
    local = np.zeros(3)
    mujoco.mju_subQuat(local, qd, q)  # q * quat(local) = qd: log(R^T R_d) in the frame
    return R @ local


def _full_inertia(mujoco, m, d, out: np.ndarray) -> None:
    """The dense joint inertia M(q) into ``out``: ``mj_fullM(m, d, out)`` from MuJoCo 4
    on, ``mj_fullM(m, out, d.qM)`` before."""
    if hasattr(d, "qM"):
        mujoco.mj_fullM(m, out, d.qM)
    else:
        mujoco.mj_fullM(m, d, out)


@dataclass
class EngineRun:
    """One engine's closed-loop motion of a plan.

    Attributes:
        t, q, v, tau: per tick, as :class:`~planner.sim.types.Rollout` (planner order).
        e_pos, e_rot: end-effector error to the goal per tick [m], [rad].
        diverged: the state or torque became non-finite.
        wall_s: wall time of the run [s].
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    e_pos: np.ndarray
    e_rot: np.ndarray
    diverged: bool
    wall_s: float


def run_mujoco(problem: PlanningProblem, duration: float, shape=()) -> EngineRun:
    """Simulate ``problem``'s reference of motion time ``duration`` [s] in MuJoCo under
    the plan's torque law (module docstring), over [0, T_f + settle]."""
    start = time.perf_counter()
    robot, s, task, g = problem.robot, problem.settings, problem.task, problem.gains
    arm = build_arm(robot, s.h)
    mujoco, m, d, d0 = arm.mujoco, arm.model, arm.data, arm.gravity_data
    n = s.n_ticks(duration) + 1
    reference = problem.reference(duration, shape)
    P_d, R_d, _ = reference.sample(s.dt, n)
    VD, AD = reference.rates(s.dt, n)
    rows = task.indices
    pos_rows = rows < 3
    nv = robot.nv
    base = robot.base_placement
    Rt = np.asarray(base.rotation).T
    law = problem.controller.law
    redundant = nv > rows.size
    if problem.controller.space == "joint":
        feed = problem.controller.feed(reference, s.dt, n)
        QD = robot.dofs_from_q(feed["q_d"])
        wrap = robot.continuous
        integral = np.zeros(nv)  # jtc's state I [N m]
    goal_p, goal_R = np.asarray(problem.goal.translation), np.asarray(problem.goal.rotation)
    Q, V, TAU = np.zeros((n, nv)), np.zeros((n, nv)), np.zeros((n, nv))
    e_pos, e_rot = np.full(n, np.inf), np.full(n, np.inf)
    d.qpos[arm.qpos] = robot.dofs_from_q(problem.q0)
    d.qvel[:] = 0.0
    jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    djp, djr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    M = np.zeros((m.nv, m.nv))
    v_blowup = 100.0 * robot.limits.velocity
    last, diverged = n, False
    for k in range(n):
        mujoco.mj_forward(m, d)
        q, v = d.qpos[arm.qpos].copy(), d.qvel[arm.dof].copy()
        p = Rt @ (d.site_xpos[arm.site] - base.translation)
        R = Rt @ d.site_xmat[arm.site].reshape(3, 3)
        mujoco.mj_jacSite(m, d, jacp, jacr, arm.site)
        J = np.vstack((Rt @ jacp, Rt @ jacr))[:, arm.dof][rows]
        e6 = np.concatenate((P_d[k] - p, _rotation_error(mujoco, R_d[k], R)))[rows]
        d0.qpos[:] = d.qpos
        d0.qvel[:] = 0.0
        mujoco.mj_forward(m, d0)
        G = d0.qfrc_bias[arm.dof].copy()
        if problem.controller.space == "joint":
            e = QD[k] - q
            e[wrap] = (e[wrap] + math.pi) % (2 * math.pi) - math.pi
            ed = feed["qd_d"][k] - v
            if law == "jpd":
                tau = g.kp * e + g.kd * ed + G
            elif law == "jtc":
                tau = g.ff_velocity * feed["qd_ff"][k] + g.kp * e + integral + g.kd * ed
                integral = np.clip(integral + s.dt * g.ki * e, -g.i_clamp, g.i_clamp)
            else:
                _full_inertia(mujoco, m, d, M)
                a = feed["qdd_d"][k] + g.kd * ed + g.kp * e
                tau = M[np.ix_(arm.dof, arm.dof)] @ a + d.qfrc_bias[arm.dof]
        elif law == "jtpd":
            tau = J.T @ (g.kp * e6 - g.kd * (J @ v)) + G
            if redundant and g.null_damping > 0:
                tau -= g.null_damping * ((np.eye(nv) - np.linalg.pinv(J) @ J) @ v)
        else:
            mujoco.mj_jacDot(m, d, djp, djr, d.site_xpos[arm.site], arm.body)
            jdv = np.concatenate((Rt @ (djp @ d.qvel), Rt @ (djr @ d.qvel)))[rows]
            _full_inertia(mujoco, m, d, M)
            Mp = M[np.ix_(arm.dof, arm.dof)]
            c = d.qfrc_bias[arm.dof] - G
            a = AD[k] + g.kd * (VD[k] - J @ v) + g.kp * e6
            if redundant:
                Jp = np.linalg.pinv(J)
                qdd = Jp @ (a - jdv)
                if g.null_damping > 0:
                    qdd -= g.null_damping * ((np.eye(nv) - Jp @ J) @ v)
                tau = Mp @ qdd + c + G
            else:
                JM = J @ np.linalg.inv(Mp)
                tau = J.T @ np.linalg.solve(JM @ J.T, a - jdv + JM @ c) + G
        Q[k], V[k], TAU[k] = q, v, tau
        eg = np.concatenate((goal_p - p, _rotation_error(mujoco, goal_R, R)))[rows]
        e_pos[k] = float(np.linalg.norm(eg[pos_rows]))
        e_rot[k] = float(np.linalg.norm(eg[~pos_rows]))
        if not (np.all(np.isfinite(tau)) and np.all(np.abs(v) < v_blowup)):
            last, diverged = k + 1, True
            break
        if k == n - 1:
            break
        d.qfrc_applied[:] = 0.0
        d.qfrc_applied[arm.dof] = tau
        for _ in range(s.substeps):
            mujoco.mj_step(m, d)
    t = np.arange(last) * s.dt
    return EngineRun(t, Q[:last], V[:last], TAU[:last], e_pos[:last], e_rot[:last],
                     diverged, time.perf_counter() - start)


# ------------------------------------------------------------------ the report
@dataclass(frozen=True)
class LimitRow:
    """One limit in both engines: peaks, limit, difference in [% of the limit]."""

    joint: str
    quantity: str
    limit: float
    planner: float
    mujoco: float
    difference: float


@dataclass(frozen=True)
class CrossCheck:
    """The plan against MuJoCo's re-run.

    Attributes:
        rows: every joint limit (position, velocity, effort).
        arrival_planner, arrival_mujoco: arrival times [s] (None: not arrived).
        diverged: MuJoCo's run diverged.
        wall_s: MuJoCo's run, model compile included [s].
    """

    engine: str
    rows: tuple[LimitRow, ...]
    arrival_planner: float | None
    arrival_mujoco: float | None
    final_error_mujoco: tuple[float, float]
    diverged: bool
    wall_s: float

    @property
    def worst(self) -> LimitRow:
        """The row with the largest difference."""
        return max(self.rows, key=lambda r: abs(r.difference))

    @property
    def agrees(self) -> bool:
        """Every limit within :data:`AGREEMENT` % and both arrived."""
        return (not self.diverged and abs(self.worst.difference) <= AGREEMENT
                and (self.arrival_mujoco is None) == (self.arrival_planner is None))

    def to_dict(self) -> dict[str, Any]:
        """Plain data (``result.cross_check`` in the JSON, docs/result-json.md)."""
        return {
            "engine": self.engine,
            "agrees": self.agrees,
            "tolerance_percent": AGREEMENT,
            "diverged": self.diverged,
            "arrival_s": {"planner": self.arrival_planner, "mujoco": self.arrival_mujoco},
            "final_error_mujoco": {"position_m": self.final_error_mujoco[0],
                                   "orientation_rad": self.final_error_mujoco[1]},
            "limits": [
                {"joint": r.joint, "quantity": r.quantity, "limit": r.limit,
                 "peak_planner": r.planner, "peak_mujoco": r.mujoco,
                 "difference_percent": r.difference}
                for r in self.rows
            ],
            "wall_time_s": self.wall_s,
        }

    def summary(self) -> str:
        """Lines for the plan summary."""
        def at(x):
            return "not arrived" if x is None else f"{x:.3f} s"

        w = self.worst
        head = (
            f"cross-check in MuJoCo ({'agrees' if self.agrees else 'DIFFERS'}; largest "
            f"difference {abs(w.difference):.2g} % of the limit, {w.joint} {w.quantity}; "
            f"arrival {at(self.arrival_planner)} planner, {at(self.arrival_mujoco)} MuJoCo"
            + ("; MuJoCo's run diverged" if self.diverged else "") + "):"
        )
        width = max([16] + [len(r.joint) for r in self.rows])
        lines = [head, f"  {'joint':{width}s} {'quantity':9s} {'planner':>12s} {'MuJoCo':>12s}"
                 "  difference [% of limit]"]
        for r in self.rows:
            lines.append(f"  {r.joint:{width}s} {r.quantity:9s} {r.planner:12.6g} "
                         f"{r.mujoco:12.6g}  {r.difference:+.5f}")
        return "\n".join(lines)


def cross_check(result: PlanResult, engine: str = "mujoco") -> CrossCheck:
    """Re-run ``result``'s best motion in ``engine`` and compare (module docstring).

    The difference of a limit is the difference of its margins (planner minus MuJoCo),
    in [% of the limit]: for velocity and effort ``(|peak| - |peak'|) / limit``, for a
    position the signed peak over the joint's range, as the margins are defined
    (:mod:`planner.evaluation.constraints`).
    """
    from planner.evaluation.constraints import QUANTITIES, evaluate
    from planner.evaluation.rest import RestTest
    from planner.evaluation.tracking import arrival_index
    from planner.sim.types import Rollout

    if engine not in ENGINES:
        raise ConfigError(f"--cross-check {engine!r}: choose one of {', '.join(ENGINES)}")
    problem = result.plan.problem
    run = run_mujoco(problem, result.t_f, result.shape)
    rollout = Rollout(run.t, run.q, run.v, run.tau, result.t_f, run.diverged,
                      float(run.e_pos[-1]), float(run.e_rot[-1]))
    has_rot = bool(np.any(~problem.task.position_mask))
    mine = {(x.joint, x.quantity): x for x in evaluate(
        rollout, problem.robot.limits, problem.arrival, has_rot, problem.robot).margins}
    rows = []
    for ref in result.feasibility.margins:
        if ref.quantity not in QUANTITIES:
            continue
        other = mine.get((ref.joint, ref.quantity))
        if other is None:
            continue
        rows.append(LimitRow(ref.joint, ref.quantity, float(ref.limit), float(ref.peak),
                             float(other.peak), 100.0 * (ref.margin - other.margin)))
    tol = problem.arrival
    arrival = None
    if not run.diverged:
        rest = RestTest.of(problem)
        k = arrival_index(run.e_pos, run.e_rot if has_rot else None,
                          np.abs(run.v).max(axis=1),
                          (tol.position, tol.orientation, tol.velocity),
                          rest.mask(run.q, run.v) if rest.scaled else None)
        arrival = None if k is None else float(run.t[k])
    return CrossCheck(engine, tuple(rows), result.arrival_time, arrival,
                      (float(run.e_pos[-1]), float(run.e_rot[-1])), run.diverged, run.wall_s)
