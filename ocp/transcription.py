"""Transcription of the d2 problem into an NLP on the sample grid.

One decision d2_k per sample. The criterion at sample k depends on d2_k alone, so its gradient
is elementwise and its Hessian diagonal: those come from the per-sample functions CasADi
generated as C at derive time (symbolic/generated/headscan_ocp.c, loaded with ca.external and
mapped over the horizon), and the NLP's derivatives are assembled here by hand rather than by
AD of the mapped graph, which measured 10x slower (see README, "OCP formulation").

Reachability (|c4| <= 1 - margin) and the joint ranges of joints 3-5 also depend on d2_k alone:
per sample they are the valid d2 interval around the initial guess, computed exactly (bisection
to 1e-9 m) in C, and enter the NLP as simple bounds. The rate limits are the banded linear rows
D1 d2 / dt (forward differences) and D2 d2 / dt^2 (second differences), the same differences
``ocp.solution`` measures afterwards.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache

import casadi as ca
import numpy as np

from symbolic import clib
from symbolic.codegen import OCP_STAGE

from .poses import branch_signs
from .problem import D2Problem

#: Relative tightening of the rate limits in the NLP, so IPOPT's constraint tolerance cannot
#: take a solution past the limit that the sample check then enforces.
RATE_TIGHTENING = 1e-6
INTERVAL_STEP = 0.02  # [m] march step of the valid-interval search (then bisected to 1e-9 m)
#: Interval bounds are moved this far inside [m]: IPOPT relaxes bounds by about 1e-8.
BOUND_INSET = 1e-7


@cache
def stage(kind: str) -> ca.Function:
    """Compiled per-sample function: 'c' -> c, 'c_dc' -> (c, dc), 'ddc' -> ddc."""
    return ca.external(f"{OCP_STAGE}_{kind}", str(clib.ocp_stage_library()))


def difference_matrix(n: int, order: int) -> ca.DM:
    """Sparse (n - order) x n matrix of forward (1) or second (2) differences."""
    coeffs = {1: (-1.0, 1.0), 2: (1.0, -2.0, 1.0)}[order]
    m = n - order
    rows = np.repeat(np.arange(m), len(coeffs))
    cols = (np.arange(m)[:, None] + np.arange(len(coeffs))[None, :]).ravel()
    vals = np.tile(coeffs, m)
    return ca.DM(ca.Sparsity.triplet(m, n, rows.tolist(), cols.tolist()), vals.tolist())


def trapezoid_weights(t: np.ndarray) -> np.ndarray:
    """w with sum(w f) = np.trapezoid(f, t)."""
    w = np.zeros_like(t)
    d = np.diff(t)
    w[:-1] += d / 2
    w[1:] += d / 2
    return w


def joint_range_vector(prob: D2Problem) -> np.ndarray:
    """[lo3, hi3, lo4, hi4, lo5, hi5] with +-inf where no range is given."""
    ranges = prob.limits.joint_ranges()
    return np.array([v for j in (3, 4, 5) for v in ranges.get(j, (-np.inf, np.inf))])


class InfeasibleError(RuntimeError):
    """No valid d2 at some sample on the branch, before any solver runs."""


def valid_bounds(prob: D2Problem, d2_guess: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-sample valid d2 interval around the guess (which must be valid at every sample)."""
    lo, hi, ok = clib.valid_intervals(
        prob.traj.X.T, d2_guess, prob.branch, prob.params, joint_range_vector(prob),
        1.0 - prob.reach_margin, prob.limits.d2, INTERVAL_STEP)
    if not ok.all():
        k = int(np.flatnonzero(~ok)[0])
        raise InfeasibleError(f"the initial guess d2 = {d2_guess[k]:.4f} m is not valid at "
                              f"{prob.traj.describe(k)} on branch {list(prob.branch)}")
    mid = 0.5 * (lo + hi)
    return np.minimum(lo + BOUND_INSET, mid), np.maximum(hi - BOUND_INSET, mid)


@dataclass(frozen=True)
class NLP:
    """An NLP ready for nlpsol, with hand-assembled derivative functions for IPOPT."""

    x: ca.MX
    p: ca.MX
    f: ca.MX
    g: ca.MX
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    p_value: np.ndarray
    groups: tuple[tuple[str, int, int], ...]  # (name, first row, end row) of g
    derivatives: dict[str, ca.Function] = field(default_factory=dict)


def transcribe(prob: D2Problem, d2_guess: np.ndarray) -> NLP:
    """Per-sample transcription around a valid initial guess (see module docstring)."""
    traj, lim = prob.traj, prob.limits
    n, dt = traj.samples, traj.dt
    si, sj = branch_signs(prob.branch)
    x = ca.MX.sym("d2", n)
    P = ca.MX.sym("XF", 7 * n)  # per sample X (4) then F (3), column-major
    Pm = ca.reshape(P, 7, n)
    args = (x.T, Pm[:4, :], Pm[4:, :], ca.DM(prob.params), si, sj)
    w = ca.DM(trapezoid_weights(traj.t))
    D1, D2 = difference_matrix(n, 1), difference_matrix(n, 2)
    rho = prob.smoothness
    # Smoothness rho * sum(acc^2) dt with acc = D2 d2 / dt^2: quadratic, Hessian S.
    S = ca.sparsify(ca.DM(ca.mtimes(D2.T, D2)) * (2 * rho / dt**3))
    smooth = rho * dt * ca.sumsqr(D2 @ x / dt**2)

    f = ca.dot(w, stage("c").map(n, "serial")(*args).T) + smooth
    c, dc = stage("c_dc").map(n, "serial")(*args)
    grad_f = ca.Function("nlp_grad_f", [x, P], [ca.dot(w, c.T) + smooth, w * dc.T + S @ x],
                         ["x", "p"], ["f", "grad_f_x"])
    J = ca.sparsify(ca.vertcat(D1 / dt, D2 / dt**2))
    g = J @ x
    jac_g = ca.Function("nlp_jac_g", [x, P], [g, J], ["x", "p"], ["g", "jac_g_x"])
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.shape[0])
    ddc = stage("ddc").map(n, "serial")(*args)
    # The constraints are linear: the Lagrangian's Hessian is the objective's.
    H = ca.triu(lam_f * (ca.diag(w * ddc.T) + S))
    hess = ca.Function("nlp_hess_l", [x, P, lam_f, lam_g], [H],
                       ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])

    v = lim.d2_speed * (1 - RATE_TIGHTENING)
    a = lim.d2_accel * (1 - RATE_TIGHTENING)
    lbg = np.concatenate([np.full(n - 1, -v), np.full(n - 2, -a)])
    ubg = -lbg
    lbx, ubx = valid_bounds(prob, d2_guess)
    groups = (("d2_speed", 0, n - 1), ("d2_accel", n - 1, 2 * n - 3))
    p_value = np.vstack([traj.X, traj.F]).ravel(order="F")
    return NLP(x, P, f, g, lbx, ubx, lbg, ubg, p_value, groups,
               {"grad_f": grad_f, "jac_g": jac_g, "hess_lag": hess})

