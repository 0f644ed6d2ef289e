"""The report's pointwise method (eq. 26): gradient projection with the pseudo-inverse, sample by
sample, warm-started from the previous sample, on the branch chosen at the start.

The iteration runs in the generated C library (``headscan_pointwise_trajectory``): the baseline
the optimal-control method is measured against must not be slowed by Python. ``engine="casadi"``
drives the same step from a Python loop through a CasADi Function, as a reference and for the
benchmark's Python-driven figure.
"""

from __future__ import annotations

import math
import sys
import time
from functools import cache

import casadi as ca
import numpy as np

from ocp.base.progress import Progress
from ocp.base.scenario import Branch, Scenario
from ocp.methods.intuitive import intuitive_d2
from ocp.methods.problem import reach_constraints
from ocp.methods.solution import Solution, UnreachableError
from ocp.model import clib
from ocp.model.functions import evaluate, expression, symbols
from ocp.model.iik import arm_task
from ocp.model.poses import poses
from ocp.task.planner import Trajectory

CHUNK = 1000  # samples per call into C, so progress can be shown between calls


def start_pose(traj: Trajectory, scenario: Scenario, branch: Branch) -> np.ndarray:
    """Q at the first sample: IGM at the intuitive d2 if reachable there, else in the middle of
    the first interval of the stroke that reaches it (reachability alone: all the iteration
    knows)."""
    X0 = traj.X[:, 0]
    p = scenario.robot.params()
    d2 = float(intuitive_d2(X0))
    Q, c4 = poses(X0, np.array(d2), branch, p)
    if abs(c4) <= 1:
        return Q
    intervals = reach_constraints(scenario, branch).intervals(X0, traj.F[:, 0])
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


#: The least normal and the largest finite double (C's DBL_MIN, DBL_MAX).
DBL_MIN, DBL_MAX = sys.float_info.min, sys.float_info.max


def step_below(d: list[float], tol: float) -> bool:
    """|d| < tol for a step d of finite values, as headscan.c's step_below: d d < tol^2 (summed
    in order) where neither side under- or overflows, else the norm scaled by max |d_k|."""
    dq2, t2 = 0.0, tol * tol
    for v in d:
        dq2 += v * v
    if DBL_MIN <= dq2 <= DBL_MAX and DBL_MIN <= t2 <= DBL_MAX:
        return dq2 < t2
    m = max(map(abs, d))
    if tol == math.inf or m == 0.0:
        return True
    s = 0.0
    for v in d:
        s += (v / m) * (v / m)
    return m * math.sqrt(s) < tol


def _run_casadi(X, F, p, q0, K, k0, tol, max_iter, progress):
    """The C driver's loop in Python: (failed, Q, its, k) with k the sample where a step was not
    finite (None if none); rows from k on are NaN, as from _run_c."""
    step = casadi_step()
    n = X.shape[0]
    Q, its, failed = np.full((n, 5), np.nan), np.zeros(n, int), 0
    q = np.array(q0, float)
    for s in range(n):
        it, converged = 0, False
        while not converged and it < max_iter:
            qn = np.array(step(q, X[s], F[s], p, K, k0)).ravel()
            if not np.isfinite(qn).all():
                Q[s], its[s] = q, it + 1
                return failed, Q, its, s
            converged, q, it = step_below((qn - q).tolist(), tol), qn, it + 1
        if not converged:
            it, failed = max_iter + 1, failed + 1
        Q[s], its[s] = q, it
        if s % CHUNK == 0:
            progress.update(s)
    return failed, Q, its, None


def _run_c(X_phys, branch_i, F, p, q0, K, k0, tol, max_iter, progress):
    """headscan_pointwise_trajectory in chunks: (failed, Q, its, k) as _run_casadi."""
    n = X_phys.shape[0]
    Q, its = np.full((n, 5), np.nan), np.zeros(n, int)
    failed, q = 0, q0
    for a in range(0, n, CHUNK):
        b = min(a + CHUNK, n)
        rc, Qc, itc = clib.pointwise_trajectory(X_phys[a:b], branch_i, F[a:b], p, q, K, k0,
                                                tol, max_iter)
        if rc < 0:  # the step failed at sample a - rc - 1: its row holds the last iterate
            k = a - rc - 1
            Q[a:k + 1], its[a:k + 1] = Qc[:k + 1 - a], itc[:k + 1 - a]
            return failed, Q, its, k
        failed += rc
        Q[a:b], its[a:b], q = Qc, itc, Qc[-1]
        progress.update(b)
    return failed, Q, its, None


