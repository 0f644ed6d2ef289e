"""Poses over the redundant d2 (the IGM on a branch) and the static torques at them.

Everything is vectorised with the generated NumPy path: X has shape (4, ...) and d2 broadcasts
against the trailing axes, so a whole trajectory times a d2 grid is one evaluation. One d2 per
sample of a trajectory (X (4, N), d2 (N,)), as after every solve, takes the same generated
expressions in C instead (ocp.model.cgrid.poses and torques, on the batch threads: 1.2-1.5 ms
in NumPy at 9372 samples each), the same values where NumPy's sin and cos are libm's (here:
tests/methods/test_grid.py).
"""

from __future__ import annotations

import numpy as np

from ocp.base.scenario import Branch, Head
from ocp.model import cgrid
from ocp.model.functions import evaluate


def branch_signs(branch: Branch) -> tuple[float, float]:
    """(si, sj) of the generated IGM: +1 for index 1, -1 for index 2 (eq. 7-8)."""
    i, j = branch
    return (1.0 if i == 1 else -1.0, 1.0 if j == 1 else -1.0)


def poses(X: np.ndarray, d2: np.ndarray, branch: Branch, p: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray]:
    """Q (5, ...) and c4 (...) of the IGM at X (4, ...) and d2 (...) on one branch."""
    si, sj = branch_signs(branch)
    d2 = np.asarray(d2, float)
    if np.ndim(X) == 2 and d2.shape == (np.shape(X)[1],):
        return cgrid.poses(X, d2, (si, sj), p)
    out = evaluate("igm", X, d2[None], np.array([si]), np.array([sj]), p)
    return out[:5], out[5]


def criterion(Q: np.ndarray, F: np.ndarray, p: np.ndarray) -> np.ndarray:
    """tau3^2 + tau4^2 + tau5^2 (eq. 24) [N^2 m^2] at poses Q (5, ...) and forces F (3, ...)."""
    return evaluate("criterion", Q, F, p)[0]


def torques(Q: np.ndarray, F: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Static holding torques tau3..tau5 (3, ...) [N m] (eq. 23)."""
    if np.ndim(Q) == 2 and np.shape(Q)[0] == 5 and np.shape(F) == (3, np.shape(Q)[1]):
        return cgrid.torques(Q, F, p)
    return evaluate("static_torques", Q, F, p)


def clearances(Q: np.ndarray, p: np.ndarray, head: Head) -> np.ndarray:
    """Signed distance (3, ...) [m] of the joint centres 3, 4, 5 (O2, O3, O4) from the head's
    inner surface, positive inside (symbolic/clearance.py)."""
    return evaluate("clearances", Q, p, np.array([head.a, head.b, head.d]))
