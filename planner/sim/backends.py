"""Simulation backends: who runs the closed loop of :mod:`planner.sim.simulator`.

A backend runs a batch of closed-loop rollouts of one controller (a single run is a
batch of one) and returns one :class:`~planner.sim.simulator.Rollout` per reference:

- :class:`PythonBackend`: the runs in lockstep, with Pinocchio's Python bindings
  (``abaInParallel`` for the dynamics, the controller's ``batch_torque`` for the law,
  with the rows of its per-tick inputs, :meth:`Controller.feed`, when it has any),
  optionally each run on its own perturbed plant (:mod:`planner.sim.plant`), and
  optionally with the torque recomputed at every integrator stage instead of held per
  tick (``PythonBackend(torque="stage")``, a continuous-time controller);
- :class:`CompiledBackend`: the same steps in C++ (:mod:`planner.sim.kernel`), one run at
  a time per thread, agreeing with the Python backend to rounding (about 1e-14
  relative) and ending every run at the same tick, on perturbed plants too.

The backend is chosen per call, by name or as an object (:func:`resolve_backend`):
``"auto"`` (compiled when it is built and supports the robot, else python),
``"python"`` or ``"compiled"``. Nothing is chosen per process. :func:`plant_backend`
chooses for a batch of perturbed plants, falling back to python with the reason.
"""

from __future__ import annotations

import abc
import threading
import weakref
from collections.abc import Callable, Sequence

import numpy as np
import pinocchio as pin

from planner.control.base import Controller
from planner.core.exceptions import ConfigError
from planner.reference.pose import PoseReference, held
from planner.sim import kernel as _kernel
from planner.sim.plant import COULOMB_VELOCITY, Plant, PlantBatch
from planner.sim.rollout import assemble
from planner.sim.threads import ThreadPool
from planner.sim.types import (
    DIVERGENCE_FACTOR,
    EarlyStop,
    Rollout,
    SimulationSettings,
    motion_ticks,
)

BACKENDS = ("auto", "python", "compiled")
TORQUE_READINGS = ("hold", "stage")  # PythonBackend(torque=...): held per tick, or per stage
CHECK_EVERY = 64  # ticks between the Python backend's divergence / early-stop checks


class Backend(abc.ABC):
    """Runs closed-loop rollouts.

    Attributes:
        name: ``"python"`` or ``"compiled"``.
    """

    name: str

    def unusable(self, controller: Controller) -> str | None:
        """Why this backend cannot simulate ``controller`` (None when it can)."""
        return None

    @abc.abstractmethod
    def run(
        self,
        controller: Controller,
        references: Sequence[PoseReference],
        q0: np.ndarray,
        settings: SimulationSettings,
        *,
        record: bool = False,
        stop: EarlyStop | None = None,
        plants: Sequence[Plant | None] | None = None,
        then: Callable[[int, Rollout], None] | None = None,
    ) -> list[Rollout]:
        """Run the closed loop from rest at ``q0`` over [0, T_f + settle] per reference.

        Args:
            controller: the controller (it holds the robot; any law of :mod:`planner.control`).
            references: the target pose trajectories (at least one).
            q0: common start configuration (Pinocchio, size nq).
            settings: rate, substeps, integrator and settle time.
            record: also store the measured and reference task coordinates.
            stop: early-stop rule (see :class:`~planner.sim.simulator.EarlyStop`).
            plants: one :class:`~planner.sim.plant.Plant` per reference (None: the
                controller's own model), or None for no plant at all.
            then: called as ``then(b, rollout)`` once per run b as soon as its rollout
                is assembled, in the thread that simulated it (the compiled backend's
                threads, so that, say, judging a run overlaps the others' simulation):
                it must be safe to call from several threads at once.

        Returns:
            One rollout per reference, in order; each depends only on its reference.
        """

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"

    def __reduce__(self):  # a backend pickles as its kind (caches are rebuilt)
        return (type(self), ())


def _first(mask: np.ndarray, offset: int) -> np.ndarray:
    """Index (plus ``offset``) of the first True along axis 0 per column, -1 if none."""
    hit = mask.any(axis=0)
    return np.where(hit, mask.argmax(axis=0) + offset, -1)


