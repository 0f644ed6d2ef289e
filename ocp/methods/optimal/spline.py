"""Transcription with d2 a uniform cubic B-spline: the NLP's size is set by the duration.

d2(t) = sum_j c_j B_j(t), with a knot every ``stride`` samples. The rate groups are bounded
everywhere by their B-spline coefficients (convex hull): |c_{j+1} - c_j| / h for the speed and
|c_j - 2 c_{j+1} + c_{j+2}| / h^2 for the acceleration (exact at the knots, where the
piecewise-linear d2ddot peaks); the differences the check takes on the samples are averages of
these derivatives, so they hold too. The stroke bounds the coefficients (convex hull again).
The per-sample groups enter as rows lo_k <= (B c)_k <= hi_k of the valid d2 interval, for the
samples in an active set only: those whose guess is near an edge at first, then (``refine``)
those a solve put outside, with their neighbours. The criterion and its derivatives come from
the C batch evaluation of the per-sample functions over all samples in one call.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from ocp.methods.optimal.interior import BandedNLP, band_rows
from ocp.methods.optimal.nlp import (
    NLP,
    NumpyCallback,
    Triplets,
    rate_rows,
    rate_triplets,
    row_groups,
    sparse,
    trapezoid_weights,
)
from ocp.methods.problem import Intervals, Problem
from ocp.model import clib
from ocp.model.poses import branch_signs

#: [m] samples whose guess is this close to an interval edge get a row at once: as far as the
#: first interval search reaches.
NEAR_EDGE = Intervals.NEAR_EDGE


def spline_weights(n: int, stride: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Per sample: first coefficient index (span), the 4 basis values (4, n), and M."""
    u = np.arange(n) / stride
    spans = max(int(np.ceil(u[-1])), 1)
    span = np.minimum(np.floor(u).astype(int), spans - 1)
    x = u - span
    x2, x3 = x**2, x**3     # x**3 once: np.power calls pow per element (1.3 -> 0.4 ms)
    w = np.stack([(1 - x) ** 3, 3 * x3 - 6 * x2 + 4, -3 * x3 + 3 * x2 + 3 * x + 1, x3]) / 6.0
    return span, w, spans + 3


def spline_basis(t: np.ndarray, stride: int) -> ca.DM:
    """Sparse B (N x M) with d2(t_k) = (B c)_k, uniform cubic B-splines every stride samples."""
    span, w, m = spline_weights(t.size, stride)
    rows = np.repeat(np.arange(t.size), 4)
    cols = (span[:, None] + np.arange(4)[None, :]).ravel()
    return sparse(rows, cols, w.T.ravel(), t.size, m)


@dataclass(frozen=True)
class HessianMap:
    """B^T diag(v) B + 2 G as a constant linear map of v, in the lower band by rows (m, 4) of
    interior.BandedNLP (row j holds columns j - 3 .. j): sample k adds vals[:, k] * v[k] at the
    flat band positions pos[:, k]."""

    pos: np.ndarray     # (10, N) flat positions in the (m, 4) band
    vals: np.ndarray    # (10, N) products of two basis values
    g_band: np.ndarray  # (m, 4) the band of 2 G

    def band(self, v: np.ndarray) -> np.ndarray:
        """The band (m, 4) of B^T diag(v) B + 2 G: np.bincount of the terms by pair, then by
        sample, in C (clib.band_scatter, the same bits)."""
        m = self.g_band.shape[0]
        return clib.band_scatter(self.pos, self.vals, v, 4 * m).reshape(m, 4) + self.g_band

    @cached_property
    def _in_band(self) -> np.ndarray:
        j = np.arange(self.g_band.shape[0])[:, None]
        return j - 3 + np.arange(4)[None, :] >= 0

    @cached_property
    def s_index(self) -> np.ndarray:
        """The flat band positions of S's nonzeros, in S's order."""
        return np.flatnonzero(self._in_band)

    @cached_property
    def S(self) -> ca.Sparsity:
        """The same band as CasADi's pattern of the upper triangle by columns (IPOPT's)."""
        m = self.g_band.shape[0]
        rows = (np.arange(m)[:, None] - 3 + np.arange(4)[None, :])[self._in_band]
        colind = np.r_[0, np.cumsum(self._in_band.sum(axis=1))]
        return ca.Sparsity(m, m, colind.tolist(), rows.tolist())

    def nonzeros(self, v: np.ndarray) -> np.ndarray:
        """Nonzeros of triu(B^T diag(v) B + 2 G) in S's order."""
        return self.band(v).ravel()[self.s_index]

    @property
    def g2(self) -> np.ndarray:
        """Nonzeros of triu(2 G) in S's order."""
        return self.g_band.ravel()[self.s_index]


