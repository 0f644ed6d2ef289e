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

from ocp.methods.optimal.problem import D2Problem
from ocp.model import clib
from ocp.model.poses import branch_signs
from symbolic.generated import OCP_STAGE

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
    return sparse(rows, cols, vals, m, n)


def sparse(rows: np.ndarray, cols: np.ndarray, vals: np.ndarray, nrow: int, ncol: int
           ) -> ca.DM:
    """A CasADi DM from triplets (duplicates summed), built in NumPy: CasADi wants the nonzeros
    in column-major order, and Python lists of millions of entries are slow to hand over."""
    rows, cols = np.asarray(rows, np.int64).ravel(), np.asarray(cols, np.int64).ravel()
    vals = np.asarray(vals, float).ravel()
    key = cols * nrow + rows
    uniq, inv = np.unique(key, return_inverse=True)
    summed = np.bincount(inv, weights=vals, minlength=uniq.size)
    ucol, urow = uniq // nrow, uniq % nrow
    colind = np.searchsorted(ucol, np.arange(ncol + 1))
    sp = ca.Sparsity(nrow, ncol, colind.tolist(), urow.tolist())
    return ca.DM(sp, summed)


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
    keep: tuple = ()  # Python callbacks the solver calls; they must outlive it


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



# --- B-spline transcription ---------------------------------------------------------------
#
# d2(t) = sum_j c_j B_j(t), uniform cubic B-splines with a knot every `stride` samples, so the
# NLP's size is set by the duration and the knot spacing, not by dt. Rates are bounded
# everywhere by their B-spline coefficients (convex hull): |c_{j+1} - c_j| / h for the speed and
# |c_j - 2 c_{j+1} + c_{j+2}| / h^2 for the acceleration (exact at the knots, where the
# piecewise-linear d2ddot peaks). The differences the toolkit measures on the samples are
# averages of these derivatives, so they hold too. The stroke bounds the coefficients (convex
# hull again). The per-sample valid intervals enter as rows lo_k <= (B c)_k <= hi_k for the
# samples in ``rows`` only; the solver checks every sample afterwards and adds those that need it.


