"""Inverse instantaneous kinematics of a trajectory with a chosen d2(t) (eq. 19-20).

The augmented system [J; e2^T] Qdot = [Xdot; d2dot] and [J; e2^T] Qddot = [Xddot - dJ/dt Qdot;
d2ddot] gives the joint rates the machine really has. The report's eq. 27 (pseudo-inverse, no
dJ/dt term) gives the minimum-norm rates instead, which do not follow the chosen d2(t).
"""

from __future__ import annotations

import numpy as np

from ocp.model.functions import evaluate


def arm_task(X: np.ndarray, branch_i: int) -> np.ndarray:
    """X in the DGM's coordinates: alpha_arm = alpha on branch i = 1, -alpha on i = 2."""
    out = np.array(X, dtype=float, copy=True)
    if branch_i == 2:
        out[3] = -out[3]
    return out


def jacobians(Q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """J at every sample: (N, 4, 5)."""
    return np.moveaxis(evaluate("jacobian", Q, p).reshape(4, 5, -1), -1, 0)


def _augmented(J: np.ndarray) -> np.ndarray:
    e2 = np.zeros((J.shape[0], 1, 5))
    e2[:, 0, 1] = 1.0
    return np.concatenate([J, e2], axis=1)


def joint_rates(Q: np.ndarray, Xdot: np.ndarray, Xddot: np.ndarray, d2dot: np.ndarray,
                d2ddot: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Qdot, Qddot), each (5, N), from eq. 19-20; Xdot, Xddot in the DGM's coordinates."""
    A = _augmented(jacobians(Q, p))
    rhs = np.concatenate([Xdot, d2dot[None]], axis=0).T[..., None]
    Qdot = np.linalg.solve(A, rhs)[..., 0].T
    dJ = np.moveaxis(evaluate("jacobian_derivative", Q, Qdot, p).reshape(4, 5, -1), -1, 0)
    bias = np.einsum("nij,jn->in", dJ, Qdot)
    rhs = np.concatenate([Xddot - bias, d2ddot[None]], axis=0).T[..., None]
    Qddot = np.linalg.solve(A, rhs)[..., 0].T
    return Qdot, Qddot


def pseudo_inverse_rates(Q: np.ndarray, Xdot: np.ndarray, Xddot: np.ndarray, p: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray]:
    """The report's eq. 27 read as Qdot = J+ Xdot, Qddot = J+ Xddot (no dJ/dt Qdot term).

    As printed, eq. 27 subtracts J(Q) Xdot, a 4x5 matrix times a 4-vector, which cannot be
    evaluated; the brief reads it as dropping the dJ/dt Qdot term, which is what this does.
    """
    Jp = np.linalg.pinv(jacobians(Q, p))
    return np.einsum("nij,jn->in", Jp, Xdot), np.einsum("nij,jn->in", Jp, Xddot)


def time_derivatives(y: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """First and second derivative of samples y (..., N) by second-order finite differences."""
    d1 = np.gradient(y, dt, axis=-1, edge_order=2)
    d2 = np.gradient(d1, dt, axis=-1, edge_order=2)
    return d1, d2