class _Watch:
    """Divergence and early-stop bookkeeping of a batch of runs, checked block-wise.

    A run diverges at a non-finite torque or a speed beyond ``DIVERGENCE_FACTOR`` times
    its limit. The outcome depends only on the first diverged tick, the first violating
    tick and the last tick of each run, never on where the blocks fall, so a run is cut
    at the exact tick where it would have ended had it been checked at every tick.
    """

    def __init__(self, last: np.ndarray, motion_end: np.ndarray, v_blowup, stop):
        self.last = last
        self.motion_end = motion_end
        self.v_blowup = v_blowup
        self.stop = stop
        self.k_div = np.full(last.shape, -1)
        self.k_viol = np.full(last.shape, -1)

    def check(self, rows, k0, q, v, tau):
        """Look at samples k0.. of ``rows`` and return (end tick, diverged, stopped) per
        row, end = -1 where the run goes on."""
        bad = ~np.isfinite(tau).all(axis=-1) | ~(np.abs(v) < self.v_blowup).all(axis=-1)
        first = _first(bad, k0)
        new = (self.k_div[rows] < 0) & (first >= 0)
        self.k_div[rows[new]] = first[new]
        end = self.last[rows].copy()
        k_div = self.k_div[rows]
        stopped = np.zeros(rows.shape, dtype=bool)
        if self.stop is not None:
            first = _first(self.stop.violated(q, v, tau), k0)
            new = (self.k_viol[rows] < 0) & (first >= 0)
            self.k_viol[rows[new]] = first[new]
            k_viol = self.k_viol[rows]
            s = np.maximum(k_viol, self.motion_end[rows])
            stopped = (k_viol >= 0) & (s < end)
            end = np.where(stopped, s, end)
        diverged = (k_div >= 0) & (k_div <= end)
        end = np.where(diverged, k_div, end)
        stopped &= ~diverged
        return end, diverged, stopped


