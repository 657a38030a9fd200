"""Numerical pieces the task-space laws share: whether gravity vanishes, the batched
rotation error, the null-space projector and the right inverse of a wide Jacobian."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from planner.model.robot import RobotModel


def gravity_vanishes(robot: RobotModel, tol: float = 1e-12) -> bool:
    """True when G(q) is zero at every configuration, decided from the joint axes.

    If every revolute axis is parallel to gravity and every prismatic axis is
    perpendicular to it at one configuration, moving any joint turns or shifts the
    bodies after it about or along a vertical or horizontal direction, so the axes keep
    these directions at every configuration, no body's height ever changes, the
    potential energy is constant and G = dV/dq vanishes identically (a planar arm in a
    horizontal plane). Zero gravity also qualifies.

    Args:
        robot: the robot model.
        tol: largest sine (revolute) or cosine (prismatic) between axis and gravity.
    """
    g = np.asarray(robot.model.gravity.linear, dtype=float)
    norm = float(np.linalg.norm(g))
    if norm == 0.0:
        return True
    n = g / norm
    data = robot.model.createData()
    J = pin.computeJointJacobians(robot.model, data, pin.neutral(robot.model))
    J = np.reshape(J, (6, robot.nv))
    for k in range(robot.nv):
        lin, ang = J[:3, k], J[3:, k]
        if np.linalg.norm(ang) > 0.5:
            if np.linalg.norm(np.cross(ang / np.linalg.norm(ang), n)) > tol:
                return False
        elif abs(float(np.dot(lin / np.linalg.norm(lin), n))) > tol:
            return False
    return True


def rotation_error_batch(R_d: np.ndarray, R: np.ndarray) -> np.ndarray:
    """``log3(R_d[b] R[b]^T)`` for a batch of rotations, shape (B, 3) in [rad].

    Uses theta = atan2(|w| / 2, (tr - 1) / 2) with w the skew part of R_d R^T, accurate
    for every angle up to pi - 1e-3; rows closer to a half turn fall back to
    ``pinocchio.log3``. Every operation acts row by row, so a row's result does not
    depend on the other rows of the batch (a test checks this bit for bit).

    Args:
        R_d: target rotations, (B, 3, 3).
        R: measured rotations, (B, 3, 3).
    """
    E = np.matmul(R_d, R.transpose(0, 2, 1))
    w = np.empty((E.shape[0], 3))
    np.subtract(E[:, 2, 1], E[:, 1, 2], out=w[:, 0])
    np.subtract(E[:, 0, 2], E[:, 2, 0], out=w[:, 1])
    np.subtract(E[:, 1, 0], E[:, 0, 1], out=w[:, 2])
    nw = np.sqrt((w * w).sum(axis=1))
    theta = np.arctan2(0.5 * nw, (E[:, 0, 0] + E[:, 1, 1] + E[:, 2, 2] - 1.0) * 0.5)
    # theta / |w| tends to 1/2 as theta -> 0; w = 0 exactly gives theta = 0 and e = 0.
    w *= (theta / np.maximum(nw, 1e-300))[:, None]
    if not (theta < np.pi - 1e-3).all():
        for b in np.flatnonzero(~(theta < np.pi - 1e-3)):
            w[b] = pin.log3(E[b])
    return w


def null_projector(J: np.ndarray) -> np.ndarray:
    """I - J^+ J for one Jacobian (m, n) or a stack (B, m, n).

    A non-finite Jacobian (a diverged run) gives a NaN projector, so the torque turns
    non-finite and the simulator flags the run as diverged, instead of the SVD failing.
    """
    n = J.shape[-1]
    finite = np.isfinite(J).all(axis=(-2, -1))
    if np.all(finite):
        return np.eye(n) - np.matmul(np.linalg.pinv(J), J)
    N = np.full(J.shape[:-2] + (n, n), np.nan)
    if J.ndim == 3 and finite.any():
        N[finite] = np.eye(n) - np.matmul(np.linalg.pinv(J[finite]), J[finite])
    return N


# A wide Jacobian whose QR factor of J^T has a diagonal ratio min / max above this is
# inverted with the QR factors; below it (near a singularity) with the SVD.
RIGHT_INVERSE_DIAG_RATIO = 1e-6


def right_inverse(J: np.ndarray, X: np.ndarray) -> np.ndarray:
    """J^+ x for a stack of wide Jacobians J (B, m, n), m <= n, and vectors X (B, m).

    With J^T = Q R (reduced QR: Q (n, m), R (m, m) upper triangular) the minimum-norm
    solution of J y = x is y = Q R^-T x. It equals numpy.linalg.pinv(J) x to rounding
    where |diag R| has a ratio min / max above :data:`RIGHT_INVERSE_DIAG_RATIO`, at a
    fraction of the cost of the SVD; elsewhere (near a singularity) pinv(J) x is used.
    A non-finite J gives NaN (a diverged run, then flagged). The compiled kernel
    (``RightInverse`` in rollout.cpp) makes the same choice.
    """
    B, n = J.shape[0], J.shape[-1]
    out = np.full((B, n), np.nan)
    finite = np.isfinite(J).all(axis=(-2, -1)) & np.isfinite(X).all(axis=-1)
    if not finite.any():
        return out
    rows = np.flatnonzero(finite)
    Q, R = np.linalg.qr(J[rows].transpose(0, 2, 1))
    d = np.abs(np.diagonal(R, axis1=-2, axis2=-1))
    fast = d.min(axis=-1) > RIGHT_INVERSE_DIAG_RATIO * d.max(axis=-1)
    if fast.any():
        z = np.linalg.solve(R[fast].transpose(0, 2, 1), X[rows[fast]][:, :, None])
        out[rows[fast]] = np.matmul(Q[fast], z)[:, :, 0]
    slow = rows[~fast]
    if slow.size:
        out[slow] = np.matmul(np.linalg.pinv(J[slow]), X[slow][:, :, None])[:, :, 0]
    return out


def null_component(J: np.ndarray, V: np.ndarray) -> np.ndarray:
    """(I - J^+ J) v for stacks J (B, m, n) and V (B, n): the part of the joint velocity
    that does not move the task (:func:`right_inverse`)."""
    return V - right_inverse(J, np.matmul(J, V[:, :, None])[:, :, 0])


