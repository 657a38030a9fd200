"""The lockstep Python loop with a perturbed plant per run (:class:`PlantBackend`).

The same steps as :class:`planner.sim.backends.PythonBackend`, with each run's
:class:`~planner.sim.plant.Plant` in the loop: the controller (the nominal model) sees
the measured state and its command is applied after the plant's delay; the plant's own
model, less its friction torque, gives the accelerations. Runs sharing a plant model are
integrated by one ``abaInParallel`` call, a
perturbed model by one ABA per run. A run's numbers depend only on its reference and
its plant, never on the other runs of the batch; a plant without any perturbation gives
the :class:`~planner.sim.backends.PythonBackend` run bit for bit.

The compiled kernel simulates the controller's own model only and is not used here.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from planner.core.exceptions import ConfigError
from planner.sim.backends import CHECK_EVERY, PythonBackend, _Watch, plant_step
from planner.sim.plant import COULOMB_VELOCITY, Plant
from planner.sim.rollout import assemble
from planner.sim.types import DIVERGENCE_FACTOR, Rollout, motion_ticks


class PlantBackend(PythonBackend):
    """:class:`PythonBackend` that also takes ``plants`` (one per reference, or None)."""

    name = "python"

    def run(self, controller, references, q0, settings, *, record=False, stop=None,
            plants: Sequence[Plant] | None = None):
        if plants is None:
            return super().run(controller, references, q0, settings, record=record, stop=stop)
        if len(plants) != len(references):
            raise ConfigError(f"{len(plants)} plants for {len(references)} references")
        return _run(controller, references, q0, settings, list(plants), record, stop)


def _run(controller, references, q0, settings, plants: list[Plant], record, stop
         ) -> list[Rollout]:
    robot = controller.robot
    model = robot.model
    B = len(references)
    dt, substeps, h, scheme = settings.dt, settings.substeps, settings.h, settings.integrator
    nv, nq = robot.nv, model.nq
    ns = np.array([settings.n_ticks(r.duration) + 1 for r in references])
    n_max = int(ns.max())
    P_d = np.empty((n_max, B, 3))
    R_d = np.empty((n_max, B, 3, 3))
    zds = []
    m = controller.task.dim
    feeds: dict[str, np.ndarray] = {}  # the law's per-tick inputs (Controller.feed)
    for b, r in enumerate(references):
        p, R, z_d = r.sample(dt, int(ns[b]))
        P_d[: ns[b], b], P_d[ns[b]:, b] = p, p[-1]
        R_d[: ns[b], b], R_d[ns[b]:, b] = R, R[-1]
        for name, x in controller.feed(r, dt, int(ns[b])).items():
            if name not in feeds:
                feeds[name] = np.zeros((n_max, B, *x.shape[1:]))
            feeds[name][: ns[b], b], feeds[name][ns[b]:, b] = x, x[-1]
        zds.append(z_d if record else None)
    HQ = np.empty((n_max, B, nq))
    HV = np.empty((n_max, B, nv))
    HT = np.empty((n_max, B, nv))  # applied torque
    HC = np.empty((n_max, B, nv))  # commanded torque
    HE = np.empty((n_max, B, m))
    pos = controller.task.position_mask
    watch = _Watch(ns - 1, np.array([motion_ticks(r.duration, settings.rate) for r in references]),
                   DIVERGENCE_FACTOR * robot.limits.velocity, stop)
    delay = np.array([int(p.delay) for p in plants])
    delayed = bool(delay.any())
    rubbing = any(p.has_friction for p in plants)
    VIS = np.array([p.viscous for p in plants], dtype=float).reshape(B, nv)
    COU = np.array([p.coulomb for p in plants], dtype=float).reshape(B, nv)
    noisy = any(p.has_noise for p in plants)
    if noisy:
        NQ, NV = np.zeros((n_max, B, nv)), np.zeros((n_max, B, nv))
        for b, p in enumerate(plants):
            if p.has_noise:
                nq_, nv_ = p.noise(n_max, nv)
                NQ[:, b], NV[:, b] = p.noise_q * nq_, p.noise_v * nv_
    # Runs on the nominal model share one abaInParallel call (as in PythonBackend); a
    # perturbed model takes one ABA per run: either way, whatever the batch.
    nominal_pool = controller._model_pool()
    on_nominal = np.array([p.nominal_model for p in plants])
    models = [p.model for p in plants]
    datas = [None if p.nominal_model else p.model.createData() for p in plants]
    selections: dict[int, tuple] = {}
    aba, integrate = pin.abaInParallel, pin.integrate
    euclidean = nq == nv
    state = {"rows": np.arange(B)}

    def accel(Q, V, TAU):
        rows = state["rows"]
        T = TAU - (VIS[rows] * V + COU[rows] * np.tanh(V / COULOMB_VELOCITY)) if rubbing else TAU
        if rows.size not in selections:  # rows only shrink: their count names them
            nom = on_nominal[rows]
            selections[rows.size] = (nom.all(), np.flatnonzero(nom), np.flatnonzero(~nom))
        everyone, nom, own = selections[rows.size]
        if everyone:
            return aba(1, nominal_pool, Q.T, V.T, T.T).reshape(nv, -1).T
        out = np.empty_like(V)
        if nom.size:
            out[nom] = aba(1, nominal_pool, Q[nom].T, V[nom].T, T[nom].T).reshape(nv, -1).T
        for i in own:
            b = rows[i]
            out[i] = pin.aba(models[b], datas[b], Q[i], V[i], T[i])
        return out

    def advance(Q, dQ):
        if euclidean:
            return Q + dQ
        return np.array([integrate(model, Q[i], dQ[i]) for i in range(len(Q))])

    torque = controller.batch_torque

    def law(Q, V, k, rows, E):
        return torque(Q, V, P_d[k, rows], R_d[k, rows], E,
                      {name: x[k, rows] for name, x in feeds.items()})

    rows = np.arange(B)
    Q = np.tile(np.asarray(q0, dtype=float), (B, 1))
    V = np.zeros((B, nv))
    out: list[Rollout | None] = [None] * B
    k0, check_at = 0, min(CHECK_EVERY - 1, n_max - 1)
    with np.errstate(all="ignore"):
        for k in range(n_max):
            E = np.empty((rows.size, m))
            if noisy:
                Qm = advance(Q, NQ[k, rows])
                CMD = law(Qm, V + NV[k, rows], k, rows, np.empty((rows.size, m)))
                law(Q, V, k, rows, E)  # the true task error (arrival is judged on it)
            else:
                CMD = law(Q, V, k, rows, E)
            HC[k, rows] = CMD
            TAU = HC[np.maximum(k - delay[rows], 0), rows] if delayed else CMD
            HQ[k, rows], HV[k, rows], HT[k, rows], HE[k, rows] = Q, V, TAU, E
            if k == check_at:
                sl = slice(k0, k + 1)
                end, diverged, stopped = watch.check(
                    rows, k0, HQ[sl][:, rows], HV[sl][:, rows], HT[sl][:, rows])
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
                    state["rows"] = rows
                    if rows.size == 0:
                        break
                k0, check_at = k + 1, min(k + CHECK_EVERY, n_max - 1)
            for _ in range(substeps):
                Q, V = plant_step(scheme, accel, advance, h, Q, V, TAU)
    return out  # type: ignore[return-value]
