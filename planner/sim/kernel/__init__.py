"""The optional compiled rollout kernel: whether it is there, and what it is built from.

``rollout.cpp`` (built at install time as ``planner.sim.kernel._rollout`` when a C++
compiler and the Pinocchio/Eigen headers are there) runs one closed-loop rollout with
exactly the steps of the Python lockstep loop (:class:`planner.sim.backends.PythonBackend`).
:class:`planner.sim.backends.CompiledBackend` drives it; this module only loads it
(:func:`available`, :func:`why_missing`; ``PLANNER_NO_KERNEL`` opts out), says whether it
supports a controller (:func:`unsupported`) and builds it (:class:`Kernel`).

The contract with C++ is named: ``make`` takes the dict of :func:`parameters` and ``run``
a dict of buffers, each entry read by name in ``rollout.cpp`` and checked there for its
type (float64 or int64, C-contiguous) and size. Adding a parameter is one entry here and
one read there; no other parameter moves.

A run may simulate a perturbed plant (:class:`planner.sim.plant.Plant`, the robust plans):
:func:`plant_buffers` hands over its model's joint placements, inertias, armature and
gravity (the law keeps the controller's model), its friction, its command delay and its
measurement noise, drawn here from the plant's seed exactly as the Python backend draws
it, so both backends see the same noise. :func:`plant_unsupported` says when a plant
cannot run here (its model has other joints than the controller's).
"""

from __future__ import annotations

import os

import numpy as np

from planner.sim.types import DIVERGENCE_FACTOR, INTEGRATORS, EarlyStop
from planner.spec.defaults import DEFAULTS

# Joint kinds the kernel rebuilds, in the order of joint_model() in rollout.cpp.
JOINT_KINDS = (
    "JointModelRX", "JointModelRY", "JointModelRZ",
    "JointModelRUBX", "JointModelRUBY", "JointModelRUBZ",
    "JointModelPX", "JointModelPY", "JointModelPZ",
    "JointModelRevoluteUnaligned", "JointModelRevoluteUnboundedUnaligned",
    "JointModelPrismaticUnaligned",
)
_UNALIGNED = {9, 10, 11}
CONTRACT = 8  # version of the make/run contract this module speaks (rollout.cpp says its own)
DYNAMICS = ("aba", "crba")  # forward dynamics, in the order of the Dynamics enum
CRBA_MAX_NV = 7  # forward_dynamics: the crba route up to this many DOF (measured to 7)

_module = None
_missing: str | None = None
_loaded = False


def _load():
    global _module, _missing, _loaded
    if _loaded:
        return _module
    _loaded = True
    if os.environ.get("PLANNER_NO_KERNEL"):
        _missing = "disabled by PLANNER_NO_KERNEL"
        return None
    try:
        import pinocchio  # noqa: F401  (loads the shared libraries the kernel links to)

        from planner.sim.kernel import _rollout
    except ImportError as exc:
        _missing = f"not built ({exc})"
        return None
    if getattr(_rollout, "CONTRACT", 1) != CONTRACT:  # an in-place build of an older source
        _missing = "out of date (built from another rollout.cpp; rebuild it)"
        return None
    _module = _rollout
    return _module


def available() -> bool:
    """True when the compiled kernel is built and loadable."""
    return _load() is not None


def why_missing() -> str | None:
    """Why the kernel cannot be loaded (None when it can)."""
    _load()
    return _missing


def threads() -> int:
    """Threads a batch of compiled runs is spread over: the CPUs this process may use,
    or ``PLANNER_KERNEL_THREADS``."""
    env = os.environ.get("PLANNER_KERNEL_THREADS")
    if env:
        return max(1, int(env))
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def _joint_kinds(model) -> list[int] | None:
    kinds = []
    for jm in model.joints[1:]:
        name = jm.shortname()
        if name not in JOINT_KINDS:
            return None
        kinds.append(JOINT_KINDS.index(name))
    return kinds


