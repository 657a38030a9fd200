"""The optional compiled rollout kernel and the choice of simulation backend.

``rollout.cpp`` (built at install time as ``planner._kernel._rollout`` when a C++
compiler and the Pinocchio/Eigen headers are there) runs one closed-loop rollout with
exactly the steps of :func:`planner.simulator.simulate_batch`. When it is missing, or
``PLANNER_NO_KERNEL`` is set, or the robot has a joint kind it does not know, the
simulator uses its Python path; the results agree to rounding (about 1e-12 relative).

The backend is chosen once per process with :func:`set_backend` (``plan --backend``) or
the ``PLANNER_BACKEND`` environment variable: ``auto`` (the kernel when it is there),
``python`` or ``compiled`` (an error when the kernel is missing).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

import numpy as np

from ..exceptions import ConfigError

BACKENDS = ("auto", "python", "compiled")
# Joint kinds the kernel rebuilds, in the order of joint_model() in rollout.cpp.
JOINT_KINDS = (
    "JointModelRX", "JointModelRY", "JointModelRZ",
    "JointModelRUBX", "JointModelRUBY", "JointModelRUBZ",
    "JointModelPX", "JointModelPY", "JointModelPZ",
    "JointModelRevoluteUnaligned", "JointModelRevoluteUnboundedUnaligned",
    "JointModelPrismaticUnaligned",
)
_UNALIGNED = {9, 10, 11}

_module = None
_missing: str | None = None
_loaded = False
_choice = os.environ.get("PLANNER_BACKEND", "auto")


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

        from . import _rollout
    except ImportError as exc:
        _missing = f"not built ({exc})"
        return None
    _module = _rollout
    return _module


def available() -> bool:
    """True when the compiled kernel is built and loadable."""
    return _load() is not None


def why_missing() -> str | None:
    """Why the kernel cannot be used (None when it can)."""
    _load()
    return _missing


def set_backend(name: str) -> None:
    """Choose ``auto``, ``python`` or ``compiled`` for this process.

    Raises:
        ConfigError: an unknown name, or ``compiled`` without a built kernel.
    """
    global _choice
    if name not in BACKENDS:
        raise ConfigError(f"backend {name!r}: choose one of {', '.join(BACKENDS)}")
    if name == "compiled" and not available():
        raise ConfigError(
            f"--backend compiled: the compiled rollout kernel is {why_missing()}; "
            "reinstall with a C++ compiler (pip install -e .) or use --backend python"
        )
    _choice = name


@contextlib.contextmanager
def using_backend(name: str | None) -> Iterator[None]:
    """:func:`set_backend` for the duration of a ``with`` block (None: leave it)."""
    global _choice
    before = _choice
    if name is not None:
        set_backend(name)
    try:
        yield
    finally:
        _choice = before


def backend_name(controller) -> str:
    """``compiled`` or ``python``: what simulates ``controller``'s rollouts."""
    return "compiled" if kernel_for(controller, 1.0, 1, None) is not None else "python"


def _joint_kinds(model) -> list[int] | None:
    kinds = []
    for jm in model.joints[1:]:
        name = jm.shortname()
        if name not in JOINT_KINDS:
            return None
        kinds.append(JOINT_KINDS.index(name))
    return kinds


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


def kernel_for(controller, rate: float, substeps: int, stop, slot: int = 0):
    """The compiled kernel for this controller, rate, substeps and stop rule, or None
    when the Python path is to be used (cached on the controller; ``slot`` numbers the
    kernels of concurrent threads, which may not share one)."""
    if _choice == "python" or _load() is None:
        if _choice == "compiled":
            set_backend("compiled")  # raises with the reason
        return None
    cache = controller.__dict__.setdefault("_compiled", {})
    key = (float(rate), int(substeps), id(stop), slot)
    if key not in cache:  # the stop rule is kept with its kernel, so its id stays unique
        cache[key] = (stop, _make(controller, rate, substeps, stop))
    return cache[key][1]


def _se3(M) -> np.ndarray:
    return np.concatenate([np.asarray(M.rotation).reshape(9), np.asarray(M.translation)])


def _make(controller, rate: float, substeps: int, stop):
    from ..simulator import DIVERGENCE_FACTOR

    robot = controller.robot
    model = robot.model
    kinds = _joint_kinds(model)
    task = controller.task
    rows = task.indices
    if kinds is None or not np.array_equal(rows, np.sort(rows)):
        if _choice == "compiled":
            raise ConfigError(
                "--backend compiled: the kernel supports revolute and prismatic joints "
                "only; use --backend python"
            )
        return None
    axes = np.zeros((len(kinds), 3))
    for j, kind in enumerate(kinds):
        if kind in _UNALIGNED:
            axes[j] = model.joints[j + 1].extract().axis
    inertias = [
        np.concatenate([[Y.mass], np.asarray(Y.lever), np.asarray(Y.inertia).reshape(9)])
        for Y in model.inertias[1:]
    ]
    frame = model.frames[robot.frame_id]
    i64 = np.int64
    lim = robot.limits
    if stop is None:
        qidx, lower, upper = np.zeros(0, i64), np.zeros(0), np.zeros(0)
    else:
        qidx, lower, upper = stop.q_index.astype(i64), stop.lower, stop.upper
    g = controller.gains
    null = g.null_damping if controller._null else 0.0
    f64 = np.ascontiguousarray
    handle = _module.make(
        f64(kinds, dtype=i64),
        f64(axes),
        f64(list(model.parents)[1:], dtype=i64),
        f64([_se3(M) for M in model.jointPlacements[1:]]),
        f64(inertias),
        f64(model.armature, dtype=float),
        f64(model.gravity.vector, dtype=float),
        int(frame.parentJoint),
        f64(_se3(frame.placement)),
        controller.world_base,
        f64(_se3(robot.base_placement)),
        f64(rows, dtype=i64),
        f64(g.kp, dtype=float),
        f64(g.kd, dtype=float),
        float(null),
        not controller.gravity_free,
        f64(DIVERGENCE_FACTOR * lim.velocity, dtype=float),
        stop is not None,
        f64(qidx),
        f64(lower, dtype=float),
        f64(upper, dtype=float),
        f64(stop.velocity if stop is not None else lim.velocity, dtype=float),
        f64(stop.effort if stop is not None else lim.effort, dtype=float),
        1.0 / (rate * substeps),
        int(substeps),
    )
    return _Kernel(handle, model.nq, robot.nv)


class _Kernel:
    """One compiled kernel: runs rollouts into freshly allocated arrays."""

    def __init__(self, handle, nq: int, nv: int):
        self.handle, self.nq, self.nv = handle, nq, nv

    def run(self, p_d: np.ndarray, R_d: np.ndarray, q0: np.ndarray, motion_end: int):
        """One run over len(p_d) ticks.

        Returns:
            (q, v, tau) over the simulated ticks, diverged, early-stopped.
        """
        n = len(p_d)
        Q, V, T = np.empty((n, self.nq)), np.empty((n, self.nv)), np.empty((n, self.nv))
        end, diverged, stopped = _module.run(
            self.handle,
            np.ascontiguousarray(p_d, dtype=float),
            np.ascontiguousarray(R_d, dtype=float),
            np.ascontiguousarray(q0, dtype=float),
            n,
            int(motion_end),
            Q, V, T,
        )
        last = end + 1
        return Q[:last], V[:last], T[:last], diverged, stopped