class PythonBackend(Backend):
    """The runs in lockstep with Pinocchio's Python bindings.

    Every tick evaluates the controller (:meth:`Controller.batch_torque`) and the
    forward dynamics (``pinocchio.abaInParallel``) for all runs still going at once,
    with operations that act row by row, so a run's numbers are the same, bit for bit,
    alone or in any batch. Divergence and early stop are checked every
    :data:`CHECK_EVERY` ticks on the stored samples (:class:`_Watch`); a run leaves the
    batch at the first check after its end.

    ``run(..., plants=)`` takes one :class:`~planner.sim.plant.Plant` per reference (or
    None, the controller's own model): the controller sees the measured state, its
    command is applied after the plant's delay, and the plant's model, less its friction
    torque, gives the accelerations (:class:`~planner.sim.plant.PlantBatch`). A recorded
    torque is the applied one.

    ``torque="stage"`` (not the project's loop, which holds the torque per tick): the law
    is evaluated again at every stage of the integrator, at that stage's state and time
    (the reference sampled at the stage times, every h / 2), as a continuous-time
    simulation of the closed loop does; the recorded torque is the one at the tick (a law's
    own state, the integral of ``jtc``, still advances once per tick, held over the
    stages). With
    ``euler`` (one stage) both readings are the same. It differs from the held reading by
    O(dt) and converges to the continuous-time closed loop at the integrator's order as
    ``substeps`` grows (``tests/sim/test_stage_torque.py``). No plants with it.
    """

    name = "python"

    def __init__(self, torque: str = "hold") -> None:
        if torque not in TORQUE_READINGS:
            raise ConfigError(f"torque reading {torque!r}: choose one of "
                              f"{', '.join(TORQUE_READINGS)}")
        self.torque = torque

    def __repr__(self) -> str:
        return f"PythonBackend(torque={self.torque!r})"

    def __reduce__(self):
        return (type(self), (self.torque,))

    def run(self, controller, references, q0, settings, *, record=False, stop=None,
            plants: Sequence[Plant] | None = None, then=None):
        out = self._run(controller, references, q0, settings, record, stop, plants)
        if then is not None:
            for b, rollout in enumerate(out):
                then(b, rollout)
        return out

    def _run(self, controller, references, q0, settings, record, stop, plants):
        if plants is not None and len(plants) != len(references):
            raise ConfigError(f"{len(plants)} plants for {len(references)} references")
        stage = self.torque == "stage"
        if stage and plants is not None:
            raise ConfigError("torque='stage' runs on the controller's model: give no plants")
        robot = controller.robot
        model = robot.model
        B = len(references)
        dt = settings.dt
        substeps = settings.substeps
        h = settings.h
        scheme = settings.integrator
        nv, nq = robot.nv, model.nq
        ns = np.array([settings.n_ticks(r.duration) + 1 for r in references])
        n_max = int(ns.max())
        P_d, R_d, feeds, zds = _targets(controller, references, dt, ns, record)
        if stage:  # the targets every h / 2 (index 2 substeps k + c at t_k + c h / 2)
            fine = 2 * substeps
            P_f, R_f, feeds_f, _ = _targets(controller, references, dt / fine,
                                            (ns - 1) * fine + 1, False)
        HQ = np.empty((n_max, B, nq))
        HV = np.empty((n_max, B, nv))
        HT = np.empty((n_max, B, nv))
        HE = np.empty((n_max, B, controller.task.dim))  # task error z_d - z
        pos = controller.task.position_mask
        watch = _Watch(
            ns - 1,
            np.array([(stop.earliest_end if stop is not None else motion_ticks)(
                r.duration, settings.rate) for r in references]),
            DIVERGENCE_FACTOR * robot.limits.velocity,
            stop,
        )
        pool = controller._model_pool()
        aba, integrate = pin.abaInParallel, pin.integrate
        euclidean = nq == nv

        def accel(Q, V, TAU):  # reshape: Pinocchio returns a flat array when nv = 1
            return aba(1, pool, Q.T, V.T, TAU.T).reshape(nv, -1).T

        def advance(Q, dQ):  # q (+) dq per row
            if euclidean:
                return Q + dQ
            return np.array([integrate(model, Q[i], dQ[i]) for i in range(len(Q))])

        torque = controller.batch_torque
        # A law with state (jtc): S its state at this tick per run still going, S_next
        # that of the next tick, written by the tick's command only (not by a stage).
        stateful = controller.state_size > 0
        S = np.tile(controller.initial_state(), (B, 1)) if stateful else None
        S_next = np.empty_like(S) if stateful else None

        def carried(command: bool) -> dict:  # the law's state keywords (none: stateless)
            if not stateful:
                return {}
            return {"state": S, "next_state": S_next if command else None, "dt": dt}

        def law(Q, V, k, rows, E, command=True):  # the torque of runs ``rows`` at tick k
            return torque(Q, V, P_d[k, rows], R_d[k, rows], E,
                          {name: x[k, rows] for name, x in feeds.items()}, **carried(command))

        plant = None if plants is None else PlantBatch(plants, pool, nv, n_max, advance)

        def plant_accel(Q, V, TAU):  # the runs ``rows`` still going (read at each call)
            return plant.accel(rows, Q, V, TAU)

        dynamics = accel if plant is None else plant_accel

        rows = np.arange(B)
        full = plant is None  # every run still going, on the controller's model
        Q = np.tile(np.asarray(q0, dtype=float), (B, 1))
        V = np.zeros((B, nv))
        out: list[Rollout | None] = [None] * B
        k0, check_at = 0, min(CHECK_EVERY - 1, n_max - 1)
        with np.errstate(all="ignore"):
            for k in range(n_max):
                if full:
                    TAU = torque(Q, V, P_d[k], R_d[k], HE[k],
                                 {name: x[k] for name, x in feeds.items()}, **carried(True))
                    HQ[k], HV[k], HT[k] = Q, V, TAU
                else:
                    E = np.empty((rows.size, HE.shape[2]))
                    if plant is None:
                        TAU = law(Q, V, k, rows, E)
                    else:
                        TAU = plant.command(law, k, rows, Q, V, E)
                    HQ[k, rows], HV[k, rows], HT[k, rows], HE[k, rows] = Q, V, TAU, E
                if k == check_at:
                    sl = slice(k0, k + 1)
                    end, diverged, stopped = watch.check(
                        rows, k0, HQ[sl][:, rows], HV[sl][:, rows], HT[sl][:, rows]
                    )
                    done = (end >= 0) & (end <= k)
                    for i in np.flatnonzero(done):
                        b, last = rows[i], int(end[i]) + 1
                        goal = pin.SE3(R_d[ns[b] - 1, b], P_d[ns[b] - 1, b])
                        e = HE[:last, b]
                        out[b] = assemble(
                            robot, references[b], settings, HQ[:last, b].copy(),
                            HV[:last, b].copy(), HT[:last, b].copy(), bool(diverged[i]),
                            bool(stopped[i]), goal, zds[b],
                            (np.linalg.norm(e[:, pos], axis=1), np.linalg.norm(e[:, ~pos], axis=1)),
                        )
                    if done.any():
                        keep = ~done
                        rows, Q, V, TAU = rows[keep], Q[keep], V[keep], TAU[keep]
                        if stateful:
                            S, S_next = S[keep], S_next[keep]
                        full = False
                        if rows.size == 0:
                            break
                    k0, check_at = k + 1, min(k + CHECK_EVERY, n_max - 1)
                for j in range(substeps):
                    if stage:
                        Q, V = stage_step(scheme, dynamics, advance, h, Q, V,
                                          _stage_law(torque, P_f, R_f, feeds_f,
                                                     k * fine + 2 * j, rows, HE.shape[2],
                                                     carried(False)))
                    else:
                        Q, V = plant_step(scheme, dynamics, advance, h, Q, V, TAU)
                if stateful:
                    S, S_next = S_next, S
        return out  # type: ignore[return-value]