def hessian_map(spans: np.ndarray, weights: np.ndarray, m: int, g_band: np.ndarray
                ) -> HessianMap:
    """The Hessian of sum_k v_k (B c)_k^2 / 2 + c^T G c as a constant linear map of v (g_band:
    the band of 2 G). Sample k's basis values weights[:, k] multiply c[spans[k] : spans[k] + 4];
    the pair (r, c), r <= c, is the band's row c, column 3 - (c - r)."""
    a, b = np.triu_indices(4)                 # the 10 basis pairs of one sample, a <= b
    # Row c = span + b, column r = span + a: flat position 4 c + 3 - (c - r) = 4 span + 3 b +
    # a + 3; both (10, N) C-contiguous, clib.band_scatter's layout.
    pos = (3 * b + a + 3).astype(np.intc)[:, None] + 4 * spans.astype(np.intc)[None, :]
    return HessianMap(pos, weights[a] * weights[b], g_band)


def spline_acceleration_gram(m: int, h: float) -> np.ndarray:
    """The lower band (m, 4) of G with c^T G c = integral of d2ddot^2: G = D^T T D, D the
    second differences / h^2 (d2ddot at the m - 2 knots) and T the mass matrix of d2ddot
    linear between them."""
    k = m - 2
    diag = np.full(k, 2 * h / 3)
    diag[[0, -1]] = h / 3
    d = (1.0, -2.0, 1.0)
    band = np.zeros((m, 4))
    for o, t in ((0, diag), (1, np.full(k, h / 6)), (-1, np.full(k, h / 6))):  # T[i, i + o]
        first, end = max(0, -o), min(k, k - o)      # the i with 0 <= i + o < k
        ti = t[first:end]
        for a in range(3):
            for b in range(3):
                # G[i + a, i + o + b] += D[i, i + a] T[i, i + o] D[i + o, i + o + b]: in the
                # lower band where a >= o + b, at band column 3 - (a - o - b), one term per
                # entry in each (o, a, b), added in the same order as np.add.at did (slices:
                # 1.2 -> 0.2 ms at 941 coefficients, the same bits)
                if a >= o + b:
                    band[first + a:end + a, 3 - (a - o - b)] += ti * d[a] * d[b] / h**4
    return band


def quasi_interpolant(d2: np.ndarray, stride: int, m: int) -> np.ndarray:
    """Coefficients c_j = d2 at the centre of B_j (sample (j - 1) stride): an O(N) fit."""
    centre = np.clip((np.arange(m) - 1) * stride, 0, d2.size - 1)
    return np.interp(centre, np.arange(d2.size), d2)


def knot_stride(dt: float, spacing: float) -> int:
    """Samples between knots: spacing / dt rounded, at least 1."""
    return max(1, round(spacing / dt))