def unsupported(controller) -> str | None:
    """Why the kernel cannot simulate ``controller`` (None when it can)."""
    if not available():
        return f"the compiled rollout kernel is {why_missing()}"
    model = controller.robot.model
    if _joint_kinds(model) is None:
        kinds = sorted({jm.shortname() for jm in model.joints[1:]} - set(JOINT_KINDS))
        return (
            f"the compiled kernel supports revolute and prismatic joints only "
            f"(robot '{controller.robot.name}' has {', '.join(kinds)})"
        )
    if controller.law not in laws():
        return (f"the compiled kernel was built without the {controller.law} law "
                "(rebuild it: python setup.py build_ext --inplace)")
    rows = controller.task.indices
    if not np.array_equal(rows, np.sort(rows)):
        return "the compiled kernel needs the task components in x, y, z, rx, ry, rz order"
    return None


def laws() -> tuple[str, ...]:
    """The torque laws of the built kernel, in the order of its law switch."""
    return tuple(_module.laws()) if hasattr(_module, "laws") else ("jtpd",)


def _se3(M) -> np.ndarray:
    """Rotation row by row, then translation (12 values)."""
    return np.concatenate([np.asarray(M.rotation).reshape(9), np.asarray(M.translation)])


def forward_dynamics(nv: int) -> str:
    """The kernel's forward dynamics for a robot of ``nv`` DOF: ``"crba"`` (the joint
    inertia matrix by CRBA, the nonlinear effects by RNEA, a Cholesky solve) up to
    :data:`CRBA_MAX_NV`, else ``"aba"`` (Pinocchio's articulated-body algorithm)."""
    return "crba" if nv <= CRBA_MAX_NV else "aba"


def joint_axis(model, joint: int) -> np.ndarray:
    """The axis of a one-DOF joint in its own frame: the angular (revolute) or linear
    (prismatic) part of its motion subspace, which every joint kind exposes (the Python
    binding of the unbounded unaligned revolute joint has no ``axis``)."""
    import pinocchio as pin

    jm = model.joints[joint]
    data = jm.createData()
    jm.calc(data, pin.neutral(model))
    S = np.asarray(data.S).reshape(6)
    return S[3:] if np.any(S[3:]) else S[:3]


