"""The report's pointwise method (eq. 26): gradient projection with the pseudo-inverse, sample by
sample, warm-started from the previous sample, on the branch chosen at the start.

The iteration runs in the generated C library (``headscan_pointwise_trajectory``): the baseline
the optimal-control method is measured against must not be slowed by Python. ``engine="casadi"``
drives the same step from a Python loop through a CasADi Function, as a reference and for the
benchmark's Python-driven figure.
"""

from __future__ import annotations

import time
from functools import cache

import casadi as ca
import numpy as np

from ocp.base.progress import Progress
from ocp.base.scenario import Branch, Scenario
from ocp.methods.intuitive import intuitive_d2
from ocp.methods.problem import sample_constraints
from ocp.methods.solution import Solution, UnreachableError
from ocp.model import clib
from ocp.model.functions import expression, symbols
from ocp.model.iik import arm_task
from ocp.model.poses import poses
from ocp.task.planner import Trajectory

CHUNK = 1000  # samples per call into C, so progress can be shown between calls


def start_pose(traj: Trajectory, scenario: Scenario, branch: Branch) -> np.ndarray:
    """Q at the first sample: IGM at the intuitive d2 if reachable there, else mid-interval."""
    X0 = traj.X[:, 0]
    p = scenario.robot.params()
    d2 = float(intuitive_d2(X0))
    Q, c4 = poses(X0, np.array(d2), branch, p)
    if abs(c4) <= 1:
        return Q
    intervals = sample_constraints(scenario, branch, reach_margin=0.0).intervals(X0, traj.F[:, 0])
    if not intervals:
        raise UnreachableError(f"{traj.describe(0)}: no d2 in the stroke reaches it on branch "
                          f"{list(branch)}")
    lo, hi = intervals[0]
    return poses(X0, np.array(0.5 * (lo + hi)), branch, p)[0]


def on_branch_of(Q: np.ndarray, X: np.ndarray, branch: Branch) -> np.ndarray:
    """True where Q is still on ``branch``: theta1 faces the tip (i) and sign(s4) (j) hold."""
    facing = np.cos(Q[0] - np.arctan2(X[0], -X[1]))
    i_ok = facing > 0 if branch[0] == 1 else facing < 0
    j_ok = np.sin(Q[3]) > 0 if branch[1] == 1 else np.sin(Q[3]) < 0
    return i_ok & j_ok


@cache
def casadi_step() -> ca.Function:
    """One step of eq. 26 as a CasADi Function (q, Xd, F, p, K, k0) -> q_next."""
    q, p = symbols("dgm")
    _, F, _ = symbols("criterion_gradient")
    Xd, K, k0 = ca.SX.sym("Xd", 4), ca.SX.sym("K"), ca.SX.sym("k0")
    J = expression("jacobian", q, p)
    X = expression("dgm", q, p)
    dw = -expression("criterion_gradient", q, F, p)
    A = J @ J.T
    v = k0 * dw
    dq = J.T @ ca.solve(A, K * (Xd - X) - J @ v) + v
    return ca.Function("pointwise_step", [q, Xd, F, p, K, k0], [q + dq])


def _run_casadi(X, F, p, q0, K, k0, tol, max_iter, progress):
    step = casadi_step()
    n = X.shape[0]
    Q, its, failed = np.zeros((n, 5)), np.zeros(n, int), 0
    q = np.array(q0, float)
    for s in range(n):
        it, dq = 0, np.inf
        while dq >= tol and it < max_iter:
            qn = np.array(step(q, X[s], F[s], p, K, k0)).ravel()
            dq, q, it = np.linalg.norm(qn - q), qn, it + 1
        if dq >= tol:
            it, failed = max_iter + 1, failed + 1
        Q[s], its[s] = q, it
        if s % CHUNK == 0:
            progress.update(s)
    return failed, Q, its


def solve(traj: Trajectory, scenario: Scenario, branch: Branch | None = None,
          engine: str = "c", quiet: bool = True) -> Solution:
    """Eq. 26 at every sample; not ``ok`` if any sample misses the stopping rule."""
    st = scenario.pointwise
    branch = branch or st.branch
    p = scenario.robot.params()
    start = time.perf_counter()
    q0 = start_pose(traj, scenario, branch)
    X = arm_task(traj.X, branch[0]).T.copy()  # the C driver flips alpha itself; see below
    X_phys = traj.X.T.copy()
    F = traj.F.T.copy()
    n = traj.samples
    progress = Progress(f"pointwise ({engine})", n, quiet=quiet)
    if engine == "c":
        Q, its = np.zeros((n, 5)), np.zeros(n, int)
        failed, q = 0, q0
        for a in range(0, n, CHUNK):
            b = min(a + CHUNK, n)
            rc, Qc, itc = clib.pointwise_trajectory(X_phys[a:b], branch[0], F[a:b], p, q, st.K,
                                                    st.k0, st.tolerance, st.max_iter)
            if rc < 0:
                k = a - rc - 1
                raise UnreachableError(f"{traj.describe(k)}: J J^T singular in the pointwise step")
            failed += rc
            Q[a:b], its[a:b], q = Qc, itc, Qc[-1]
            progress.update(b)
    elif engine == "casadi":
        failed, Q, its = _run_casadi(X, F, p, q0, st.K, st.k0, st.tolerance, st.max_iter,
                                     progress)
        progress.update(n)
    else:
        raise ValueError(f"unknown engine {engine!r}")
    wall = time.perf_counter() - start
    Q = Q.T
    drift = ~on_branch_of(Q, traj.X, branch)
    info = {
        "iterations": {"total": int(its.sum()), "median": float(np.median(its)),
                       "max": int(its.max()), "not_converged_samples": int(failed)},
        "gains": {"K": st.K, "k0": st.k0, "tolerance": st.tolerance, "max_iter": st.max_iter},
        "engine": engine,
    }
    if failed:
        status = f"not converged: {failed} samples reached max_iter = {st.max_iter}"
    elif drift.any():
        status = f"left branch {list(branch)} at {traj.describe(int(np.flatnonzero(drift)[0]))}"
    else:
        status = "converged"
    return Solution("pointwise", branch, Q, status, status == "converged", wall,
                    {**info, "_iterations_per_sample": its})