def _targets(controller, references, dt: float, ns: np.ndarray, record: bool):
    """The target poses (n_max, B, 3) and (n_max, B, 3, 3), the law's inputs by name
    (n_max, B, ...) and the recorded task coordinates (or None) per run, sampled every
    ``dt`` [s], ``ns[b]`` samples for run b and its last one held after them."""
    n_max, B = int(ns.max()), len(references)
    P_d = np.empty((n_max, B, 3))
    R_d = np.empty((n_max, B, 3, 3))
    zds = []
    feeds: dict[str, np.ndarray] = {}
    for b, r in enumerate(references):
        p, R, z_d = r.sample(dt, int(ns[b]))
        P_d[: ns[b], b], P_d[ns[b] :, b] = p, p[-1]
        R_d[: ns[b], b], R_d[ns[b] :, b] = R, R[-1]
        for name, x in controller.feed(r, dt, int(ns[b])).items():
            if name not in feeds:
                feeds[name] = np.zeros((n_max, B, *x.shape[1:]))
            feeds[name][: ns[b], b], feeds[name][ns[b] :, b] = x, x[-1]
        zds.append(z_d if record else None)
    return P_d, R_d, feeds, zds


def _stage_law(torque, P_f, R_f, feeds_f, base: int, rows, m: int, carried: dict):
    """``law(Q, V, c)``: the torque of runs ``rows`` at the state (Q, V) of the stage
    c half steps after the sample ``base`` of the fine targets (c = 0, 1, 2); m is the
    task dimension (the law's error output, discarded); ``carried`` the law's state
    keywords (its state of the tick, held over the stages, never advanced here)."""
    scratch = np.empty((rows.size, m))

    def law(Q, V, c):
        i = base + c
        return torque(Q, V, P_f[i, rows], R_f[i, rows], scratch,
                      {name: x[i, rows] for name, x in feeds_f.items()}, **carried)

    return law


def stage_step(scheme: str, accel, advance, h: float, Q, V, law):
    """One step of ``scheme`` with the torque recomputed at every stage,
    ``law(Q_stage, V_stage, c)``, c the stage's time in half steps (0, 1 or 2) after
    the step's start; otherwise as :func:`plant_step` (the same stages and weights)."""
    h2 = 0.5 * h
    if scheme == "euler":
        V = V + h * accel(Q, V, law(Q, V, 0))
        return advance(Q, h * V), V
    a1 = accel(Q, V, law(Q, V, 0))
    if scheme == "heun":
        V1 = V + h * a1
        Q1 = advance(Q, h * V)
        a2 = accel(Q1, V1, law(Q1, V1, 2))
        return advance(Q, h2 * (V + V1)), V + h2 * (a1 + a2)
    V1 = V + h2 * a1
    Q1 = advance(Q, h2 * V)
    a2 = accel(Q1, V1, law(Q1, V1, 1))
    V2 = V + h2 * a2
    Q2 = advance(Q, h2 * V1)
    a3 = accel(Q2, V2, law(Q2, V2, 1))
    V3 = V + h * a3
    Q3 = advance(Q, h * V2)
    a4 = accel(Q3, V3, law(Q3, V3, 2))
    h6 = h / 6.0
    Q = advance(Q, h6 * (V + 2.0 * V1 + 2.0 * V2 + V3))
    return Q, V + h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)