def parameters(controller, rate: float, substeps: int, stop: EarlyStop | None,
               integrator: str = DEFAULTS["simulation.integrator"],
               dynamics: str | None = None) -> dict:
    """The named parameters ``rollout.cpp`` builds a kernel from (see its ``make``).

    Arrays are C-contiguous float64 or int64; nj joints, nv DOF, m task rows.

    Args:
        controller: a controller :func:`unsupported` accepts.
        rate: controller rate in [Hz].
        substeps: integrator steps per controller period.
        stop: the early-stop rule, or None.
        integrator: the plant integration scheme, one of
            :data:`planner.sim.simulator.INTEGRATORS`.
        dynamics: one of :data:`DYNAMICS`; None chooses by :func:`forward_dynamics`.
    """
    robot = controller.robot
    model = robot.model
    kinds = _joint_kinds(model)
    axes = np.zeros((len(kinds), 3))
    for j, kind in enumerate(kinds):
        if kind in _UNALIGNED:
            axes[j] = joint_axis(model, j + 1)
    frame = model.frames[robot.frame_id]
    lim = robot.limits
    if stop is None:  # no rule: empty position limits, the limits never checked
        stop = EarlyStop(np.zeros(0, dtype=int), np.zeros(0), np.zeros(0), lim.velocity,
                         lim.effort)
        early_stop = False
    else:
        early_stop = True

    def f64(x) -> np.ndarray:
        return np.ascontiguousarray(x, dtype=np.float64)

    def i64(x) -> np.ndarray:
        return np.ascontiguousarray(x, dtype=np.int64)

    return {
        # the model
        "joint_kinds": i64(kinds),  # (nj,) indices into JOINT_KINDS
        "joint_axes": f64(axes),  # (nj, 3) axis of the unaligned joints, else zero
        "joint_parents": i64(list(model.parents)[1:]),  # (nj,)
        "joint_placements": f64([_se3(M) for M in model.jointPlacements[1:]]),  # (nj, 12)
        "inertias": f64([  # (nj, 13): mass, lever (3), rotational inertia (3 x 3)
            np.concatenate([[Y.mass], np.asarray(Y.lever), np.asarray(Y.inertia).reshape(9)])
            for Y in model.inertias[1:]
        ]),
        "armature": f64(model.armature),  # (nv,)
        "gravity": f64(model.gravity.vector),  # (6,) linear, angular
        "frame_parent": int(frame.parentJoint),
        "frame_placement": f64(_se3(frame.placement)),  # (12,)
        # the controller: the task (every law measures its error) and the law's own entries
        "world_base": bool(controller.world_base),
        "base_placement": f64(_se3(robot.base_placement)),  # (12,)
        "task_rows": i64(controller.task.indices),  # (m,) rows of [p; log3], increasing
        "chart_R0": f64(controller.task.R0),  # (3, 3) orientation chart (task_space)
        "chart_rho0": f64(controller.task.rho0),  # (3,)
        "law": int(laws().index(controller.law)),  # the index in the kernel's laws()
        "dt": 1.0 / rate,  # [s] the controller period (jtc's integral)
        **{k: f64(x) if isinstance(x, np.ndarray) else x
           for k, x in controller.kernel_parameters().items()},  # kp, kd, ... (the law's)
        "gravity_compensation": not controller.gravity_free,
        # the integrator and the stop rules
        "h": 1.0 / (rate * substeps),  # [s]
        "substeps": int(substeps),
        "integrator": INTEGRATORS.index(integrator),  # index into simulator.INTEGRATORS
        "dynamics": DYNAMICS.index(dynamics or forward_dynamics(robot.nv)),  # into DYNAMICS
        "v_blowup": f64(DIVERGENCE_FACTOR * lim.velocity),  # (nv,)
        "early_stop": early_stop,
        "stop_q_index": i64(stop.q_index),  # (k,) configuration index per limited DOF
        "stop_lower": f64(stop.lower),  # (k,)
        "stop_upper": f64(stop.upper),  # (k,)
        "stop_velocity": f64(stop.velocity),  # (nv,)
        "stop_effort": f64(stop.effort),  # (nv,)
    }


def plant_unsupported(plant, model) -> str | None:
    """Why the kernel cannot simulate ``plant`` (a :class:`~planner.sim.plant.Plant`) for a
    controller of ``model`` (None when it can): its model must have the same joints, in
    the same tree, as the controller's; only placements, inertias, armature and gravity
    may differ."""
    if plant.nominal_model or plant.model is model:
        return None
    pm = plant.model
    same = (pm.njoints == model.njoints and pm.nq == model.nq and pm.nv == model.nv
            and list(pm.parents) == list(model.parents)
            and [j.shortname() for j in pm.joints] == [j.shortname() for j in model.joints])
    if same:
        kinds = _joint_kinds(model) or []
        same = all(np.array_equal(pm.joints[j + 1].extract().axis,
                                  model.joints[j + 1].extract().axis)
                   for j, kind in enumerate(kinds) if kind in _UNALIGNED)
    if not same:
        return f"plant {plant.label or '?'} has other joints than the controller's model"
    return None