def failure_status(traj: Trajectory, k: int, q_start: np.ndarray, q_last: np.ndarray,
                   steps: int, branch: Branch, p: np.ndarray, K: float) -> str:
    """Why eq. 26 stopped at sample k after ``steps`` steps from q_start, its last finite iterate
    q_last: a task that is not finite, an iteration that diverged, or a singular J J^T."""
    where = traj.describe(k)
    if not (np.isfinite(traj.X[:, k]).all() and np.isfinite(traj.F[:, k]).all()):
        return f"task or contact force not finite at {where}"
    Xd = arm_task(traj.X[:, k], branch[0])
    with np.errstate(all="ignore"):
        e0 = float(np.linalg.norm(evaluate("dgm", q_start[:, None], p).ravel() - Xd))
        e1 = float(np.linalg.norm(evaluate("dgm", q_last[:, None], p).ravel() - Xd))
        d2 = float(q_last[1])
    # Away from the target by far more than where the sample started: the gain overshoots
    # (the task error is multiplied by 1 - K per step near the solution, stable for 0 < K < 2).
    if not np.isfinite(e1) or e1 > 10.0 * e0 + 1e-3:
        return (f"diverged: the eq. 26 iteration at {where} moved away from its target (task "
                f"error {e0:.3g} -> {e1:.3g}, d2 = {d2:.3g} m at step {steps}) with gain "
                f"K = {K:g}; it converges for 0 < K < 2")
    with np.errstate(all="ignore"):
        sv = np.linalg.svd(evaluate("jacobian", q_last[:, None], p).reshape(4, 5),
                           compute_uv=False)
    return (f"J J^T singular at {where} (smallest singular value of J {sv.min():.3g} at step "
            f"{steps}, task error {e1:.3g})")


def _failed(traj: Trajectory, branch: Branch, status: str, start: float,
            info: dict | None = None) -> Solution:
    return Solution("pointwise", branch, np.full((5, traj.samples), np.nan), status, False,
                    time.perf_counter() - start, info or {})


def solve(traj: Trajectory, scenario: Scenario, quiet: bool = True) -> Solution:
    """Eq. 26 at every sample on the scenario's pointwise.branch, in C."""
    return iterate(traj, scenario, quiet=quiet)


def iterate(traj: Trajectory, scenario: Scenario, branch: Branch | None = None,
            engine: str = "c", quiet: bool = True) -> Solution:
    """Eq. 26 at every sample; not ``ok`` if any sample misses the stopping rule. A failure of
    the method (a first sample no d2 reaches, a diverging iteration, a singular J J^T) is a
    Solution with ``ok`` False, its status naming time and penetration, and Q NaN from the
    failed sample on: never an exception."""
    st = scenario.pointwise
    branch = branch or st.branch
    p = scenario.robot.params()
    start = time.perf_counter()
    if engine not in ("c", "casadi"):
        raise ValueError(f"unknown engine {engine!r}")
    gains = {"K": st.K, "k0": st.k0, "tolerance": st.tolerance, "max_iter": st.max_iter}
    try:
        q0 = start_pose(traj, scenario, branch)
    except UnreachableError as exc:
        return _failed(traj, branch, f"unreachable: {exc}", start,
                       {"gains": gains, "engine": engine})
    X = arm_task(traj.X, branch[0]).T.copy()  # the C driver flips alpha itself; see below
    X_phys = traj.X.T.copy()
    F = traj.F.T.copy()
    n = traj.samples
    progress = Progress(f"pointwise ({engine})", n, quiet=quiet)
    if engine == "c":
        failed, Q, its, k = _run_c(X_phys, branch[0], F, p, q0, st.K, st.k0, st.tolerance,
                                   st.max_iter, progress)
    else:
        failed, Q, its, k = _run_casadi(X, F, p, q0, st.K, st.k0, st.tolerance, st.max_iter,
                                        progress)
    progress.update(n)
    wall = time.perf_counter() - start
    done = np.minimum(its, st.max_iter)  # a sample that did not converge is marked max_iter + 1
    info = {
        "iterations": {"total": int(done.sum()), "median": float(np.median(done)),
                       "max": int(done.max()), "not_converged_samples": int(failed)},
        "gains": gains,
        "engine": engine,
    }
    if k is not None:
        q_start = q0 if k == 0 else Q[k - 1]
        status = failure_status(traj, k, q_start, Q[k].copy(), int(its[k]), branch, p, st.K)
        if failed:
            status += f"; {failed} earlier samples reached max_iter = {st.max_iter}"
        Q[k:] = np.nan  # no answer from the failed sample on
        info["failed_sample"] = k
        return Solution("pointwise", branch, Q.T, status, False, wall,
                        {**info, "_iterations_per_sample": its})
    Q = Q.T
    drift = ~on_branch_of(Q, traj.X, branch)
    if failed:
        status = f"not converged: {failed} samples reached max_iter = {st.max_iter}"
    elif drift.any():
        status = f"left branch {list(branch)} at {traj.describe(int(np.flatnonzero(drift)[0]))}"
    else:
        status = "converged"
    return Solution("pointwise", branch, Q, status, status == "converged", wall,
                    {**info, "_iterations_per_sample": its})