def spline_weights(n: int, stride: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Per sample: first coefficient index (span), the 4 basis values (4, n), and M."""
    u = np.arange(n) / stride
    spans = max(int(np.ceil(u[-1])), 1)
    span = np.minimum(np.floor(u).astype(int), spans - 1)
    x = u - span
    w = np.stack([(1 - x) ** 3, 3 * x**3 - 6 * x**2 + 4, -3 * x**3 + 3 * x**2 + 3 * x + 1,
                  x**3]) / 6.0
    return span, w, spans + 3


def spline_basis(t: np.ndarray, stride: int) -> ca.DM:
    """Sparse B (N x M) with d2(t_k) = (B c)_k, uniform cubic B-splines every stride samples."""
    span, w, m = spline_weights(t.size, stride)
    rows = np.repeat(np.arange(t.size), 4)
    cols = (span[:, None] + np.arange(4)[None, :]).ravel()
    return sparse(rows, cols, w.T.ravel(), t.size, m)


@dataclass(frozen=True)
class HessianMap:
    """triu(B^T diag(v) B + 2 G) as a constant linear map of v: sample k adds
    vals[:, k] * v[k] to the nonzeros pos[:, k] of the band pattern S."""

    S: ca.Sparsity
    pos: np.ndarray   # (10, N) nonzero positions in S
    vals: np.ndarray  # (10, N) products of two basis values
    g2: np.ndarray    # nonzeros of triu(2 G) in S's order

    def nonzeros(self, v: np.ndarray) -> np.ndarray:
        """Nonzeros of triu(B^T diag(v) B + 2 G) in S's order."""
        return np.bincount(self.pos.ravel(), weights=(self.vals * v[None, :]).ravel(),
                           minlength=self.S.nnz()) + self.g2


def hessian_map(spans: np.ndarray, weights: np.ndarray, m: int, G: ca.DM) -> HessianMap:
    """The Hessian of sum_k v_k (B c)_k^2 / 2 + c^T G c as a constant linear map of v.

    Sample k's basis values weights[:, k] multiply c[spans[k] : spans[k] + 4]; the pattern S is
    the upper band (width 3) of the m x m Hessian, and G lies inside it.
    """
    cols = np.arange(m)
    first = np.maximum(cols - 3, 0)
    colind = np.r_[0, np.cumsum(cols - first + 1)]
    rows_sp = np.concatenate([np.arange(f, j + 1) for f, j in zip(first, cols, strict=True)])
    S = ca.Sparsity(m, m, colind.tolist(), rows_sp.tolist())
    a, b = np.triu_indices(4)                 # the 10 basis pairs of one sample, a <= b
    r = spans[None, :] + a[:, None]           # Hessian row (smaller index)
    c = spans[None, :] + b[:, None]           # Hessian column
    pos = colind[c] + (r - first[c])          # position of (r, c) in S's nonzeros
    vals = weights[a] * weights[b]            # (10, N)
    g2 = np.array(ca.DM(ca.project(ca.triu(2 * G), S)).nonzeros())
    return HessianMap(S, pos, vals, g2)


def spline_acceleration_gram(m: int, h: float) -> ca.DM:
    """G with c^T G c = integral of d2ddot^2 (d2ddot linear between its m - 2 knot values)."""
    k = m - 2
    diag = np.full(k, 2 * h / 3)
    diag[[0, -1]] = h / 3
    i = np.arange(k - 1)
    rows = np.r_[np.arange(k), i, i + 1]
    cols = np.r_[np.arange(k), i + 1, i]
    vals = np.r_[diag, np.full(2 * (k - 1), h / 6)]
    T = sparse(rows, cols, vals, k, k)
    A = difference_matrix(m, 2) / h**2
    return ca.sparsify(ca.mtimes([A.T, T, A]))


def quasi_interpolant(d2: np.ndarray, stride: int, m: int) -> np.ndarray:
    """Coefficients c_j = d2 at the centre of B_j (sample (j - 1) stride): an O(N) fit."""
    centre = np.clip((np.arange(m) - 1) * stride, 0, d2.size - 1)
    return np.interp(centre, np.arange(d2.size), d2)


def knot_stride(dt: float, spacing: float) -> int:
    """Samples between knots: spacing / dt rounded, at least 1."""
    return max(1, round(spacing / dt))


class NumpyCallback(ca.Callback):
    """A CasADi Function evaluated by a Python function of NumPy arrays (and an optional
    Jacobian Function), so an MX graph can call the C batch evaluator directly."""

    def __init__(self, name: str, sp_in: list[ca.Sparsity], sp_out: list[ca.Sparsity],
                 fn, jacobian=None):
        ca.Callback.__init__(self)
        self._sp_in, self._sp_out, self._fn, self._jacobian = sp_in, sp_out, fn, jacobian
        self._keep: list = []
        self.construct(name, {"enable_fd": False})

    def get_n_in(self) -> int:
        return len(self._sp_in)

    def get_n_out(self) -> int:
        return len(self._sp_out)

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return self._sp_in[i]

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return self._sp_out[i]

    def eval(self, arg):
        return self._fn(*[np.array(a.nonzeros()) for a in arg])

    def has_jacobian(self) -> bool:
        return self._jacobian is not None

    def get_jacobian(self, name, inames, onames, opts):
        jac = self._jacobian(name)
        self._keep.append(jac)
        return jac


class SplineEvaluator:
    """Objective, gradient and Hessian of the spline NLP in NumPy around the C batch (module
    comment above): d2 = B c through the 4 basis values per sample, B^T v by bincount."""

    def __init__(self, prob: D2Problem, stride: int):
        traj = prob.traj
        self.n, self.h = traj.samples, stride * traj.dt
        self.span, self.bw, self.m = spline_weights(self.n, stride)
        self.X = np.ascontiguousarray(traj.X.T)
        self.F = np.ascontiguousarray(traj.F.T)
        self.p = np.ascontiguousarray(prob.params, float)
        self.si, self.sj = branch_signs(prob.branch)
        self.w = trapezoid_weights(traj.t)
        self.rho = prob.smoothness
        k = self.m - 2
        self.tdiag = np.full(k, 2 * self.h / 3)
        self.tdiag[[0, -1]] = self.h / 3
        G = spline_acceleration_gram(self.m, self.h) * self.rho
        self.hmap = hessian_map(self.span, self.bw, self.m, G)
        self.S = self.hmap.S

    def d2(self, c: np.ndarray) -> np.ndarray:
        return sum(self.bw[a] * c[self.span + a] for a in range(4))

    def _bt(self, v: np.ndarray) -> np.ndarray:
        out = np.zeros(self.m)
        for a in range(4):
            out += np.bincount(self.span + a, weights=self.bw[a] * v, minlength=self.m)
        return out

    def _smooth(self, c: np.ndarray) -> tuple[float, np.ndarray]:
        acc = (c[:-2] - 2 * c[1:-1] + c[2:]) / self.h**2
        Ta = self.tdiag * acc
        Ta[:-1] += self.h / 6 * acc[1:]
        Ta[1:] += self.h / 6 * acc[:-1]
        grad = np.zeros(self.m)
        g = 2 * self.rho * Ta / self.h**2
        grad[:-2] += g
        grad[1:-1] -= 2 * g
        grad[2:] += g
        return float(self.rho * acc @ Ta), grad

    def f(self, c: np.ndarray) -> float:
        cc, _ = clib.stage_batch(0, self.d2(c), self.X, self.F, self.p, self.si, self.sj)
        return float(self.w @ cc) + self._smooth(c)[0]

    def f_grad(self, c: np.ndarray) -> tuple[float, np.ndarray]:
        cc, dc = clib.stage_batch(0, self.d2(c), self.X, self.F, self.p, self.si, self.sj)
        sv, sg = self._smooth(c)
        return float(self.w @ cc) + sv, self._bt(self.w * dc) + sg

    def hessian_nonzeros(self, c: np.ndarray, lam_f: float) -> np.ndarray:
        ddc, _ = clib.stage_batch(1, self.d2(c), self.X, self.F, self.p, self.si, self.sj)
        return lam_f * self.hmap.nonzeros(self.w * ddc)


def transcribe_spline(prob: D2Problem, stride: int, rows: np.ndarray,
                      bounds: tuple[np.ndarray, np.ndarray]) -> tuple[NLP, SplineEvaluator]:
    """B-spline transcription with interval rows at ``rows``; returns the NLP and its
    evaluator (whose ``d2(c)`` gives the samples)."""
    lim = prob.limits
    ev = SplineEvaluator(prob, stride)
    m, h = ev.m, ev.h
    dense = ca.Sparsity.dense
    x = ca.MX.sym("c", m)
    p = ca.MX.sym("p", 0)
    jac_f = lambda name: NumpyCallback(  # noqa: E731
        name, [dense(m, 1), dense(1, 1)], [dense(1, m)], lambda c, _f: [ev.f_grad(c)[1]])
    obj = NumpyCallback("spline_f", [dense(m, 1)], [dense(1, 1)], lambda c: [ev.f(c)], jac_f)
    grad = NumpyCallback("spline_grad", [dense(m, 1)], [dense(1, 1), dense(m, 1)],
                         lambda c: list(ev.f_grad(c)))
    lam_f = ca.MX.sym("lam_f")
    hess = NumpyCallback("spline_hess", [dense(m, 1), dense(1, 1)], [ev.S],
                         lambda c, lf: [ca.DM(ev.S, ev.hessian_nonzeros(c, float(lf[0])))])
    D1, D2 = difference_matrix(m, 1), difference_matrix(m, 2)
    lo, hi = bounds
    if rows.size:
        r = np.repeat(np.arange(rows.size), 4)
        cols = (ev.span[rows][:, None] + np.arange(4)[None, :]).ravel()
        Br = sparse(r, cols, ev.bw[:, rows].T.ravel(), rows.size, m)
    else:
        Br = ca.DM(0, m)
    J = ca.sparsify(ca.vertcat(D1 / h, D2 / h**2, Br))
    g = J @ x
    f_val, f_grad = grad(x)
    grad_f = ca.Function("nlp_grad_f", [x, p], [f_val, f_grad], ["x", "p"], ["f", "grad_f_x"])
    jac_g = ca.Function("nlp_jac_g", [x, p], [g, J], ["x", "p"], ["g", "jac_g_x"])
    lam_g = ca.MX.sym("lam_g", g.shape[0])
    hess_lag = ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [hess(x, lam_f)],
                           ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
    v = lim.d2_speed * (1 - RATE_TIGHTENING)
    a = lim.d2_accel * (1 - RATE_TIGHTENING)
    lbg = np.concatenate([np.full(m - 1, -v), np.full(m - 2, -a), lo[rows]])
    ubg = np.concatenate([np.full(m - 1, v), np.full(m - 2, a), hi[rows]])
    groups = (("d2_speed (spline)", 0, m - 1), ("d2_accel (spline)", m - 1, 2 * m - 3),
              ("valid d2 interval (reach, joint ranges)", 2 * m - 3, 2 * m - 3 + rows.size))
    nlp = NLP(x, p, obj(x), g, np.full(m, lim.d2[0]), np.full(m, lim.d2[1]), lbg, ubg,
              np.zeros(0), groups, {"grad_f": grad_f, "jac_g": jac_g, "hess_lag": hess_lag},
              keep=(obj, grad, hess))
    return nlp, ev