def plant_step(scheme: str, accel, advance, h: float, Q, V, TAU):
    """One step of the integrator ``scheme`` (``rk4``, ``heun`` or ``euler``, the
    semi-implicit Euler step) with the torque held; arguments and result as
    :func:`rk4_step`."""
    if scheme == "rk4":
        return rk4_step(accel, advance, h, Q, V, TAU)
    if scheme == "heun":
        return heun_step(accel, advance, h, Q, V, TAU)
    V = V + h * accel(Q, V, TAU)
    return advance(Q, h * V), V


def heun_step(accel, advance, h: float, Q, V, TAU):
    """One step of Heun's (trapezoidal) second-order Runge-Kutta method with the torque
    held; arguments and result as :func:`rk4_step` (``rollout.cpp`` writes the same
    operations in the same order)."""
    h2 = 0.5 * h
    a1 = accel(Q, V, TAU)
    V1 = V + h * a1
    a2 = accel(advance(Q, h * V), V1, TAU)
    Q = advance(Q, h2 * (V + V1))
    return Q, V + h2 * (a1 + a2)


def rk4_step(accel, advance, h: float, Q, V, TAU):
    """One classical Runge-Kutta step with the torque held (the scheme of
    :mod:`planner.sim.simulator`; ``rollout.cpp`` writes the same operations in the same
    order).

    Args:
        accel: ``accel(Q, V, TAU)``, the joint accelerations (ABA) per row.
        advance: ``advance(Q, dQ)``, q (+) dq per row.
        h: the step in [s].
        Q: configurations, (B, nq).
        V: joint velocities, (B, nv).
        TAU: the held torques, (B, nv).

    Returns:
        (Q, V) after the step.
    """
    h2, h6 = 0.5 * h, h / 6.0
    a1 = accel(Q, V, TAU)
    V1 = V + h2 * a1
    a2 = accel(advance(Q, h2 * V), V1, TAU)
    V2 = V + h2 * a2
    a3 = accel(advance(Q, h2 * V1), V2, TAU)
    V3 = V + h * a3
    a4 = accel(advance(Q, h * V2), V3, TAU)
    Q = advance(Q, h6 * (V + 2.0 * V1 + 2.0 * V2 + V3))
    return Q, V + h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)


class CompiledBackend(Backend):
    """The runs in C++ (:mod:`planner.sim.kernel`), spread over ``_kernel.threads()``
    threads, each with its own kernel; a run's numbers depend only on its own reference
    (and plant), never on the thread or the other runs.

    ``run(..., plants=)`` runs each reference on its own
    :class:`~planner.sim.plant.Plant` as :class:`PythonBackend` does (the same laws; the
    noise drawn from the plant's seed in Python, :func:`planner.sim.kernel.plant_buffers`);
    a plant whose model has other joints than the controller's is refused
    (:meth:`unusable_plants`).

    The kernels built for a controller are kept on this backend (per rate, substep
    count, integrator, stop rule and thread), for as long as the controller lives.
    """

    name = "compiled"

    def __init__(self) -> None:
        self._kernels: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
        self._threads = ThreadPool(self)  # kept from batch to batch

    def unusable(self, controller: Controller) -> str | None:
        if controller in self._kernels:
            return None
        reason = _kernel.unsupported(controller)
        if reason is None:
            self._kernels[controller] = {}
        return reason

    def unusable_plants(self, controller: Controller,
                        plants: Sequence[Plant | None] | None) -> str | None:
        """Why this backend cannot simulate ``plants`` under ``controller`` (None when it
        can)."""
        reason = self.unusable(controller)
        if reason is not None or plants is None:
            return reason
        model = controller.robot.model
        return next((r for r in (_kernel.plant_unsupported(p, model)
                                 for p in plants if p is not None) if r), None)

    def _kernel(self, controller, settings: SimulationSettings, stop, slot: int):
        cache = self._kernels[controller]
        key = (float(settings.rate), int(settings.substeps), settings.integrator, id(stop), slot)
        if key not in cache:  # the stop rule is kept with its kernel, so its id stays unique
            cache[key] = (stop, _kernel.Kernel(controller, settings.rate, settings.substeps,
                                                 stop, settings.integrator))
        return cache[key][1]

    def run(self, controller, references, q0, settings, *, record=False, stop=None,
            plants: Sequence[Plant | None] | None = None, then=None):
        _check(self, controller)
        if plants is not None:
            if len(plants) != len(references):
                raise ConfigError(f"{len(plants)} plants for {len(references)} references")
            reason = self.unusable_plants(controller, plants)
            if reason is not None:
                raise ConfigError(f"backend 'compiled': {reason}; choose backend 'python'")
        threads = min(_kernel.threads(), len(references))
        kernels = [self._kernel(controller, settings, stop, i) for i in range(threads)]
        out: list[Rollout | None] = [None] * len(references)
        robot, task = controller.robot, controller.task

        def one(kernel, reference: PoseReference, plant: Plant | None) -> Rollout:
            n = settings.n_ticks(reference.duration) + 1
            chart = reference.chart(settings.dt, n)
            feed = controller.feed(reference, settings.dt, n)
            end = (stop.earliest_end if stop is not None else motion_ticks)(
                reference.duration, settings.rate)
            buffers = (None if plant is None else
                       _kernel.plant_buffers(plant, n, robot.nv, COULOMB_VELOCITY))
            qs, vs, taus, e_pos, e_rot, z, diverged, stopped = kernel.run(
                chart, n, q0, end, feed, measure=record, plant=buffers)
            goal = pin.SE3(task.rotation_from_chart(chart[-1, 3:]), chart[-1, :3])
            z_d = held(chart[:, task.indices], n) if record else None
            return assemble(robot, reference, settings, qs, vs, taus, diverged, stopped,
                            goal, z_d, (e_pos, e_rot), z)

        # Longest runs first, each thread taking the next when it is free: the runs of a
        # generation differ in length up to tenfold (T_f in [t_min, t_max]).
        queue = iter(sorted(range(len(references)), key=lambda b: -references[b].duration))
        lock = threading.Lock()

        def work(i: int) -> None:
            while True:
                with lock:
                    b = next(queue, None)
                if b is None:
                    return
                out[b] = one(kernels[i], references[b], None if plants is None else plants[b])
                if then is not None:
                    then(b, out[b])

        if threads == 1:
            work(0)
        else:
            self._threads.map(work, threads)
        return out  # type: ignore[return-value]


