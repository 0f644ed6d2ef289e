"""Transcription of the peak objective: minimise the largest |tau_i(t)| / tau_i_max, as an epigraph.

    minimise over c, s:   s + rho ∫ d2ddot² dt
    subject to            -s <= tau_i(d2_k) / r_i <= s     every sample k, joints i = 3, 4, 5
                          the rate groups on the B-spline coefficients c (as in spline.py)
                          lo_k <= d2_k <= hi_k             the valid interval of every sample

with d2 = B c, the cubic B-spline of spline.py, and r_i the ratings (1 N m where absent). The
torques and their first two d2 derivatives at every sample come from one mapped CasADi function
of the generated model; the Lagrangian's Hessian is assembled by hand as
B^T diag(sum_i (l+ - l-)_ik tau_i''/r_i) B + 2 rho G, banded like the integral objective's.
"""

from __future__ import annotations

from functools import cache
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from ocp.methods.optimal.nlp import NLP, NumpyCallback, rate_rows, row_groups
from ocp.methods.optimal.spline import (
    INTERVAL_GROUP,
    SplineEvaluator,
    knot_stride,
    quasi_interpolant,
)
from ocp.methods.problem import Intervals, Problem
from ocp.model.functions import expression, symbols
from ocp.model.poses import branch_signs

PEAK_GROUP = "peak torque epigraph"


@cache
def torque_stage() -> ca.Function:
    """(d2, X, F, p, si, sj) -> tau (3), d tau / d d2 (3), d2 tau / d d2^2 (3) at IGM(d2)."""
    X, d2, si, sj, p = symbols("igm")
    _, F, _ = symbols("static_torques")
    q = expression("igm", X, d2, si, sj, p)[:5]
    tau = expression("static_torques", q, F, p)
    dtau = ca.jacobian(tau, d2)
    ddtau = ca.jacobian(dtau, d2)
    return ca.Function("torque_stage", [d2, X, F, p, si, sj], [tau, dtau, ddtau])


