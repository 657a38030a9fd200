"""The controller interface every torque law implements, and the gains it carries.

A law (:data:`planner.spec.laws.LAWS`) is a :class:`Controller` subclass: its name, its
formula, the units of its gains, its per-tick inputs besides the target pose
(:meth:`Controller.feed`: the reference rates of ``osc``, the joint reference of the
joint-space laws), the torque at a batch of states (:meth:`Controller.batch_torque`, the
Python backend's form), the parameters of its compiled kernel law
(:meth:`Controller.kernel_parameters`) and its oracle step
(:meth:`Controller.oracle_torque`: the law written plainly from docs/modelling.md, one
state at a time, sharing no code with ``batch_torque``). The backends
(:mod:`planner.sim.backends`, :mod:`planner.sim.kernel`) and the oracle
(:mod:`planner.sim.oracle`) see only this interface.
"""

from __future__ import annotations

import abc
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, ClassVar

import numpy as np
import pinocchio as pin

from planner.control.common import gravity_vanishes
from planner.core.exceptions import ConfigError
from planner.model.robot import RobotModel
from planner.model.task_space import TaskSpace


def _broadcast(name: str, value, dim: int, labels: Sequence[str] | None) -> np.ndarray:
    """A gain given as one number or ``dim`` numbers, as (dim,) floats."""
    try:
        a = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} = {value!r} is not a number or list of numbers") from None
    if a.size == 1:
        a = np.full(dim, a[0])
    if a.size != dim:
        comps = f" ({', '.join(labels)})" if labels else ""
        raise ConfigError(f"{name} needs 1 or {dim} values{comps}, got {a.size}")
    return a


@dataclass(frozen=True)
class Gains:
    """Diagonal gains, one value per controlled component (task-space laws) or per
    joint (joint-space laws). Their units are the law's (:attr:`Controller.units`):

    - ``jtpd``: Kp in [N/m] (position) and [N·m/rad] (orientation), Kd in [N·s/m] and
      [N·m·s/rad]; null damping in [N·m·s/rad];
    - ``osc``: Kp in [1/s^2], Kd in [1/s]; null damping k_n in [1/s];
    - ``jpd``: Kp in [N·m/rad] (revolute) or [N/m] (prismatic), Kd in [N·m·s/rad] or
      [N·s/m];
    - ``ctc``: Kp in [1/s^2], Kd in [1/s];
    - ``jtc``: Kp in [N·m/rad], Kd in [N·m·s/rad], Ki in [N·m/(rad·s)], the integral
      clamp in [N·m] and the velocity feed-forward scale in [N·m·s/rad] ([N/m], [N·s/m],
      [N/(m·s)], [N], [N·s/m] for a prismatic joint).

    Attributes:
        kp: stiffness per component or joint.
        kd: damping per component or joint.
        null_damping: damping in the null space of J; used only by a task-space law on a
            redundant arm.
        ki: integral gain per joint (``jtc`` only, else None).
        i_clamp: bound of the integral term per joint (``jtc`` only).
        ff_velocity: velocity feed-forward scale per joint (``jtc`` only).
    """

    kp: np.ndarray
    kd: np.ndarray
    null_damping: float = 0.0
    ki: np.ndarray | None = None
    i_clamp: np.ndarray | None = None
    ff_velocity: np.ndarray | None = None

    @classmethod
    def create(
        cls,
        kp: float | Sequence[float],
        kd: float | Sequence[float],
        dim: int,
        null_damping: float = 0.0,
        labels: Sequence[str] | None = None,
    ) -> Gains:
        """Gains broadcast to ``dim`` components, checked to be positive and finite."""
        arrays = []
        for name, value in (("Kp", kp), ("Kd", kd)):
            a = _broadcast(name, value, dim, labels)
            if not np.all(np.isfinite(a)) or np.any(a <= 0):
                raise ConfigError(f"{name} = {a.tolist()} must be positive, finite numbers")
            arrays.append(a)
        d = float(null_damping)
        if not np.isfinite(d) or d < 0:
            raise ConfigError(f"null-space damping = {null_damping!r} must be >= 0")
        return cls(arrays[0], arrays[1], d)

    def with_integral(self, ki, i_clamp, ff_velocity,
                      labels: Sequence[str] | None = None) -> Gains:
        """These gains with the PID's integral gain, integral clamp and velocity
        feed-forward scale (``jtc``), each broadcast to the joints and checked: Ki >= 0,
        the clamp > 0 (inf allowed), the feed-forward scale finite."""
        dim = self.kp.size
        out = []
        for name, value, ok, valid in (
            ("Ki", ki, lambda a: np.all(np.isfinite(a)) and np.all(a >= 0), ">= 0, finite"),
            ("i_clamp", i_clamp, lambda a: not np.any(np.isnan(a)) and np.all(a > 0), "> 0"),
            ("ff_velocity_scale", ff_velocity, lambda a: np.all(np.isfinite(a)), "finite"),
        ):
            a = _broadcast(name, value, dim, labels)
            if not ok(a):
                raise ConfigError(f"{name} = {a.tolist()} must be {valid}")
            out.append(a)
        return replace(self, ki=out[0], i_clamp=out[1], ff_velocity=out[2])

    def text(self, formula: str) -> str:
        """``Kp ...; Kd ...`` for the summary; for a PID law (``jtc``) with units, Ki,
        the integral clamp, the feed-forward scale and the law's ``formula``."""
        def values(x):
            return ", ".join(f"{k:.4g}" for k in x)

        if self.ki is None:
            return f"Kp {values(self.kp)}; Kd {values(self.kd)}"
        return (f"Kp {values(self.kp)} N·m/rad; Kd {values(self.kd)} N·m·s/rad; Ki "
                f"{values(self.ki)} N·m/(rad·s); i_clamp {values(self.i_clamp)} N·m; "
                f"ff_velocity_scale {values(self.ff_velocity)} N·m·s/rad ({formula})")

    def to_dict(self) -> dict:
        """Gains as plain lists (with ``ki``, ``i_clamp``, ``ff_velocity_scale`` for a
        PID law)."""
        out = {"kp": self.kp.tolist(), "kd": self.kd.tolist(), "null_damping": self.null_damping}
        if self.ki is not None:
            out.update(ki=self.ki.tolist(), i_clamp=[_json_number(x) for x in self.i_clamp],
                       ff_velocity_scale=self.ff_velocity.tolist())
        return out