def plant_buffers(plant, n: int, nv: int, coulomb_velocity: float) -> dict[str, object]:
    """The run buffers of ``plant`` (a :class:`~planner.sim.plant.Plant`) for a run of
    ``n`` ticks: only what differs from the controller's own loop.

    Args:
        plant: one that :func:`plant_unsupported` accepts.
        n: ticks of the run.
        nv: degrees of freedom.
        coulomb_velocity: the width of the smooth sign of Coulomb friction [rad/s or m/s].
    """
    def f64(x) -> np.ndarray:
        return np.ascontiguousarray(x, dtype=np.float64)

    out: dict[str, object] = {}
    if not plant.nominal_model:
        m = plant.model
        out["plant_placements"] = f64([_se3(M) for M in m.jointPlacements[1:]])  # (nj, 12)
        out["plant_inertias"] = f64([  # (nj, 13): mass, lever (3), rotational inertia (3 x 3)
            np.concatenate([[Y.mass], np.asarray(Y.lever), np.asarray(Y.inertia).reshape(9)])
            for Y in m.inertias[1:]])
        out["plant_armature"] = f64(m.armature)  # (nv,)
        out["plant_gravity"] = f64(m.gravity.vector)  # (6,)
    if plant.has_friction:
        out["viscous"], out["coulomb"] = f64(plant.viscous), f64(plant.coulomb)  # (nv,) each
        out["coulomb_velocity"] = float(coulomb_velocity)
    if plant.delay:
        out["delay"] = int(plant.delay)  # [ticks]
    if plant.has_noise:  # scaled as PlantBatch scales them: sigma n per tick, (n, nv)
        n_q, n_v = plant.noise(n, nv)
        out["noise_q"], out["noise_v"] = f64(plant.noise_q * n_q), f64(plant.noise_v * n_v)
    return out


class Kernel:
    """One compiled kernel for one controller, rate, substep count, integrator and stop
    rule.

    Runs rollouts into freshly allocated arrays; it touches no Python or shared
    Pinocchio data and releases the GIL, but one kernel must not run in two threads
    at once (it owns its Pinocchio data).
    """

    def __init__(self, controller, rate: float, substeps: int, stop: EarlyStop | None,
                 integrator: str = DEFAULTS["simulation.integrator"],
                 dynamics: str | None = None):
        self.handle = _load().make(parameters(controller, rate, substeps, stop, integrator,
                                              dynamics))
        self.nq, self.nv = controller.robot.model.nq, controller.robot.nv
        self.m = controller.task.dim

    def run(self, z_d: np.ndarray, n: int, q0: np.ndarray, motion_end: int,
            feed: dict[str, np.ndarray] | None = None, measure: bool = False,
            plant: dict[str, object] | None = None):
        """One run over ``n`` ticks from rest at ``q0``.

        Args:
            z_d: the reference's six chart coordinates (:mod:`planner.model.task_space`) per
                tick, (n_ref, 6) with 1 <= n_ref <= n; the last row holds from tick
                n_ref - 1 on.
            n: ticks to simulate.
            q0: start configuration (Pinocchio, nq).
            motion_end: the earliest tick a violating run may end at
                (:meth:`planner.sim.types.EarlyStop.earliest_end`: the first tick at or
                after the end of the reference motion, or 0).
            feed: the law's per-tick inputs by name (:meth:`Controller.feed`), each
                with n rows; handed over as buffers of those names.
            measure: also return the measured chart coordinates of the task rows.
            plant: the buffers of a perturbed plant (:func:`plant_buffers`), or None: the
                controller's own model.

        Returns:
            (q, v, tau, e_pos, e_rot, z) over the simulated ticks, diverged,
            early-stopped; e_pos and e_rot are the norms of the task error z_d - z over
            the controlled position rows [m] and orientation rows [rad] at each tick; z
            (N, m) the measured coordinates, None unless ``measure``.
        """
        Q, V, T = np.empty((n, self.nq)), np.empty((n, self.nv)), np.empty((n, self.nv))
        EP, ER = np.empty(n), np.empty(n)
        buffers = {name: np.ascontiguousarray(x, dtype=np.float64)
                   for name, x in (feed or {}).items()}
        Z = np.empty((n, self.m)) if measure else None
        if measure:
            buffers["z"] = Z
        end, diverged, stopped = _module.run(self.handle, {
            **(plant or {}),
            **buffers,
            "z_d": np.ascontiguousarray(z_d, dtype=np.float64),
            "n_ticks": int(n),
            "q0": np.ascontiguousarray(q0, dtype=np.float64),
            "motion_end": int(motion_end),
            "q": Q,
            "v": V,
            "tau": T,
            "e_pos": EP,
            "e_rot": ER,
        })
        last = end + 1
        return (Q[:last], V[:last], T[:last], EP[:last], ER[:last],
                None if Z is None else Z[:last], diverged, stopped)