class PeakSpline:
    """The statement with a "peak" term, on the cubic B-spline (see the module docstring)."""

    name = "spline (peak)"
    options: ClassVar[dict[str, Any]] = {"ipopt.mu_strategy": "adaptive", "ipopt.mu_init": 1e-3}

    def __init__(self, prob: Problem, d2_guess: np.ndarray, intervals: Intervals,
                 knot_spacing: float = 0.1):
        self.prob = prob
        self.stride = knot_stride(prob.traj.dt, knot_spacing)
        self.ev = SplineEvaluator(prob, self.stride)
        self.ratings = prob.ratings()
        self.stage = torque_stage().map(prob.traj.samples, "serial")
        self._memo: tuple[bytes, tuple[np.ndarray, ...]] | None = None
        c0 = quasi_interpolant(d2_guess, self.stride, self.ev.m)
        # A strictly feasible epigraph start: s just above the guess's peak.
        self.x0_ = np.r_[c0, 1.01 * float(np.abs(self.torques(c0)[0]).max())]
        self.nlp = self.transcribe(*intervals.every())

    def torques(self, c: np.ndarray) -> tuple[np.ndarray, ...]:
        """tau / r, its first and second d2 derivatives (3, N) at d2 = B c (last call cached)."""
        key = c.tobytes()
        if self._memo is None or self._memo[0] != key:
            traj, si_sj = self.prob.traj, branch_signs(self.prob.branch)
            out = self.stage(self.ev.d2(c)[None, :], traj.X, traj.F, self.prob.params, *si_sj)
            r = self.ratings[:, None]
            self._memo = (key, tuple(np.array(o) / r for o in out))
        return self._memo[1]

    def transcribe(self, lo: np.ndarray, hi: np.ndarray) -> NLP:
        """The epigraph NLP in x = [c, s]."""
        ev, prob = self.ev, self.prob
        n, m = prob.traj.samples, ev.m
        nx = m + 1
        mats, ubs, sizes = rate_rows(prob, m, ev.h)
        rate = ca.sparsify(ca.vertcat(*mats))
        # Constant rows (rates, intervals) and the peak rows' pattern, as triplets.
        rr, rc = (np.array(v, np.int64) for v in rate.sparsity().get_triplet())
        rv = np.array(rate.nonzeros(), float)
        n_rate = rate.shape[0]
        span, bw = ev.span, ev.bw
        cols_b = (span[:, None] + np.arange(4)[None, :])          # (n, 4)
        r_int = n_rate + np.repeat(np.arange(n), 4)
        base = n_rate + n
        # Peak rows: tau_i/r_i - s <= 0 (rows base + 2(3k+i)) and tau_i/r_i + s >= 0 (+1).
        k_i = np.arange(3 * n)
        pk_rows = base + np.repeat(2 * k_i, 4), base + np.repeat(2 * k_i + 1, 4)
        pk_cols = np.repeat(cols_b, 3, axis=0).ravel()     # sample-major: row 3k + i
        rows = np.concatenate([rr, r_int, pk_rows[0], pk_rows[1], base + 2 * k_i,
                               base + 2 * k_i + 1])
        cols = np.concatenate([rc, cols_b.ravel(), pk_cols, pk_cols, np.full(3 * n, m),
                               np.full(3 * n, m)])
        nrow = base + 6 * n
        key = cols * nrow + rows
        order = np.argsort(key, kind="stable")
        sk = key[order]
        colind = np.searchsorted(sk // nrow, np.arange(nx + 1))
        sp_jac = ca.Sparsity(nrow, nx, colind.tolist(), (sk % nrow).tolist())
        const = np.concatenate([rv, bw.T.ravel()])

        def jac_values(x: np.ndarray) -> np.ndarray:
            _, dt_, _ = self.torques(x[:m])
            w = (dt_.T[:, :, None] * bw.T[:, None, :]).reshape(-1)   # (n, 3, 4) sample-major
            vals = np.concatenate([const, w, w, np.full(3 * n, -1.0), np.full(3 * n, 1.0)])
            return vals[order]

        def g_values(x: np.ndarray) -> np.ndarray:
            c, s = x[:m], x[m]
            t, _, _ = self.torques(c)
            tk = t.T.reshape(-1)                                    # sample-major
            peak = np.empty(6 * n)
            peak[0::2], peak[1::2] = tk - s, tk + s
            rate_g = np.array(rate @ ca.DM(c)).ravel() if n_rate else np.zeros(0)
            return np.concatenate([rate_g, ev.d2(c), peak])

        hmap = ev.hmap
        S = hmap.S
        sp_h = ca.Sparsity(nx, nx, [*S.colind(), S.nnz()], S.row())
        weight = prob.weight("peak")

        def hess_values(x: np.ndarray, lam_f: float, lam: np.ndarray) -> np.ndarray:
            _, _, ddt = self.torques(x[:m])
            lp = lam[base:].reshape(n, 3, 2).sum(axis=2)              # l(-s row) + l(+s row)
            v = np.sum(lp * ddt.T, axis=1)
            return hmap.nonzeros(v) - hmap.g2 + lam_f * hmap.g2

        dense = ca.Sparsity.dense
        x = ca.MX.sym("cs", nx)
        p = ca.MX.sym("p", 0)
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", nrow)

        def f_grad(xv: np.ndarray) -> list:
            c = xv[:m]
            sv, sg = ev._smooth(c)
            return [weight * xv[m] + sv, np.r_[sg, weight]]

        jac_f = lambda name: NumpyCallback(  # noqa: E731
            name, [dense(nx, 1), dense(1, 1)], [dense(1, nx)], lambda xv, _f: [f_grad(xv)[1]])
        obj = NumpyCallback("peak_f", [dense(nx, 1)], [dense(1, 1)],
                            lambda xv: [f_grad(xv)[0]], jac_f)
        grad = NumpyCallback("peak_grad", [dense(nx, 1)], [dense(1, 1), dense(nx, 1)], f_grad)
        jac_gfun = lambda name: NumpyCallback(  # noqa: E731
            name, [dense(nx, 1), dense(nrow, 1)], [sp_jac],
            lambda xv, _g: [ca.DM(sp_jac, jac_values(xv))])
        # The multipliers' gradient CasADi builds needs g's Jacobian: given, not derived.
        gfun = NumpyCallback("peak_g", [dense(nx, 1)], [dense(nrow, 1)],
                             lambda xv: [g_values(xv)], jac_gfun)
        jac = NumpyCallback("peak_jac", [dense(nx, 1)], [dense(nrow, 1), sp_jac],
                            lambda xv: [g_values(xv), ca.DM(sp_jac, jac_values(xv))])
        hess = NumpyCallback("peak_hess", [dense(nx, 1), dense(1, 1), dense(nrow, 1)], [sp_h],
                             lambda xv, lf, lg: [ca.DM(sp_h, hess_values(xv, float(lf[0]), lg))])
        f_val, f_g = grad(x)
        g_sym = gfun(x)
        gv, jv = jac(x)
        derivatives = {
            "grad_f": ca.Function("nlp_grad_f", [x, p], [f_val, f_g], ["x", "p"],
                                  ["f", "grad_f_x"]),
            "jac_g": ca.Function("nlp_jac_g", [x, p], [gv, jv], ["x", "p"], ["g", "jac_g_x"]),
            "hess_lag": ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [hess(x, lam_f, lam_g)],
                                    ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"]),
        }
        ub_rate = np.concatenate(ubs) if ubs else np.zeros(0)
        lbg = np.concatenate([-ub_rate, lo, np.tile([-np.inf, 0.0], 3 * n)])
        ubg = np.concatenate([ub_rate, hi, np.tile([0.0, np.inf], 3 * n)])
        lbx = np.r_[np.full(m, prob.stroke[0]), 0.0]
        ubx = np.r_[np.full(m, prob.stroke[1]), np.inf]
        groups = row_groups([*sizes, (INTERVAL_GROUP, n), (PEAK_GROUP, 6 * n)])
        return NLP(x, p, obj(x), g_sym, lbx, ubx, lbg, ubg, np.zeros(0), groups, derivatives,
                   keep=(obj, grad, gfun, jac, hess))

    def banded(self) -> None:
        """No banded form: solved by IPOPT."""
        return None

    def x0(self) -> np.ndarray:
        return self.x0_

    def samples(self, x: np.ndarray) -> np.ndarray:
        return self.ev.d2(x[: self.ev.m])

    def sample_of(self, group: str, row: int) -> int:
        if group == INTERVAL_GROUP:
            return row
        if group == PEAK_GROUP:
            return row // 6
        return min(row * self.stride, self.prob.traj.samples - 1)

    def refine(self, d2: np.ndarray) -> bool:
        return False

    def info(self) -> dict[str, object]:
        return {"knot_stride_samples": self.stride, "variables": int(self.nlp.lbx.size),
                "constraints": int(self.nlp.lbg.size)}
