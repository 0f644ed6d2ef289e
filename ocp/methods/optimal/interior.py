"""A primal-dual interior point for banded NLPs: min f(x) subject to lo <= A x <= hi.

The spline NLP has this form (ocp.methods.optimal.spline): f's Hessian lies in a band of
half-width kd = 3, and every row (stroke, speed, acceleration, valid d2 interval) touches at most
kd + 1 consecutive coefficients. With slacks s_l = A x - lo >= 0 and s_u = hi - A x >= 0 and their
multipliers z_l, z_u, one Newton step of the barrier KKT conditions reduces to the band system
(H + A^T diag(z_l / s_l + z_u / s_u) A) dx = rhs, assembled and factored in C
(clib.ipm_factor, ipm_direction) in O(n kd^2). IPOPT solves the same NLP with a
general sparse LDL^T (MUMPS): on the default scenario 4 ms of its own per iteration against under
1 ms here (README, "Where the time goes"). The whole loop runs in C (clib.ipm_solve,
headscan_ocp_ipm.c), f in C too where nlp.evaluate is a clib.Native (the spline NLP's objective,
the model phase's quadratic), else by a call back into Python; _solve_numpy states the same
loop in NumPy, and the tests hold the two to each other.

The method is IPOPT's in the parts that decide the answer, so the two are interchangeable
(``ocp.solver``; tests/methods/test_interior.py holds them to the same optimum):
- the same scaling of f (by 100 / max|grad f(x0)| where that is below 1, objective_scale)
  and termination test: on the scaled problem the dual infeasibility scaled by s_d and the
  complementarity by s_c (IPOPT's s_max = 100), both <= tol, the rows met to ``constr_tol``;
  on the unscaled one the dual infeasibility <= dual_inf_tol, the complementarity <=
  compl_inf_tol;
- inertia correction: H + delta I until the band Cholesky succeeds (the condensed matrix of a
  correct inertia is positive definite), delta grown and remembered as in IPOPT;
- its initial multipliers (1), slack push and the safeguard on z s / mu (and, at a cold
  start, Mehrotra's shift of the slacks, initial_slacks);
- the fraction-to-the-boundary rule tau = max(0.99, 1 - mu), separate primal and dual steps;
- a backtracking Armijo search on the l1 exact-penalty barrier merit, with IPOPT's round-off
  tolerance.
It differs in choosing mu: Mehrotra's predictor-corrector (one factorisation, two solves, then
up to CORRECTORS of Gondzio's centrality correctors, a solve each), whose step is also
accepted on a reduction of the KKT error (IPOPT's "kkt-error" rule for its free mode), and
IPOPT's test of progress in that mode (the KKT error below one of the last four); once the
merit rejects the step or that test fails, IPOPT's monotone rule takes over for the rest of
the solve. Both modes floor the barrier where IPOPT's monotone rule does (mu_min), not at
IPOPT's free-mode 1e-11. ``headscan bench`` times both solvers on the default scenario.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any

import numpy as np

from ocp.methods.optimal.nlp import Outcome, group_row
from ocp.model import clib

#: Evaluates f, its gradient (n,) and the lower band of its Hessian (n, kd + 1; row j holds
#: H[j, j - kd .. j]) at x.
Evaluate = Callable[[np.ndarray], tuple[float, np.ndarray, np.ndarray]]
#: (row, sign, sign bound, least initial slack) per finite side of a row (_sides).
Sides = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]

S_MAX = 100.0          # IPOPT's s_max for the scaled dual infeasibility and complementarity
TAU_MIN = 0.99         # fraction to the boundary, at least
# Sufficient decrease of the merit: IPOPT's eta_phi. The slope's barrier part -mu sum ds/s
# overstates the decrease where a tiny slack grows many times over; with 1e-4 the steps
# near the solution were halved 10-13 times (clearance and ratings: 64 evaluations, 33 now).
ARMIJO = 1e-8
BACKTRACKS = 30        # halvings of the primal step before the line search gives up
DELTA_FIRST, DELTA_MIN, DELTA_MAX = 1e-4, 1e-20, 1e40   # IPOPT's inertia correction
ROUNDOFF = 10 * np.finfo(float).eps   # merit values this close (relative) compare equal
KAPPA_EPS, KAPPA_MU, THETA_MU = 10.0, 0.2, 1.5        # IPOPT's monotone barrier update
KKT_REDUCTION = 0.9999  # IPOPT's adaptive_mu_kkterror_red_fact
KKT_REFS = 4            # IPOPT's adaptive_mu_kkterror_red_iters
COMPL_INF_TOL = 1e-4   # IPOPT's compl_inf_tol: on the unscaled problem, and in mu_min
DUAL_INF_TOL = 1.0     # IPOPT's dual_inf_tol, on the unscaled problem
# IPOPT's gradient-based scaling of f (nlp_scaling_max_gradient, nlp_scaling_min_value): f
# times MAX_GRADIENT / max|grad f(x0)| where that is below 1 (objective_scale).
MAX_GRADIENT, MIN_SCALE = 100.0, 1e-8
KAPPA_SIGMA = 1e10     # IPOPT's bound on z s / mu after each step
STRATEGY = "mehrotra"   # or "monotone": IPOPT's rule throughout
Z_INIT = 1.0           # IPOPT's bound_mult_init_val: 3x fewer iterations than mu0 / s at 3 kg
MODEL_ITER = 50        # iterations of the model phase at most (each about 0.5 ms)
SLACK_PUSH = 1e-2      # initial slacks at least this fraction of min(1, half the row's range)
SLACK_SHIFT = 0.5      # then all moved out by this times s^T z / sum z (initial_slacks)
# Gondzio's centrality correctors after Mehrotra's direction, at most (OOQP's default; in C,
# headscan_ocp_ipm_direction, with PIPS-IPM's enlarged steps 1.5 a + 0.3): over the committed
# sweep's 32 cases and 7 more 622 iterations against 870 without, the objectives within 5e-10
# relative; 3 kg 20 against 29, the constrained case 19 against 27.
CORRECTORS = 3


@dataclass(frozen=True)
class BandedNLP:
    """min f(x) s.t. lo <= A x <= hi; row r of A holds vals[r] on columns start[r] ..
    start[r] + kd (lo may be -inf, hi +inf)."""

    n: int
    start: np.ndarray        # (R,) int32
    vals: np.ndarray         # (R, kd + 1)
    lo: np.ndarray           # (R,)
    hi: np.ndarray           # (R,)
    groups: tuple[tuple[str, int, int], ...]   # (name, first row, end row)
    evaluate: Evaluate
    #: A positive semidefinite model of f's Hessian band at x (after evaluate(x)), for the
    #: model phase; None: the Hessian itself where positive definite.
    convex_model: Callable[[np.ndarray], np.ndarray] | None = None

    @property
    def kd(self) -> int:
        return self.vals.shape[1] - 1

    @cached_property
    def _cols(self) -> np.ndarray:
        return self.start[:, None] + np.arange(self.kd + 1)[None, :]

    def rows(self, x: np.ndarray) -> np.ndarray:
        """A x."""
        return np.einsum("ij,ij->i", self.vals, x[self._cols])

    def rows_t(self, y: np.ndarray) -> np.ndarray:
        """A^T y."""
        return np.bincount(self._cols.ravel(), weights=(self.vals * y[:, None]).ravel(),
                           minlength=self.n)


def dense(ab: np.ndarray) -> np.ndarray:
    """The symmetric matrix whose lower band by rows is ab (n, kd + 1): for checks."""
    n, w = ab.shape
    kd = w - 1
    M = np.zeros((n, n))
    for k in range(w):                     # band column k: the diagonal j - i = kd - k
        j = np.arange(kd - k, n)
        M[j, j - (kd - k)] = ab[j, k]
    return np.tril(M) + np.tril(M, -1).T


def band_rows(rows: np.ndarray, cols: np.ndarray, vals: np.ndarray, nrow: int, n: int,
              kd: int) -> tuple[np.ndarray, np.ndarray]:
    """Triplets (duplicates summed) as (start, vals) of band_rows' format; ValueError if a row
    spans more than kd + 1 columns."""
    rows, cols = np.asarray(rows, np.int64), np.asarray(cols, np.int64)
    first = np.full(nrow, n, np.int64)
    np.minimum.at(first, rows, cols)
    start = np.clip(first, 0, n - kd - 1)
    off = cols - start[rows]
    if off.size and (off.min() < 0 or off.max() > kd):
        raise ValueError(f"a row spans more than {kd + 1} consecutive columns")
    out = np.zeros((nrow, kd + 1))
    np.add.at(out, (rows, off), vals)
    return start.astype(np.intc), out


@dataclass(frozen=True)
class Result:
    """What the interior point returned, before judging it."""

    x: np.ndarray
    status: str
    success: bool
    iterations: int
    objective: float
    evaluations: int
    evaluate_s: float     # wall time inside nlp.evaluate
    factor_s: float       # wall time assembling and solving the band systems
    sz: tuple[np.ndarray, np.ndarray]   # the slacks and multipliers of the row sides


CONVERGED = "converged"


def run(nlp: BandedNLP, x0: np.ndarray, options: dict[str, Any] | None = None) -> Outcome:
    """solve, as an Outcome (the worst row included) for ocp.methods.optimal.solvers; options
    are solve's keywords (tol, constr_tol, mu0, max_iter, strategy, model_start)."""
    t = time.perf_counter()
    r = solve(nlp, x0, **(options or {}))
    wall = time.perf_counter() - t
    return Outcome(r.x, "interior", r.status, r.success, r.iterations, r.objective, 0.0, wall,
                   worst_row(nlp, r.x), {"nlp_f": r.evaluate_s, "band_systems": r.factor_s})