def available_backends() -> list[str]:
    """The concrete backends usable in this installation: ``python``, and ``compiled``
    when the kernel is built (it may still not support every robot)."""
    return ["python", "compiled"] if _kernel.available() else ["python"]


def resolve_backend(choice: str | Backend, controller: Controller) -> Backend:
    """The backend that is to simulate ``controller``.

    Args:
        choice: ``"auto"`` (compiled when the kernel is built and supports the robot's
            joints, else python), ``"python"``, ``"compiled"``, or a backend object.
        controller: the controller to simulate.

    Raises:
        ConfigError: an unknown name, or a compiled backend that cannot simulate this
            controller (the kernel is not built, or the robot has a joint it lacks).
    """
    if isinstance(choice, Backend):
        backend = choice
    elif choice == "python":
        return PythonBackend()
    elif choice == "auto":
        compiled = CompiledBackend()
        return PythonBackend() if compiled.unusable(controller) else compiled
    elif choice == "compiled":
        backend = CompiledBackend()
    else:
        raise ConfigError(f"backend {choice!r}: choose one of {', '.join(BACKENDS)}")
    _check(backend, controller)
    return backend


def plant_backend(choice: str | Backend, controller: Controller,
                  plants: Sequence[Plant | None]) -> tuple[Backend, str | None]:
    """The backend that is to simulate ``plants`` under ``controller``: ``choice``
    resolved as :func:`resolve_backend` does, but python instead of a compiled backend
    that cannot run these plants.

    Returns:
        (backend, why it is not the compiled one; None when it is).
    """
    backend = resolve_backend(choice, controller)
    if not isinstance(backend, CompiledBackend):
        return backend, (CompiledBackend().unusable(controller)
                         or f"backend {backend.name!r} chosen")
    reason = backend.unusable_plants(controller, plants)
    return (PythonBackend(), reason) if reason else (backend, None)


def _check(backend: Backend, controller: Controller) -> None:
    """Raise ConfigError when ``backend`` cannot simulate ``controller``."""
    reason = backend.unusable(controller)
    if reason is not None:
        hint = "reinstall with a C++ compiler or " if not _kernel.available() else ""
        raise ConfigError(f"backend {backend.name!r}: {reason}; {hint}choose backend 'python'")