class SplineEvaluator:
    """Objective, gradient and Hessian of the spline NLP (module comment above) in one C call
    per distinct c (clib.SplineNLP, ``native``): the criterion term (d2 = B c, the per-sample
    criterion and its d2 derivatives, B^T (w c') and the band of B^T diag(w c'') B) and the
    smoothness term (_smooth's statement)."""

    def __init__(self, prob: Problem, stride: int):
        traj = prob.traj
        self.n, self.h = traj.samples, stride * traj.dt
        self.span, self.bw, self.m = spline_weights(self.n, stride)
        self.X = np.ascontiguousarray(traj.X.T)
        self.F = np.ascontiguousarray(traj.F.T)
        self.p = np.ascontiguousarray(prob.params, float)
        self.si, self.sj = branch_signs(prob.branch)
        self.w = trapezoid_weights(traj.t) * prob.weight("criterion")
        self.rho = prob.weight("smoothness")
        k = self.m - 2
        self.tdiag = np.full(k, 2 * self.h / 3)
        self.tdiag[[0, -1]] = self.h / 3
        self.hmap = hessian_map(self.span, self.bw, self.m,
                                2 * self.rho * spline_acceleration_gram(self.m, self.h))
        # The C call's layout: per sample its span and 4 basis values; the Hessian's band.
        self._c_args = (np.ascontiguousarray(self.span, dtype=np.intc),
                        np.ascontiguousarray(self.bw.T), self.w, 4 * self.m)

    @cached_property
    def pre(self) -> np.ndarray:
        """The stage function's part that needs the sample alone (clib.stage_fixed)."""
        return clib.stage_fixed(self.X, self.F, self.p, self.si, self.sj)

    @cached_property
    def terms(self) -> clib.SplineTerms:
        """The C call of the criterion term, bound to these samples (clib.SplineTerms)."""
        return clib.SplineTerms(*self._c_args, self.X, self.F, self.p, self.si, self.sj,
                                self.pre)

    @cached_property
    def native(self) -> clib.SplineNLP:
        """The whole objective in C (clib.SplineNLP: the criterion term and _smooth's), which
        the interior point's loop calls without Python."""
        return clib.SplineNLP(self.terms, self.m, self.h**2, self.h / 6, self.rho, self.tdiag,
                              self.hmap.g_band)

    def d2(self, c: np.ndarray) -> np.ndarray:
        return sum(self.bw[a] * c[self.span + a] for a in range(4))

    def _smooth(self, c: np.ndarray) -> tuple[float, np.ndarray]:
        """The smoothness term and its gradient in NumPy (the native one's statement, and the
        peak transcription's term)."""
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
        return self.native.at(c)[0]

    def f_grad(self, c: np.ndarray) -> tuple[float, np.ndarray]:
        f, grad, _, _ = self.native.at(c)
        return f, grad.copy()

    @property
    def S(self) -> ca.Sparsity:
        return self.hmap.S

    def hessian_nonzeros(self, c: np.ndarray, lam_f: float) -> np.ndarray:
        """lam_f times the Hessian's nonzeros in S's order (IPOPT's)."""
        return lam_f * self.native.at(c)[2].ravel()[self.hmap.s_index]

    def curvature(self, c: np.ndarray) -> np.ndarray:
        """The criterion's second d2 derivative per sample at c."""
        return self.native.at(c)[3]

    def convex_hessian(self, c: np.ndarray) -> np.ndarray:
        """The band of B^T diag(w max(c'', 0)) B + 2 G: the Hessian with each sample's
        negative curvature dropped, positive semidefinite (interior.BandedNLP.convex_model)."""
        return self.hmap.band(self.w * np.maximum(self.curvature(c), 0.0))


class Spline:
    """The statement with d2 a cubic B-spline and an active set of interval rows."""

    name = "spline"
    #: Measured: with the spline the evaluations dominate and adaptive needs fewer iterations.
    options: ClassVar[dict[str, Any]] = {"ipopt.mu_strategy": "adaptive", "ipopt.mu_init": 1e-3}

    def __init__(self, prob: Problem, d2_guess: np.ndarray, intervals: Intervals,
                 knot_spacing: float = 0.1):
        self.prob, self.intervals = prob, intervals
        self.stride = knot_stride(prob.traj.dt, knot_spacing)
        self.ev = SplineEvaluator(prob, self.stride)
        self.rows = intervals.near(NEAR_EDGE)
        self.c0 = quasi_interpolant(d2_guess, self.stride, self.ev.m)
        self.rounds = 1
        self._set_rows(self.rows)

    def _set_rows(self, rows: np.ndarray) -> None:
        self.rows, self._bounds = rows, self.intervals.row_bounds(rows)
        self._nlp: NLP | None = None
        self._banded: BandedNLP | None = None

    @property
    def nlp(self) -> NLP:
        """The CasADi NLP for IPOPT, built on first use."""
        if self._nlp is None:
            self._nlp = transcribe(self.prob, self.ev, self.rows, self._bounds)
        return self._nlp

    def banded(self) -> BandedNLP:
        """The same NLP for the interior point, built on first use."""
        if self._banded is None:
            self._banded = banded(self.prob, self.ev, self.rows, self._bounds)
        return self._banded

    def x0(self) -> np.ndarray:
        return self.c0

    def samples(self, x: np.ndarray) -> np.ndarray:
        return self.ev.d2(x)

    def sample_of(self, group: str, row: int) -> int:
        if group == INTERVAL_GROUP:
            return int(self.rows[row])
        return min(row * self.stride, self.prob.traj.samples - 1)

    def refine(self, d2: np.ndarray) -> bool:
        bad = self.intervals.outside(d2)
        if not bad.size:
            return False
        near = (bad[:, None] + np.arange(-self.stride, self.stride + 1)[None, :]).ravel()
        self._set_rows(np.union1d(self.rows, np.clip(near, 0, self.prob.traj.samples - 1)))
        self.rounds += 1
        return True

    def info(self) -> dict[str, object]:
        rates = sum(self.ev.m - r.order for r in self.prob.rates)
        return {"knot_stride_samples": self.stride, "active_set_rounds": self.rounds,
                "interval_rows": int(self.rows.size), "variables": self.ev.m,
                "constraints": int(rates + self.rows.size)}