def worst_row(nlp: BandedNLP, x: np.ndarray) -> tuple[str, int, float]:
    """The group, row in it and size of the largest violation of lo <= A x <= hi."""
    Ax = nlp.rows(x)
    viol = np.maximum(nlp.lo - Ax, Ax - nlp.hi)
    k = int(np.argmax(viol))
    return (*group_row(nlp.groups, k, "rows"), float(max(viol[k], 0.0)))


def solve(nlp: BandedNLP, x0: np.ndarray, tol: float = 1e-8, constr_tol: float = 1e-9,
          mu0: float = 1e-3, max_iter: int = 500, strategy: str = STRATEGY,
          model_start: bool = True) -> Result:
    """Minimise nlp from x0 (any x0: infeasibility is carried by the slacks). f is scaled as
    IPOPT scales it (objective_scale) and the termination test is IPOPT's on that problem,
    with its unscaled tests beside. With model_start, first the same method on the
    convexified quadratic model of f at x0 (no evaluations of f), to the central point of mu0
    (model_phase): the NLP then starts from there, feasible and centred, with its slacks and
    multipliers. The objective returned is f's, unscaled."""
    if strategy not in ("mehrotra", "monotone"):
        raise ValueError(f"unknown strategy {strategy!r}")
    t = time.perf_counter()
    at_x0 = nlp.evaluate(x0)
    t_model = time.perf_counter() - t
    sigma = objective_scale(at_x0[1])
    if sigma != 1.0:
        nlp, at_x0 = scaled(nlp, sigma), (sigma * at_x0[0], sigma * at_x0[1], sigma * at_x0[2])
    unscaled = {"unscaled": (DUAL_INF_TOL * sigma, COMPL_INF_TOL * sigma),
                "mu_floor": mu_min(tol, sigma)}
    first = None
    sides = _sides(nlp)   # the model phase's rows are the NLP's
    if model_start:
        H_model = nlp.convex_model(x0) if nlp.convex_model is not None else at_x0[2]
        first = model_phase(nlp, x0, at_x0[1], H_model, constr_tol, mu0, sides)
    if first is None or not first.success:
        out = _loop()(nlp, x0, tol, constr_tol, mu0, max_iter, strategy, at_x0=at_x0,
                      sides=sides, **unscaled)
        return replace(out, objective=out.objective / sigma, evaluations=out.evaluations + 1,
                       evaluate_s=out.evaluate_s + t_model)
    out = _loop()(nlp, first.x, tol, constr_tol, mu0, max_iter, strategy, first.sz,
                  sides=sides, **unscaled)
    return replace(out, objective=out.objective / sigma,
                   iterations=out.iterations + first.iterations,
                   evaluations=out.evaluations + 1, evaluate_s=out.evaluate_s + t_model,
                   factor_s=out.factor_s + first.factor_s + first.evaluate_s)


