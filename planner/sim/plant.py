"""The simulated plant when it is not the controller's model: a perturbed robot.

A :class:`Plant` is what the robot really is in one sample of a robust plan
(docs/robustness.md): its own Pinocchio model (a payload at the tool frame, link masses,
centres of mass and inertias off by stated factors), joint friction, a torque-command
delay in controller ticks and measurement noise on q and q̇. The controller keeps the
nominal model: it does not know the error.

The laws, per joint, with q̇ the true joint velocity:

- friction torque ``tau_f = b q̇ + c tanh(q̇ / COULOMB_VELOCITY)`` (b viscous
  [N·m·s/rad], c Coulomb [N·m]; the tanh is a smooth sign), opposing the motion: the
  plant integrates ``q̈ = ABA(q, q̇, tau_applied - tau_f)``;
- delay d ticks: ``tau_applied[k] = tau_cmd[max(k - d, 0)]`` (before the start the
  robot is held with the tick-0 command); the recorded torque is the applied one, the
  one the effort limit bounds;
- noise: the controller sees ``q (+) sigma_q n_q`` and ``q̇ + sigma_v n_v``, n standard
  normal, drawn per tick from the plant's own seed (so a sample's noise does not depend on
  the batch it runs in, nor on T_f: tick k gets the same draw for every T_f).

Both backends run plants (``run(..., plants=)``): :class:`planner.sim.backends.PythonBackend`
in its lockstep loop, calling a :class:`PlantBatch` for the command and the accelerations,
and :class:`planner.sim.backends.CompiledBackend` in C++ with the same laws (the plant's
model parameters, friction, delay and this module's noise draws handed over by
:func:`planner.sim.kernel.plant_buffers`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

COULOMB_VELOCITY = 1e-2  # [rad/s or m/s] the width of the smooth sign of Coulomb friction


@dataclass(frozen=True, eq=False)
class Plant:
    """One perturbed robot (module docstring).

    Attributes:
        model: the plant's Pinocchio model (same joints as the controller's).
        viscous: viscous friction per DOF [N·m·s/rad or N·s/m], (nv,).
        coulomb: Coulomb friction per DOF [N·m or N], (nv,).
        delay: torque-command delay in controller ticks (>= 0).
        noise_q: standard deviation of the position measurement noise [rad or m].
        noise_v: standard deviation of the velocity measurement noise [rad/s or m/s].
        seed: seed of this plant's noise stream.
        label: what the sample is (``corner 1``, ``lhs 3``, ...).
        nominal_model: ``model`` is the controller's model itself (no model error).
    """

    model: pin.Model
    viscous: np.ndarray
    coulomb: np.ndarray
    delay: int = 0
    noise_q: float = 0.0
    noise_v: float = 0.0
    seed: int = 0
    label: str = ""
    nominal_model: bool = False
    _pool: list = field(default_factory=list, repr=False)

    @property
    def has_friction(self) -> bool:
        return bool(np.any(self.viscous != 0.0) or np.any(self.coulomb != 0.0))

    @property
    def has_noise(self) -> bool:
        return self.noise_q > 0.0 or self.noise_v > 0.0

    def friction(self, v: np.ndarray) -> np.ndarray:
        """The friction torque at joint velocities ``v`` (rows of nv), the law of the
        module docstring."""
        return self.viscous * v + self.coulomb * np.tanh(v / COULOMB_VELOCITY)

    def pool(self) -> pin.ModelPool:
        """A one-model pool of :attr:`model` for ``abaInParallel`` (made once)."""
        if not self._pool:
            self._pool.append(pin.ModelPool(self.model, 1))
        return self._pool[0]

    def noise(self, n: int, nv: int) -> tuple[np.ndarray, np.ndarray]:
        """The standard-normal draws of ticks 0..n-1 for q and q̇, (n, nv) each (the first
        rows are the same for every n)."""
        rng = np.random.default_rng([int(self.seed), 25])
        both = rng.standard_normal((n, 2 * nv))
        return both[:, :nv], both[:, nv:]

    def __reduce__(self):  # the pool is rebuilt where the plant is used
        return (_plant, (self.model, self.viscous, self.coulomb, self.delay, self.noise_q,
                         self.noise_v, self.seed, self.label, self.nominal_model))


def _plant(*args) -> Plant:
    return Plant(*args)


def perturbed_model(
    model: pin.Model,
    frame_id: int,
    payload_mass: float = 0.0,
    payload_com: np.ndarray | None = None,
    payload_inertia: np.ndarray | None = None,
    mass_scale: np.ndarray | None = None,
    com_scale: np.ndarray | None = None,
    inertia_scale: np.ndarray | None = None,
) -> pin.Model:
    """A copy of ``model`` with a payload and scaled link inertias (``model`` itself when
    nothing changes, so a zero perturbation is the nominal model bit for bit).

    Args:
        model: the nominal model.
        frame_id: the tool frame the payload is fixed to.
        payload_mass: [kg] (0: none).
        payload_com: the payload's centre of mass in the tool frame [m], (3,).
        payload_inertia: its principal moments about the centre of mass along the tool
            frame's axes [kg·m²], (3,).
        mass_scale: factor per body (joint 1..nj) on its mass, (nj,).
        com_scale: factor per body on its centre of mass (the lever from the joint), (nj,).
        inertia_scale: factor per body on its rotational inertia about its centre of mass.
    """
    nj = model.njoints - 1
    scales = [np.ones(nj) if s is None else np.asarray(s, dtype=float)
              for s in (mass_scale, com_scale, inertia_scale)]
    scaled = any(np.any(s != 1.0) for s in scales)
    if payload_mass == 0.0 and not scaled:
        return model
    out = model.copy()
    if scaled:
        for j in range(1, nj + 1):
            Y = out.inertias[j]
            out.inertias[j] = pin.Inertia(
                float(Y.mass) * scales[0][j - 1],
                np.asarray(Y.lever) * scales[1][j - 1],
                np.asarray(Y.inertia) * scales[2][j - 1],
            )
    if payload_mass != 0.0:
        frame = out.frames[frame_id]
        com = np.zeros(3) if payload_com is None else np.asarray(payload_com, dtype=float)
        rot = np.diag(np.zeros(3) if payload_inertia is None else np.asarray(payload_inertia,
                                                                             dtype=float))
        Y = frame.placement.act(pin.Inertia(float(payload_mass), com, rot))
        j = frame.parentJoint
        out.inertias[j] = out.inertias[j] + Y
    return out


class PlantBatch:
    """The plants of one lockstep batch (:class:`planner.sim.backends.PythonBackend`),
    one per run: what the loop asks of them is the applied torque of a tick
    (:meth:`command`: measurement noise, then the command delay) and the accelerations
    (:meth:`accel`: the plant's model, less its friction torque).

    Runs sharing the controller's model are integrated by one ``abaInParallel`` call, a
    perturbed model by one ABA per run. A run's numbers depend only on its reference and
    its plant, never on the other runs of the batch; a plant without any perturbation
    gives the run without a plant bit for bit.

    Args:
        plants: one per run of the batch.
        pool: the controller's model pool (``abaInParallel``).
        nv: degrees of freedom.
        n_max: ticks of the longest run.
        advance: ``advance(Q, dQ)``, q (+) dq per row (the noisy measurement of q).
    """

    def __init__(self, plants: Sequence[Plant], pool, nv: int, n_max: int, advance):
        B = len(plants)
        self.nv, self.nominal_pool, self.advance = nv, pool, advance
        self.delay = np.array([int(p.delay) for p in plants])
        self.delayed = bool(self.delay.any())
        self.HC = np.empty((n_max, B, nv))  # commanded torque
        self.rubbing = any(p.has_friction for p in plants)
        self.VIS = np.array([p.viscous for p in plants], dtype=float).reshape(B, nv)
        self.COU = np.array([p.coulomb for p in plants], dtype=float).reshape(B, nv)
        self.noisy = any(p.has_noise for p in plants)
        if self.noisy:
            self.NQ, self.NV = np.zeros((n_max, B, nv)), np.zeros((n_max, B, nv))
            for b, p in enumerate(plants):
                if p.has_noise:
                    nq_, nv_ = p.noise(n_max, nv)
                    self.NQ[:, b], self.NV[:, b] = p.noise_q * nq_, p.noise_v * nv_
        self.on_nominal = np.array([p.nominal_model for p in plants])
        self.models = [p.model for p in plants]
        self.datas = [None if p.nominal_model else p.model.createData() for p in plants]
        self.selections: dict[int, tuple] = {}

    def command(self, law, k: int, rows, Q, V, E):
        """The torque applied at tick ``k`` to runs ``rows`` (at true states Q, V).

        ``law(Q, V, k, rows, E, command=True)`` is the controller's torque, writing the
        task error to ``E``; with noise it sees the measured state, and is evaluated once
        more on the true state for the task error ``E`` (arrival is judged on it), with
        ``command=False``: a law's own state (the integral of ``jtc``) advances with the
        command only."""
        if self.noisy:
            CMD = law(self.advance(Q, self.NQ[k, rows]), V + self.NV[k, rows], k, rows,
                      np.empty(E.shape))
            law(Q, V, k, rows, E, command=False)
        else:
            CMD = law(Q, V, k, rows, E)
        self.HC[k, rows] = CMD
        return self.HC[np.maximum(k - self.delay[rows], 0), rows] if self.delayed else CMD

    def accel(self, rows, Q, V, TAU):
        """The accelerations of runs ``rows`` under the held torques ``TAU``."""
        nv = self.nv
        T = TAU
        if self.rubbing:
            T = TAU - (self.VIS[rows] * V + self.COU[rows] * np.tanh(V / COULOMB_VELOCITY))
        if rows.size not in self.selections:  # rows only shrink: their count names them
            nom = self.on_nominal[rows]
            self.selections[rows.size] = (nom.all(), np.flatnonzero(nom), np.flatnonzero(~nom))
        everyone, nom, own = self.selections[rows.size]
        aba = pin.abaInParallel
        if everyone:
            return aba(1, self.nominal_pool, Q.T, V.T, T.T).reshape(nv, -1).T
        out = np.empty_like(V)
        if nom.size:
            out[nom] = aba(1, self.nominal_pool, Q[nom].T, V[nom].T, T[nom].T).reshape(nv, -1).T
        for i in own:
            b = rows[i]
            out[i] = pin.aba(self.models[b], self.datas[b], Q[i], V[i], T[i])
        return out