INTERVAL_GROUP = "valid d2 interval (per-sample groups)"


def interval_triplets(ev: SplineEvaluator, rows: np.ndarray) -> Triplets:
    """The rows (B c)_k for the samples k in ``rows``."""
    r = np.repeat(np.arange(rows.size), 4)
    cols = (ev.span[rows][:, None] + np.arange(4)[None, :]).ravel()
    return r, cols, ev.bw[:, rows].T.ravel(), rows.size


def banded(prob: Problem, ev: SplineEvaluator, rows: np.ndarray,
           bounds: tuple[np.ndarray, np.ndarray]) -> BandedNLP:
    """The B-spline NLP (transcribe's) as an interior.BandedNLP: the stroke, the rate rows and
    the interval rows lo <= d2 <= hi at the samples ``rows``, each on at most 4 coefficients."""
    m = ev.m
    trips, ubs, sizes = rate_triplets(prob, m, ev.h)
    parts = [(np.arange(m), np.arange(m), np.ones(m), m), *trips, interval_triplets(ev, rows)]
    offsets = np.cumsum([0] + [t[3] for t in parts])
    rows_all = np.concatenate([t[0] + o for t, o in zip(parts, offsets[:-1], strict=True)])
    start, vals = band_rows(rows_all, np.concatenate([t[1] for t in parts]),
                            np.concatenate([t[2] for t in parts]), int(offsets[-1]), m, 3)
    ub = np.concatenate(ubs)
    lo = np.concatenate([np.full(m, prob.stroke[0]), -ub, bounds[0]])
    hi = np.concatenate([np.full(m, prob.stroke[1]), ub, bounds[1]])
    groups = row_groups([("bounds", m), *sizes, (INTERVAL_GROUP, rows.size)])
    return BandedNLP(m, start, vals, lo, hi, groups, ev.native, ev.convex_hessian)


def transcribe(prob: Problem, ev: SplineEvaluator, rows: np.ndarray,
               bounds: tuple[np.ndarray, np.ndarray]) -> NLP:
    """The B-spline NLP with interval rows lo <= d2 <= hi (bounds) at the samples ``rows``."""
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
                         # from a list: CasADi takes it in 150 us, an ndarray in 250 us
                         lambda c, lf: [ca.DM(ev.S, ev.hessian_nonzeros(c, float(lf[0]))
                                              .tolist())])
    lo, hi = bounds
    Br = sparse(*interval_triplets(ev, rows)[:3], rows.size, m) if rows.size else ca.DM(0, m)
    mats, ubs, sizes = rate_rows(prob, m, h)
    J = ca.sparsify(ca.vertcat(*mats, Br))
    g = J @ x
    f_val, f_grad = grad(x)
    grad_f = ca.Function("nlp_grad_f", [x, p], [f_val, f_grad], ["x", "p"], ["f", "grad_f_x"])
    jac_g = ca.Function("nlp_jac_g", [x, p], [g, J], ["x", "p"], ["g", "jac_g_x"])
    lam_g = ca.MX.sym("lam_g", g.shape[0])
    hess_lag = ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [hess(x, lam_f)],
                           ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
    ub = np.concatenate(ubs)
    groups = row_groups([*sizes, (INTERVAL_GROUP, rows.size)])
    return NLP(x, p, obj(x), g, np.full(m, prob.stroke[0]), np.full(m, prob.stroke[1]),
               np.concatenate([-ub, lo]), np.concatenate([ub, hi]), np.zeros(0),
               groups, {"grad_f": grad_f, "jac_g": jac_g, "hess_lag": hess_lag},
               keep=(obj, grad, hess))