def objective_scale(g0: np.ndarray) -> float:
    """IPOPT's gradient-based scale of f: MAX_GRADIENT / max|g0| where that is below 1 (at
    least MIN_SCALE), else 1. Without it the test on the unscaled problem can ask for less
    than f's rounding: with ocp.smoothness = 1e4 the gradient's terms are about 1e7 and its
    rounding about 1e-8, the tolerance, and the solve stalled until its iteration limit."""
    gmax = float(np.abs(g0).max(initial=0.0))
    return max(MIN_SCALE, MAX_GRADIENT / gmax) if gmax > MAX_GRADIENT else 1.0


def scaled(nlp: BandedNLP, sigma: float) -> BandedNLP:
    """nlp with f (and its derivatives, and the convex model of its Hessian) times sigma (in
    C where f is: clib.SplineNLP.scaled, the same bits)."""
    ev, model = nlp.evaluate, nlp.convex_model

    def evaluate(x: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        f, g, H = ev(x)
        return sigma * f, sigma * g, sigma * H

    return replace(nlp, evaluate=ev.scaled(sigma) if isinstance(ev, clib.SplineNLP) else evaluate,
                   convex_model=None if model is None else (lambda x: sigma * model(x)))


def model_phase(nlp: BandedNLP, x0: np.ndarray, g0: np.ndarray, H0: np.ndarray,
                constr_tol: float, mu0: float, sides: Sides | None = None) -> Result | None:
    """The interior point on min g0 (x - x0) + (x - x0) H0 (x - x0) / 2 over nlp's rows,
    stopped once the KKT error is within KAPPA_EPS mu0: the point on that model's central path
    of mu0 (sides: nlp's _sides, if the caller has them). None where H0 is not positive
    definite. Mehrotra's rule with its targets floored
    at mu0: on the 3 kg payload 16 iterations against IPOPT's monotone rule's 41 (which
    targets mu0 from the first step, so that the fraction to the boundary cut the steps to a
    few per cent while the complementarity was 0.1-0.2), on the default scenario 6 against 7
    (both before the slacks' shift, initial_slacks, and the correctors; with them 8 and 3).
    The solve then takes 8 iterations in all on the default scenario and 7 evaluations of f,
    against 8 and 9 without the model phase; at 3 kg 20 and 14 against 59 and 60. H0 is
    nlp.convex_model where given: on the 3 kg payload's branch [1, 2], where 644 samples curve
    downwards at the guess, a shift of the Hessian to positive definite took more iterations
    than no model phase, the spline's model with that curvature dropped 40 % fewer
    evaluations."""
    Hc = np.array(H0, float)
    if not clib.band_factor(Hc.copy()):
        return None
    # in C (band_times' terms, the sums in order), so that the loop calls no Python
    quad = replace(nlp, evaluate=clib.BandModel(x0, g0, Hc))
    return _loop()(quad, x0, KAPPA_EPS * mu0, constr_tol, mu0, MODEL_ITER, "mehrotra",
                  mu_floor=mu0, sides=sides)


def band_times(ab: np.ndarray, x: np.ndarray) -> np.ndarray:
    """M x for the symmetric band matrix M whose lower band by rows is ab (n, kd + 1): the
    NumPy statement of clib.BandModel's M (x - x0), which the tests hold it to bit for bit."""
    n, w = ab.shape
    kd = w - 1
    y = ab[:, kd] * x
    for k in range(kd):
        off = kd - k                       # band column k: M[j, j - off]
        if off >= n:
            continue
        y[off:] += ab[off:, k] * x[:n - off]
        y[:n - off] += ab[off:, k] * x[off:]
    return y


def mu_min(tol: float, sigma: float = 1.0) -> float:
    """The least barrier target: the floor of IPOPT's monotone rule, min(tol, compl_inf_tol) /
    (barrier_tol_factor + 1), 9.1e-10 at tol 1e-8, in both modes here; with f scaled by
    sigma (objective_scale), compl_inf_tol as the scaled problem sees it, sigma times it, so
    that the unscaled complementarity can meet it. IPOPT 3.14's free mode
    floors at 1e-11 instead, a barrier below what the termination test needs: its tiny slacks
    cut the steps, and the last iterations are spent there. Over the 18 feasible cases of the
    committed sweep, with IPOPT's test of progress in the free mode (KKT_REFS), 478 iterations
    against 553 (the 3 kg payload 33 against 39, the constrained case 32 against 38; the
    objectives within 5e-10 relative)."""
    return min(tol, sigma * COMPL_INF_TOL) / (KAPPA_EPS + 1.0)


def _sides(nlp: BandedNLP) -> Sides:
    """Each finite side of a row as one inequality sign (A x)_row - sign bound = s >= 0:
    (row, sign, sign bound, the least initial slack) per side, lower sides first."""
    L, U = np.flatnonzero(np.isfinite(nlp.lo)), np.flatnonzero(np.isfinite(nlp.hi))
    row = np.concatenate([L, U]).astype(np.intc)
    sign = np.concatenate([np.ones(L.size), -np.ones(U.size)])
    bound = sign * np.concatenate([nlp.lo[L], nlp.hi[U]])
    both = np.isfinite(nlp.lo[row]) & np.isfinite(nlp.hi[row])
    half = np.where(both, (nlp.hi[row] - nlp.lo[row]) / 2, 1.0)
    return row, sign, bound, SLACK_PUSH * np.minimum(1.0, half)


#: Which loop solve runs: "c" (_solve) or "numpy" (_solve_numpy, within numpy_loop()).
_LOOP = ["c"]


@contextlib.contextmanager
def numpy_loop() -> Iterator[None]:
    """Within the block solve runs the NumPy statement of its loop (for the benchmark's
    comparison of the two and for the tests)."""
    _LOOP.append("numpy")
    try:
        yield
    finally:
        _LOOP.pop()


def _loop() -> Callable[..., Result]:
    return _solve_numpy if _LOOP[-1] == "numpy" else _solve


class _Timed:
    """An Evaluate, its calls counted and timed (a native one's by itself, in C)."""

    def __init__(self, evaluate: Evaluate):
        self.evaluate, self._calls, self._seconds = evaluate, 0, 0.0
        self.native = isinstance(evaluate, clib.Native)
        self._base = evaluate.counts() if self.native else (0, 0.0)

    @property
    def calls(self) -> int:
        return self._counts()[0]

    @property
    def seconds(self) -> float:
        return self._counts()[1]

    def _counts(self) -> tuple[int, float]:
        if self.native:
            calls, seconds = self.evaluate.counts()
            return calls - self._base[0], seconds - self._base[1]
        return self._calls, self._seconds

    def __call__(self, x: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        if self.native:
            return self.evaluate(x)
        t = time.perf_counter()
        out = self.evaluate(x)
        self._seconds += time.perf_counter() - t
        self._calls += 1
        return out


def _start(nlp: BandedNLP, x0: np.ndarray, sz0: tuple[np.ndarray, np.ndarray] | None,
           at_x0: tuple[float, np.ndarray, np.ndarray] | None, evaluate: _Timed,
           sides: Sides | None = None) -> tuple:
    """The sides (_sides), x0 and A x0, the slacks and multipliers (copies of sz0, or the cold
    start's), and f, g, H at x0 (at_x0, or evaluated)."""
    row, sign, bound, push = sides if sides is not None else _sides(nlp)
    x = np.array(x0, float)
    Ax = nlp.rows(x)
    s, z = ((np.array(sz0[0], float), np.array(sz0[1], float)) if sz0 is not None
            else initial_slacks(np.maximum(sign * Ax[row] - bound, push)))
    return row, sign, bound, x, Ax, s, z, at_x0 if at_x0 is not None else evaluate(x)


#: headscan_ocp_ipm_solve's statuses, by its return value.
STATUSES = (CONVERGED, "evaluation not finite", "slacks underflowed", "Newton matrix indefinite",
            "line search failed", "maximum iterations")


def _solve(nlp: BandedNLP, x0: np.ndarray, tol: float, constr_tol: float, mu0: float,
           max_iter: int, strategy: str, sz0: tuple[np.ndarray, np.ndarray] | None = None,
           at_x0: tuple[float, np.ndarray, np.ndarray] | None = None,
           mu_floor: float | None = None,
           unscaled: tuple[float, float] = (np.inf, np.inf), sides: Sides | None = None
           ) -> Result:
    """solve's interior point from x0, and from the slacks and multipliers sz0 if given
    (at_x0: nlp.evaluate(x0) if the caller has it; mu_floor: the least barrier target, by
    default mu_min(tol)): _solve_numpy's loop in C (clib.ipm_solve), f evaluated by
    nlp.evaluate in C where it is a clib.Native, else by a call back into Python.
    `headscan bench` times the OCP with both loops
    (pointwise_vs_ocp*.ocp.numpy_loop); the spline NLP's solve alone took 0.75 of the
    statement's time at 3 kg (branch [1, 2], 34.0 against 45.2 ms), 0.84 on the default
    scenario and 0.77 with the clearance and ratings (medians of 7, alternated in one process),
    the same iterations."""
    evaluate = _Timed(nlp.evaluate)
    row, sign, bound, x, Ax, s, z, (f, g, H) = _start(nlp, x0, sz0, at_x0, evaluate, sides)
    opt = np.array([S_MAX, TAU_MIN, ARMIJO, BACKTRACKS, DELTA_FIRST, DELTA_MIN, DELTA_MAX,
                    ROUNDOFF, KAPPA_EPS, KAPPA_MU, THETA_MU, KKT_REDUCTION, KKT_REFS,
                    KAPPA_SIGMA, tol, constr_tol, mu0,
                    mu_min(tol) if mu_floor is None else mu_floor, max_iter,
                    strategy == "mehrotra", CORRECTORS, *unscaled], float)
    status, f, it, t_fact = clib.ipm_solve(
        nlp.start, nlp.vals, row, sign, bound, opt,
        evaluate.evaluate if evaluate.native else evaluate, x, Ax, s, z, float(f),
        np.array(g, float, order="C"), np.array(H, float, order="C"))
    return _result(x, STATUSES[status], it, f, evaluate, t_fact, (s, z))


def _solve_numpy(nlp: BandedNLP, x0: np.ndarray, tol: float, constr_tol: float, mu0: float,
                 max_iter: int, strategy: str, sz0: tuple[np.ndarray, np.ndarray] | None = None,
                 at_x0: tuple[float, np.ndarray, np.ndarray] | None = None,
                 mu_floor: float | None = None,
                 unscaled: tuple[float, float] = (np.inf, np.inf), sides: Sides | None = None
                 ) -> Result:
    """_solve's loop stated in NumPy, for the tests to hold the C one to: the same iterates
    but for the order of the sums."""
    floor = mu_min(tol) if mu_floor is None else mu_floor
    t_fact = 0.0
    evaluate = _Timed(nlp.evaluate)
    row, sign, bound, x, Ax, s, z, (f, g, H) = _start(nlp, x0, sz0, at_x0, evaluate, sides)
    delta_last, nu, mu_bar = 0.0, 1.0, mu0
    free = strategy == "mehrotra"
    refs: list[float] = []
    for it in range(max_iter + 1):
        rp = sign * Ax[row] - bound - s          # primal residual of the slack rows
        rd, s_d, err_d, err_p, comp_max = _kkt(nlp, g, z, s, rp, row, sign)
        comp = s * z
        if not (np.isfinite(f) and np.all(np.isfinite(rd)) and np.all(np.isfinite(H))):
            return _result(x, "evaluation not finite", it, f, evaluate, t_fact, (s, z))
        if (err_d <= tol and comp_max <= tol * s_d and err_p <= constr_tol
                and err_d * s_d <= unscaled[0] and comp_max <= unscaled[1]):
            return _result(x, CONVERGED, it, f, evaluate, t_fact, (s, z))
        if it == max_iter:
            break
        mu = float(comp.mean()) if z.size else 0.0
        if free:
            # IPOPT's test of sufficient progress in its free mode: the KKT error below all but
            # KKT_REDUCTION of one of the last KKT_REFS; else its monotone mode from here on
            kkt = max(err_d, err_p, comp_max / s_d)
            if len(refs) == KKT_REFS and not any(kkt <= KKT_REDUCTION * r for r in refs):
                free = False
                mu_bar = max(floor, mu)
            refs = [*refs[1 - KKT_REFS:], kkt]
        t = time.perf_counter()
        with np.errstate(over="ignore", divide="ignore"):
            zs = z / s
        if not np.all(np.isfinite(zs)):
            return _result(x, "slacks underflowed", it, f, evaluate, t_fact, (s, z))
        try:
            factor, delta = _factor(nlp, H, row, zs, delta_last)
        except FloatingPointError:
            return _result(x, "Newton matrix indefinite", it, f, evaluate, t_fact, (s, z))
        delta_last = delta or delta_last

        def direction(target: float, corr: np.ndarray | None, tau: float, correctors: int = 0,
                      factor=factor, rp=rp, rd=rd, s=s, z=z, zs=zs):
            # s dz + z ds = target - s z - corr (corr: Mehrotra's second-order term)
            return clib.ipm_direction(factor, nlp.start, nlp.vals, row, sign, s, z, zs, rp, rd,
                                      target, corr, tau, correctors)

        kinds: list[tuple[str, float, np.ndarray | None]] = []
        if free:
            _, _, ds_a, dz_a, ap, ad = direction(0.0, None, 1.0)
            mu_aff = float(((s + ap * ds_a) * (z + ad * dz_a)).mean()) if z.size else 0.0
            target = max(floor, mu * (mu_aff / mu) ** 3 if mu > 0 else 0.0)
            kinds.append(("corrected", target, ds_a * dz_a))
            mu_bar = max(floor, mu)   # the monotone rule's start if this step is rejected
        else:
            # IPOPT's monotone rule: a smaller mu once the barrier problem is solved to
            # kappa_eps mu
            while (mu_bar > floor and max(err_d, err_p, float(np.abs(comp - mu_bar).max(
                    initial=0.0)) / s_d) <= KAPPA_EPS * mu_bar):
                mu_bar = max(floor, min(KAPPA_MU * mu_bar, mu_bar**THETA_MU))
            target = mu_bar
        kinds.append(("plain", mu_bar, None))
        t_fact += time.perf_counter() - t
        r1 = float(np.abs(rp).sum())
        for kind, target, corr in kinds:
            tau = max(TAU_MIN, 1.0 - target)
            t = time.perf_counter()
            dx, Adx, ds, dz, ap, ad = direction(target, corr, tau,
                                                CORRECTORS if kind == "corrected" else 0)
            t_fact += time.perf_counter() - t
            nu = max(nu, 1.1 * float(np.abs(z + dz).max(initial=0.0)))
            phi0 = _merit(f, s, r1, target, nu)
            slope = float(g @ dx) - target * float((ds / s).sum()) - nu * r1
            for _ in range(1 if kind == "corrected" else BACKTRACKS):
                xt = x + ap * dx
                ft, gt, Ht = evaluate(xt)
                st = s + ap * ds
                if not np.isfinite(ft):
                    ap /= 2
                    continue
                # IPOPT's comparison: equal within the round-off of the merit itself
                if (_merit(ft, st, (1 - ap) * r1, target, nu)
                        <= phi0 + ARMIJO * ap * min(slope, 0.0) + ROUNDOFF * abs(phi0)):
                    break
                # Mehrotra's step may also pass on the KKT error (IPOPT's "kkt-error"
                # globalisation of its free mu mode): near the solution the barrier merit
                # of tiny slacks rejects good steps.
                if kind == "corrected" and _kkt_error(
                        nlp, gt, z + ad * dz, st, (1 - ap) * rp, row, sign) <= (
                        KKT_REDUCTION * max(err_d, err_p, comp_max / s_d)):
                    break
                ap /= 2
            else:
                # The merit rejected Mehrotra's step: IPOPT's monotone rule from here on,
                # from the present complementarity (IPOPT's adaptive strategy does the same).
                free = False
                continue
            break
        else:
            return _result(x, "line search failed", it, f, evaluate, t_fact, (s, z))
        x, f, g, H, s, Ax = xt, ft, gt, Ht, st, Ax + ap * Adx
        # IPOPT's safeguard: z within a factor kappa_sigma of target / s
        z = z + ad * dz
        if not free:
            z = np.clip(z, target / (KAPPA_SIGMA * s), KAPPA_SIGMA * target / s)
    return _result(x, "maximum iterations", max_iter, f, evaluate, t_fact, (s, z))


def initial_slacks(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cold start's slacks and multipliers: IPOPT's z = 1, and every slack moved out by
    SLACK_SHIFT times s^T z / sum z, Mehrotra's shift of the starting point: with z = 1 the
    pushed slacks of rows the guess nearly meets (about 1/250 of the mean) cut the first steps
    of the model phase to a few per cent. Over the committed sweep's 32 cases 776 iterations
    against 873 unshifted (0.25: 779, 1.0: 836); the default scenario 9 against 13, 3 kg 29
    against 33, the constrained case 27 against 32 (all without the correctors)."""
    z = np.full_like(s, Z_INIT)
    if not s.size:
        return s, z
    return s + SLACK_SHIFT * float(s @ z) / float(z.sum()), z


def _result(x: np.ndarray, status: str, it: int, f: float, evaluate: _Timed, t_fact: float,
            sz: tuple[np.ndarray, np.ndarray]) -> Result:
    return Result(x, status, status == CONVERGED, it, float(f), evaluate.calls,
                  evaluate.seconds, t_fact, sz)


def _factor(nlp: BandedNLP, H: np.ndarray, row: np.ndarray, zs: np.ndarray,
            delta_last: float) -> tuple[np.ndarray, float]:
    """The band Cholesky factor of H + A^T diag(zs = z / s per row) A + delta I for the first
    delta of IPOPT's sequence that makes it positive definite; and that delta."""
    delta = 0.0
    while True:
        ab = clib.ipm_factor(H, nlp.start, nlp.vals, row, zs, delta)
        if ab is not None:
            return ab, delta
        if delta == 0.0:
            delta = DELTA_FIRST if delta_last == 0.0 else max(DELTA_MIN, delta_last / 3)
        else:
            delta *= 100 if delta_last == 0.0 else 8
        if delta > DELTA_MAX:
            raise FloatingPointError("the Newton matrix stays indefinite")


def _kkt(nlp: BandedNLP, g: np.ndarray, z: np.ndarray, s: np.ndarray, rp: np.ndarray,
         row: np.ndarray, sign: np.ndarray) -> tuple[np.ndarray, float, float, float, float]:
    """What the termination test reads: the dual residual rd (in C, 105 -> 15 us at 3 kg),
    IPOPT's scale s_d, the scaled dual infeasibility, the primal infeasibility and the largest
    complementarity s z."""
    s_d = max(S_MAX, float(z.sum()) / max(z.size, 1)) / S_MAX
    rd = clib.ipm_dual_residual(nlp.start, nlp.vals, row, sign, z, g)
    return (rd, s_d, float(np.abs(rd).max()) / s_d, float(np.abs(rp).max(initial=0.0)),
            float((s * z).max(initial=0.0)))


def _kkt_error(nlp: BandedNLP, g: np.ndarray, z: np.ndarray, s: np.ndarray, rp: np.ndarray,
               row: np.ndarray, sign: np.ndarray) -> float:
    """The termination test's error: dual infeasibility and complementarity scaled by s_d,
    primal infeasibility."""
    _, s_d, err_d, err_p, comp_max = _kkt(nlp, g, z, s, rp, row, sign)
    return max(err_d, err_p, comp_max / s_d)


def _merit(f: float, s: np.ndarray, r1: float, mu: float, nu: float) -> float:
    """The l1 exact-penalty barrier merit f - mu sum log s + nu ||r||_1 (r1 = ||r||_1)."""
    if np.any(s <= 0):
        return np.inf
    return f - mu * float(np.log(s).sum()) + nu * r1