def _json_number(x: float) -> float | None:
    """x, or None for an infinite bound (JSON has no infinity)."""
    return float(x) if np.isfinite(x) else None


class Controller(abc.ABC):
    """One torque law at one controller tick, for a batch of states.

    Args:
        robot: the robot model (its Pinocchio data is used as workspace).
        task: the controlled end-effector components (the task error of every law is
            measured on them: the arrival test).
        gains: the diagonal gains (:class:`Gains`, in :attr:`units`).
        problem: what a law needs of the planning problem besides (joint-space laws:
            start, goal and q0 for the joint path); None for the task-space laws.

    Class attributes:
        law: the name (a key of :data:`planner.spec.laws.LAWS`).
        space: ``"task"`` or ``"joint"``: what the gains are per.
        formula: the torque law in one line.
        units: (Kp unit, Kd unit) as words for summaries.
        feeds: the names of the per-tick inputs :meth:`feed` returns (also the kernel's
            buffer names).
        state_size: how many numbers of its own the law carries from tick to tick per run
            (0: none, the law is a function of the tick's state and inputs). A law with
            state starts every run at :meth:`initial_state`; its :meth:`batch_torque`
            reads the state of the tick (``state``) and, when asked (``next_state``),
            writes that of the next tick, once per controller tick: the backends ask at
            the tick's command only (not at an integrator stage, not for the task error
            of a noisy measurement).
    """

    law: ClassVar[str]
    space: ClassVar[str] = "task"
    formula: ClassVar[str]
    units: ClassVar[tuple[str, str]]
    feeds: ClassVar[tuple[str, ...]] = ()
    state_size: ClassVar[int] = 0

    def __init__(self, robot: RobotModel, task: TaskSpace, gains: Gains, problem: Any = None):
        self.robot = robot
        self.task = task
        self.gains = gains
        self.redundant = robot.nv > task.dim
        self.world_base = robot.base_frame == "world"
        self.gravity_free = gravity_vanishes(robot)
        self._pool: pin.ModelPool | None = None

    @property
    def gain_dim(self) -> int:
        """How many values each gain has: task components or joints."""
        return self.task.dim if self.space == "task" else self.robot.nv

    def initial_state(self) -> np.ndarray:
        """The law's own state at the start of a run, (:attr:`state_size`,)."""
        return np.zeros(self.state_size)

    def feed(self, reference, dt: float, n: int) -> dict[str, np.ndarray]:
        """The law's per-tick inputs besides the target pose at t = 0, dt, ..., (n - 1) dt,
        by name (:attr:`feeds`), each (n, ...); empty for a law that needs none."""
        return {}

    @abc.abstractmethod
    def batch_torque(
        self,
        Q: np.ndarray,
        V: np.ndarray,
        P_d: np.ndarray,
        R_d: np.ndarray,
        error: np.ndarray | None = None,
        feed: Mapping[str, np.ndarray] | None = None,
    ) -> np.ndarray:
        """Joint torques for a batch of independent states, row by row.

        Args:
            Q: configurations, (B, nq).
            V: joint velocities, (B, nv).
            P_d: target positions in the base frame, (B, 3) in [m].
            R_d: target orientations in the base frame, (B, 3, 3).
            error: if given, (B, m), filled with the task error z_d - z on the controlled
                rows (in task order) [m, rad].
            feed: this tick's rows of :meth:`feed`, (B, ...) each.

        A law with state (:attr:`state_size` > 0) takes three more keywords: ``state``
        (B, state_size), its state at this tick; ``next_state`` (B, state_size) or None,
        filled with the state of the next tick when given; ``dt`` the controller period
        [s]. The others take none.

        Returns:
            Torques, (B, nv) in [N·m] or [N].
        """

    def compute_torque(self, q, v, p_d, R_d, feed: Mapping[str, np.ndarray] | None = None,
                       state: np.ndarray | None = None):
        """:meth:`batch_torque` for one state (q, v), target pose (p_d, R_d) and feed row
        (and, for a law with state, its ``state``; default :meth:`initial_state`)."""
        one = [np.asarray(x, dtype=float)[None] for x in (q, v, p_d, R_d)]
        rows = {k: np.asarray(x, dtype=float)[None] for k, x in (feed or {}).items()}
        if not self.state_size:
            return self.batch_torque(*one, None, rows)[0]
        s = self.initial_state() if state is None else np.asarray(state, dtype=float)
        return self.batch_torque(*one, None, rows, state=s[None], next_state=None, dt=0.0)[0]

    @abc.abstractmethod
    def kernel_parameters(self) -> dict[str, Any]:
        """The law's entries of the compiled kernel's parameters (``kp``, ``kd``,
        ``null_damping``, ...; :func:`planner.sim.kernel.parameters` adds the model, the
        task rows and the law's index)."""

    @abc.abstractmethod
    def oracle_torque(self, model, data, q: np.ndarray, v: np.ndarray, p_d: np.ndarray,
                      R_d: np.ndarray, feed: Mapping[str, np.ndarray]) -> np.ndarray:
        """The torque at one state written plainly from docs/modelling.md with
        Pinocchio's one-state functions on ``model``/``data`` (the oracle of
        :mod:`planner.sim.oracle`); ``feed`` holds this tick's row of :meth:`feed`. A
        law with state takes it as the keyword ``state`` (:attr:`state_size`,)."""

    def oracle_next_state(self, model, data, q: np.ndarray, v: np.ndarray,
                          feed: Mapping[str, np.ndarray], state: np.ndarray,
                          dt: float) -> np.ndarray:
        """The law's state at the next tick after one controller tick of ``dt`` [s] at
        (q, v), written plainly (the oracle's); a law without state has none to update."""
        return state

    def _model_pool(self) -> pin.ModelPool:
        if self._pool is None:
            self._pool = pin.ModelPool(self.robot.model, 1)
        return self._pool


def plain_frame(robot: RobotModel, model, data, q: np.ndarray):
    """(J, p, R) of the controlled frame in the base frame at one configuration, the
    plain way (the oracle's): LOCAL_WORLD_ALIGNED Jacobian (6, nv) rotated into the base
    frame, and the frame placement relative to the base."""
    J = pin.computeFrameJacobian(model, data, q, robot.frame_id, pin.LOCAL_WORLD_ALIGNED)
    J = np.reshape(J, (6, robot.nv))
    pin.framesForwardKinematics(model, data, q)
    M = robot.base_placement.actInv(data.oMf[robot.frame_id])
    Rt = robot.base_placement.rotation.T
    return np.vstack((Rt @ J[:3], Rt @ J[3:])), M.translation.copy(), M.rotation.copy()
