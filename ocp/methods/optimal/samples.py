"""Transcription with one decision d2_k per sample: exact, kept as the reference.

The criterion at sample k depends on d2_k alone, so its gradient is elementwise and its Hessian
diagonal; both come from the per-sample functions CasADi generated as C at derive time
(symbolic/generated/headscan_ocp.c, loaded with ca.external and mapped over the horizon). The
per-sample groups enter as the valid d2 interval of each sample (simple bounds); the rate
groups are banded linear rows of differences / dt^order, the same differences the check takes.
"""

from __future__ import annotations

from functools import cache
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from ocp.methods.optimal.nlp import NLP, difference_matrix, rate_rows, row_groups, trapezoid_weights
from ocp.methods.problem import Intervals, Problem
from ocp.model import clib
from ocp.model.poses import branch_signs
from symbolic.generated import OCP_STAGE


@cache
def stage(kind: str) -> ca.Function:
    """Compiled per-sample function: 'c' -> c, 'c_dc' -> (c, dc), 'ddc' -> ddc."""
    return ca.external(f"{OCP_STAGE}_{kind}", str(clib.ocp_stage_library()))


class Samples:
    """The statement on the sample grid; x is d2 itself."""

    name = "samples"
    #: Measured: with one d2 per sample the KKT solves dominate and monotone is faster.
    options: ClassVar[dict[str, Any]] = {"ipopt.mu_strategy": "monotone"}

    def __init__(self, prob: Problem, d2_guess: np.ndarray, intervals: Intervals,
                 knot_spacing: float = 0.0):
        self.guess = d2_guess
        self.nlp = transcribe(prob, *intervals.every())

    def banded(self) -> None:
        """No banded form: solved by IPOPT."""
        return None

    def x0(self) -> np.ndarray:
        return self.guess

    def samples(self, x: np.ndarray) -> np.ndarray:
        return x

    def sample_of(self, group: str, row: int) -> int:
        return row

    def refine(self, d2: np.ndarray) -> bool:
        return False

    def info(self) -> dict[str, object]:
        return {"variables": int(self.nlp.lbx.size), "constraints": int(self.nlp.lbg.size)}


def transcribe(prob: Problem, lo: np.ndarray, hi: np.ndarray) -> NLP:
    """The NLP with one d2 per sample, its interval bounds lo..hi (see the module docstring)."""
    traj = prob.traj
    n, dt = traj.samples, traj.dt
    si, sj = branch_signs(prob.branch)
    x = ca.MX.sym("d2", n)
    P = ca.MX.sym("XF", 7 * n)  # per sample X (4) then F (3), column-major
    Pm = ca.reshape(P, 7, n)
    args = (x.T, Pm[:4, :], Pm[4:, :], ca.DM(prob.params), si, sj)
    w = ca.DM(trapezoid_weights(traj.t) * prob.weight("criterion"))
    rho = prob.weight("smoothness")
    D2 = difference_matrix(n, 2)
    # Smoothness rho * sum(acc^2) dt with acc = D2 d2 / dt^2: quadratic, Hessian S.
    S = ca.sparsify(ca.DM(ca.mtimes(D2.T, D2)) * (2 * rho / dt**3))
    smooth = rho * dt * ca.sumsqr(D2 @ x / dt**2)

    f = ca.dot(w, stage("c").map(n, "serial")(*args).T) + smooth
    c, dc = stage("c_dc").map(n, "serial")(*args)
    grad_f = ca.Function("nlp_grad_f", [x, P], [ca.dot(w, c.T) + smooth, w * dc.T + S @ x],
                         ["x", "p"], ["f", "grad_f_x"])
    mats, bounds, sizes = rate_rows(prob, n, dt)
    J = ca.sparsify(ca.vertcat(*mats))
    g = J @ x
    jac_g = ca.Function("nlp_jac_g", [x, P], [g, J], ["x", "p"], ["g", "jac_g_x"])
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.shape[0])
    ddc = stage("ddc").map(n, "serial")(*args)
    # The constraints are linear: the Lagrangian's Hessian is the objective's.
    H = ca.triu(lam_f * (ca.diag(w * ddc.T) + S))
    hess = ca.Function("nlp_hess_l", [x, P, lam_f, lam_g], [H],
                       ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
    ub = np.concatenate(bounds)
    p_value = np.vstack([traj.X, traj.F]).ravel(order="F")
    return NLP(x, P, f, g, lo, hi, -ub, ub, p_value, row_groups(sizes),
               {"grad_f": grad_f, "jac_g": jac_g, "hess_lag": hess})
