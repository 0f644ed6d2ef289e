"""The banded interior point against independent references: the band linear algebra against
NumPy's dense Cholesky and eigenvalues, the row format against dense matrices, and the solver
against IPOPT (through CasADi) on random banded QPs and on the spline NLP itself."""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ocp.base.scenario import load
from ocp.methods import optimal
from ocp.methods.optimal import interior, solvers
from ocp.methods.optimal.guess import initial_guess
from ocp.methods.optimal.spline import Spline
from ocp.methods.problem import statement
from ocp.model import clib
from ocp.task.planner import plan
from tests.conftest import SHORT


def dense_band(ab: np.ndarray) -> np.ndarray:
    """The symmetric matrix of a lower band stored by rows, element by element: the
    reference for interior.dense."""
    n, w = ab.shape
    kd = w - 1
    M = np.zeros((n, n))
    for j in range(n):
        for i in range(max(0, j - kd), j + 1):
            M[j, i] = M[i, j] = ab[j, kd - (j - i)]
    return M


def test_dense_matches_the_element_loop():
    ab = np.random.default_rng(2).normal(size=(9, 4))
    np.testing.assert_array_equal(interior.dense(ab), dense_band(ab))


def dense_rows(start: np.ndarray, vals: np.ndarray, n: int) -> np.ndarray:
    """The dense A (R, n) of rows in band_rows' format, row by row."""
    A = np.zeros((start.size, n))
    for r in range(start.size):
        A[r, start[r]:start[r] + vals.shape[1]] = vals[r]
    return A


def random_rows(rng: np.random.Generator, n: int, kd: int, rows: int):
    start = rng.integers(0, n - kd, rows).astype(np.intc)
    vals = rng.normal(size=(rows, kd + 1))
    return start, vals, dense_rows(start, vals, n)


@settings(max_examples=60, deadline=None)
@given(n=st.integers(4, 40), kd=st.integers(1, 3), rows=st.integers(0, 60),
       shift=st.floats(-3.0, 3.0), seed=st.integers(0, 2**31 - 1))
def test_band_cholesky_matches_numpy(n, kd, rows, shift, seed):
    """Factor and solve against the dense solve; a matrix that is not positive definite (by
    NumPy's eigenvalues) is refused."""
    rng = np.random.default_rng(seed)
    ab = np.zeros((n, kd + 1))
    ab[:, :kd] = rng.normal(scale=0.3, size=(n, kd))
    ab[:, kd] = 1.0 + shift
    start, vals, A = random_rows(rng, n, kd, rows)
    sigma = rng.random(rows)
    expect = dense_band(ab) + A.T @ np.diag(sigma) @ A
    clib.band_add_rows(ab, start, vals, sigma)
    np.testing.assert_allclose(dense_band(ab), expect, atol=1e-12)
    b = rng.normal(size=n)
    eig = np.linalg.eigvalsh(expect)
    fac = ab.copy()
    ok = clib.band_factor(fac)
    scale = max(1.0, np.abs(eig).max())
    if eig.min() > 1e-8 * scale:
        assert ok
        ref = np.linalg.solve(expect, b)
        np.testing.assert_allclose(clib.band_backsolve(fac, b), ref, rtol=1e-7,
                                   atol=1e-9 * np.abs(ref).max())
    elif eig.min() < -1e-8 * scale:
        assert not ok


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 30), kd=st.integers(1, 3), seed=st.integers(0, 2**31 - 1))
def test_band_times_is_the_dense_product(n, kd, seed):
    rng = np.random.default_rng(seed)
    ab, x = rng.normal(size=(n, kd + 1)), rng.normal(size=n)
    np.testing.assert_allclose(interior.band_times(ab, x), dense_band(ab) @ x, atol=1e-12)


def test_band_add_rows_is_a_t_sigma_a():
    rng = np.random.default_rng(3)
    start, vals, A = random_rows(rng, 30, 3, 80)
    sigma = rng.random(80)
    ab = np.zeros((30, 4))
    clib.band_add_rows(ab, start, vals, sigma)
    np.testing.assert_allclose(dense_band(ab), A.T @ np.diag(sigma) @ A, atol=1e-12)
    with pytest.raises(ValueError, match="first column"):
        clib.band_add_rows(ab, np.array([27], np.intc), vals[:1], sigma[:1])


def spline_like_rows(rng: np.random.Generator, n: int, kd: int, groups: int, rows: int):
    """Groups of rows as the spline NLP orders them: in each, a start that stays or moves on
    by one column from row to row, with now and then a jump, and some zero weights."""
    parts = []
    for _ in range(groups):
        steps = rng.choice([0, 1, 1, 2, 5], size=rows)
        parts.append(np.minimum(np.cumsum(steps) + rng.integers(0, 3), n - kd - 1))
    start = np.concatenate(parts).astype(np.intc)
    vals = rng.normal(size=(start.size, kd + 1))
    vals[rng.random(vals.shape) < 0.1] = 0.0
    sigma = rng.random(start.size)
    sigma[rng.random(start.size) < 0.1] = 0.0
    return start, vals, sigma


def add_rows_in_order(ab: np.ndarray, start: np.ndarray, vals: np.ndarray,
                      sigma: np.ndarray) -> np.ndarray:
    """headscan_ocp_band_add_rows' sums element by element, each term in the rows' order."""
    out, kd = ab.copy(), ab.shape[1] - 1
    for r, s0 in enumerate(start):
        for a in range(kd + 1):
            sa = sigma[r] * vals[r, a]
            for b in range(a + 1):
                if sigma[r] != 0.0 and sa != 0.0:
                    out[s0 + a, kd - (a - b)] += sa * vals[r, b]
    return out


def backsolve_in_order(L: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """headscan_ocp_band_backsolve's two sweeps element by element."""
    n, kd = L.shape[0], L.shape[1] - 1
    x = [float(v) for v in rhs]
    for j in range(n):
        acc = x[j]
        for k in range(max(0, j - kd), j):
            acc -= L[j, kd - (j - k)] * x[k]
        x[j] = acc / L[j, kd]
    for j in range(n - 1, -1, -1):
        acc = x[j]
        for k in range(j + 1, min(j + kd, n - 1) + 1):
            acc -= L[k, kd - (k - j)] * x[k]
        x[j] = acc / L[j, kd]
    return np.array(x)


@settings(max_examples=60, deadline=None)
@given(n=st.integers(4, 40), kd=st.integers(1, 3), groups=st.integers(1, 4),
       rows=st.integers(1, 30), seed=st.integers(0, 2**31 - 1))
def test_band_kernels_add_in_the_order_of_the_rows(n, kd, groups, rows, seed):
    """The band kernels bit for bit against their element loops, on rows ordered as the
    spline's (kd = 3 holds a window of them in registers) and on the rows reversed: each
    entry's terms in the same order, so the optimiser's results do not depend on how the
    kernels keep their sums."""
    rng = np.random.default_rng(seed)
    start, vals, sigma = spline_like_rows(rng, n, kd, groups, rows)
    for order in (slice(None), slice(None, None, -1)):
        ab = np.zeros((n, kd + 1))
        ab[:, kd] = 1.0 + rng.random(n)
        ab[:, :kd] = rng.normal(scale=0.1, size=(n, kd))
        expect = add_rows_in_order(ab, start[order], vals[order], sigma[order])
        clib.band_add_rows(ab, np.ascontiguousarray(start[order]),
                           np.ascontiguousarray(vals[order]), np.ascontiguousarray(sigma[order]))
        np.testing.assert_array_equal(ab, expect)
        if clib.band_factor(ab):
            b = rng.normal(size=n)
            np.testing.assert_array_equal(clib.band_backsolve(ab, b), backsolve_in_order(ab, b))


def test_direction_adds_in_the_order_of_the_rows():
    """The direction's A^T product (kd = 3: a window of rows in registers) bit for bit against
    the element loop: with no correctors, dx solves L L^T dx = -rd + A^T (per row: sum of
    sign q) with q = (target - corr) / s - z - zs rp per side."""
    _, start, vals, _, row, sign, s, z, zs, rp, rd, L = newton_case(11, n=40, rows=25,
                                                                     layout="spline")
    R, kd = start.size, vals.shape[1] - 1
    target, corr = 0.3, np.random.default_rng(12).normal(scale=0.1, size=row.size)
    dx = clib.ipm_direction(L, start, vals, row, sign, s, z, zs, rp, rd, target, corr, 0.99)[0]
    work = [0.0] * R
    for i in range(row.size):
        work[row[i]] += sign[i] * ((target - corr[i]) / s[i] - z[i] - zs[i] * rp[i])
    rhs = [-float(v) for v in rd]
    for i in range(R):
        for a in range(kd + 1):
            rhs[start[i] + a] += vals[i, a] * work[i]
    np.testing.assert_array_equal(dx, backsolve_in_order(L, np.array(rhs)))


@settings(max_examples=40, deadline=None)
@given(n=st.integers(4, 40), kd=st.integers(1, 3), groups=st.integers(1, 4),
       rows=st.integers(1, 30), seed=st.integers(0, 2**31 - 1))
def test_dual_residual_is_numpys(n, kd, groups, rows, seed):
    """The interior point's dual residual in C bit for bit against g - A^T bincount(row,
    sign z), and A^T against the dense product."""
    rng = np.random.default_rng(seed)
    start, vals, _ = spline_like_rows(rng, n, kd, groups, rows)
    R = start.size
    A = dense_rows(start, vals, n)
    keep = rng.random(2 * R) < 0.8                     # some rows with one side only
    row = np.r_[np.arange(R), np.arange(R)][keep].astype(np.intc)
    sign = np.r_[np.ones(R), -np.ones(R)][keep]
    z, g = rng.random(row.size), rng.normal(size=n)
    nlp = interior.BandedNLP(n, start, vals, np.zeros(R), np.ones(R), (), lambda x: None)
    y = np.bincount(row, weights=sign * z, minlength=R)
    rd = clib.ipm_dual_residual(start, vals, row, sign, z, g)
    np.testing.assert_array_equal(rd, g - nlp.rows_t(y))
    np.testing.assert_allclose(rd, g - A.T @ y, atol=1e-12)


def newton_case(seed: int, n: int = 25, kd: int = 3, rows: int = 40, layout: str = "random"):
    """A random barrier Newton system: H (band, positive definite), rows A (at random starts,
    or "spline": three groups of spline_like_rows of ``rows`` each), sides on both bounds of
    every row with slacks s and multipliers z spread over decades, residuals rp and rd, and
    ipm_factor's factor of it."""
    rng = np.random.default_rng(seed)
    if layout == "spline":
        start, vals, _ = spline_like_rows(rng, n, kd, 3, rows)
        A = dense_rows(start, vals, n)
    else:
        start, vals, A = random_rows(rng, n, kd, rows)
    R = start.size
    H = np.zeros((n, kd + 1))
    H[:, :kd] = rng.normal(scale=0.2, size=(n, kd))
    H[:, kd] = 2.0 + rng.random(n)
    row = np.r_[np.arange(R), np.arange(R)].astype(np.intc)
    sign = np.r_[np.ones(R), -np.ones(R)]
    s, z = 10.0 ** rng.uniform(-4, 0, 2 * R), 10.0 ** rng.uniform(-4, 0, 2 * R)
    rp, rd = rng.normal(scale=1e-2, size=2 * R), rng.normal(size=n)
    zs = z / s
    L = clib.ipm_factor(H, start, vals, row, zs, 0.0)
    return H, start, vals, A, row, sign, s, z, zs, rp, rd, L


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), correctors=st.integers(0, 3))
def test_direction_solves_the_newton_equations(seed, correctors):
    """ipm_direction against the dense Newton equations: the primal rows ds = sign A dx + rp
    and the dual rows H dx - A^T (sign dz per row) = -rd hold with or without Gondzio's
    correctors, which change only the complementarity rows s dz + z ds = target - s z - corr;
    the correctors' steps are at least the plain ones, and the steps to the boundary are the
    largest <= 1 that keep s and z above (1 - tau) of themselves."""
    H, start, vals, A, row, sign, s, z, zs, rp, rd, L = newton_case(seed)
    target, tau = 0.5 * float((s * z).mean()), 0.99
    corr = np.random.default_rng(seed + 1).normal(scale=target, size=s.size)
    plain = clib.ipm_direction(L, start, vals, row, sign, s, z, zs, rp, rd, target, corr, tau)
    dx, Adx, ds, dz, ap, ad = clib.ipm_direction(L, start, vals, row, sign, s, z, zs, rp, rd,
                                                 target, corr, tau, correctors)
    Hd = dense_band(H)
    np.testing.assert_allclose(Adx, A @ dx, atol=1e-12)
    np.testing.assert_allclose(ds, sign * (A @ dx)[row] + rp, atol=1e-12)
    dual = Hd @ dx - A.T @ np.bincount(row, sign * dz, minlength=A.shape[0])
    np.testing.assert_allclose(dual, -rd, atol=1e-8 * (1 + np.abs(dz).max()))
    comp = target - s * z - (s * dz + z * ds)
    if correctors == 0:
        np.testing.assert_allclose(comp, corr, atol=1e-9 * (1 + np.abs(z / s).max()))
        assert (ap, ad) == plain[4:]
    assert min(ap, ad) >= min(plain[4], plain[5])
    for v, dv, a in ((s, ds, ap), (z, dz, ad)):
        assert np.all(v + a * dv >= (1 - tau) * v * (1 - 1e-12))
        if a < 1:  # one side stops it there
            assert np.isclose((v + a * dv - (1 - tau) * v).min() / v[np.argmin(
                (v + a * dv - (1 - tau) * v) / v)], 0.0, atol=1e-9)


SPECIAL = (0.0, -0.0, np.inf, -np.inf, np.nan, 1e-300, 1e300, -1.0)


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal bit for bit, signed zeros told apart; a NaN matches any NaN."""
    a, b = np.atleast_1d(np.asarray(a, float)), np.atleast_1d(np.asarray(b, float))
    nan = np.isnan(a) & np.isnan(b)
    return bool(np.array_equal(a.view(np.uint64)[~nan], b.view(np.uint64)[~nan])
                and np.array_equal(np.isnan(a), np.isnan(b)))


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), rows=st.integers(1, 23), correctors=st.integers(0, 3),
       with_corr=st.booleans(), specials=st.integers(0, 6), tau=st.sampled_from([0.99, 0.5]))
def test_direction_side_loops_four_at_a_time_are_the_scalar_ones(seed, rows, correctors,
                                                                 with_corr, specials, tau):
    """The direction's side loops four sides at a time (AVX2) and one at a time give the same
    bits (dx, A dx, ds, dz and both steps), with and without Mehrotra's term and Gondzio's
    correctors, on side counts that leave a tail of one to three, and with NaN, +-inf, +-0,
    1e+-300 and negative values among the slacks, multipliers and residuals."""
    _, start, vals, _, row, sign, s, z, zs, rp, rd, L = newton_case(seed, rows=rows)
    rng = np.random.default_rng(seed + 7)
    keep = np.sort(rng.choice(row.size, size=max(1, row.size - int(rng.integers(0, 4))),
                              replace=False))
    row, sign, s, z, rp = (np.ascontiguousarray(v[keep]) for v in (row, sign, s, z, rp))
    if specials:  # a row of zeros with rp = 0 on its sides: ds = 0 exactly, no step bound
        vals = vals.copy()
        vals[row[0]] = 0.0
        rp[row == row[0]] = 0.0
    for v in (s, z, rp)[:specials % 3 + 1] if specials else ():
        at = rng.choice(v.size, size=min(v.size, specials), replace=False)
        v[at] = rng.choice(SPECIAL, size=at.size)
    with np.errstate(all="ignore"):
        zs = z / s
        sz = np.abs(s * z)
    sz = sz[np.isfinite(sz)]
    target = 0.5 * float(sz.mean()) if specials and sz.size else 0.3
    corr = rng.normal(scale=0.1, size=s.size) if with_corr else None
    args = (L, start, vals, row, sign, s, z, zs, rp, rd, target, corr, tau, correctors)
    with clib.ipm_scalar_sides() as four:
        if not four:
            pytest.skip("no AVX2 here: the side loops run one side at a time only")
        one = clib.ipm_direction(*args)
    many = clib.ipm_direction(*args)
    for a, b in zip(many, one, strict=True):
        assert same_bits(a, b)


@pytest.mark.parametrize("eps", [1e-16, 1e-14, 1e-13, 5e-13])
@pytest.mark.parametrize("sign_s", [1.0, -1.0])
def test_direction_steps_are_the_least_quotient_in_either_loop(eps, sign_s):
    """Sides whose quotients -tau s / ds differ by eps relative, of either sign (negative
    slacks: a step below 0), in one lane and in different lanes: both loops return the least
    quotient, as NumPy takes it over every side with ds < 0 (and 1); a multiplier of -0 on one
    side and +0 on another, both with dz < 0, gives the dual step +0 in both."""
    _, start, vals, _, row, sign, s, z, zs, rp, rd, L = newton_case(1)
    tau, target = 0.5, 0.3
    corr = np.full(s.size, target)     # (target - corr) / s = 0: ds does not depend on s
    ds = clib.ipm_direction(L, start, vals, row, sign, s, z, zs, rp, rd, target, corr, tau)[2]
    neg = np.flatnonzero(ds < 0)
    lane = next(i for i in neg if i + 4 in neg)             # sides i and i + 4: one lane
    other = next(j for j in neg if j > lane + 4 and (j - lane) % 4)  # another lane
    tied = [lane, lane + 4, other]
    s = s.copy()
    # the least where a lane holds one already: a test too strict there keeps the lane's
    s[tied] = sign_s * -ds[tied] * np.array([1.0, 1 + 2 * eps, 1 + eps]) / tau
    args = (L, start, vals, row, sign, s, z, zs, rp, rd, target, corr, tau)
    with clib.ipm_scalar_sides() as four:
        one = clib.ipm_direction(*args)
    many = clib.ipm_direction(*args)
    neg = one[2] < 0
    assert one[4] == min(1.0, float((-tau * s[neg] / one[2][neg]).min()))
    if not four:
        pytest.skip("no AVX2 here: the side loops run one side at a time only")
    assert same_bits(many[4], one[4]) and same_bits(many[5], one[5])
    # dz = target / s - z at sides with zs = 0: below 0 for a target below 0, and the
    # quotients -tau z / dz there are -0 (z = -0) and +0 (z = +0), in different lanes
    z, zs = z.copy(), zs.copy()
    z[1], z[4], zs[[1, 4]] = -0.0, 0.0, 0.0
    args = (L, start, vals, row, sign, np.abs(s), z, zs, rp, rd, -1e-3, None, 0.99)
    with clib.ipm_scalar_sides():
        one = clib.ipm_direction(*args)
    many = clib.ipm_direction(*args)
    assert one[3][1] < 0 and one[3][4] < 0
    assert same_bits(one[5], 0.0) and same_bits(many[5], 0.0)


def test_band_rows_and_products_match_dense():
    rng = np.random.default_rng(5)
    n, R = 25, 40
    width = rng.integers(1, 5, R)
    first = rng.integers(0, n - width + 1)
    rows = np.concatenate([np.full(w, r) for r, w in enumerate(width)])
    cols = np.concatenate([np.arange(f, f + w) for f, w in zip(first, width, strict=True)])
    vals = rng.normal(size=rows.size)
    A = np.zeros((R, n))
    np.add.at(A, (rows, cols), vals)
    start, bvals = interior.band_rows(rows, cols, vals, R, n, 3)
    nlp = interior.BandedNLP(n, start, bvals, np.zeros(R), np.ones(R), (), lambda x: None)
    x, y = rng.normal(size=n), rng.normal(size=R)
    np.testing.assert_allclose(nlp.rows(x), A @ x, atol=1e-12)
    np.testing.assert_allclose(nlp.rows_t(y), A.T @ y, atol=1e-12)
    with pytest.raises(ValueError, match="consecutive"):
        interior.band_rows(np.array([0, 0]), np.array([0, 4]), np.ones(2), 1, n, 3)


def ipopt_qp(Q: np.ndarray, c: np.ndarray, A: np.ndarray, lo: np.ndarray, hi: np.ndarray,
             x0: np.ndarray) -> tuple[np.ndarray, float]:
    """The same QP by IPOPT, the reference."""
    x = ca.SX.sym("x", c.size)
    f = 0.5 * ca.mtimes([x.T, ca.DM(Q), x]) + ca.dot(ca.DM(c), x)
    solver = ca.nlpsol("qp", "ipopt", {"x": x, "f": f, "g": ca.mtimes(ca.DM(A), x)},
                       {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                        "ipopt.tol": 1e-10, "ipopt.bound_relax_factor": 0.0,
                        "ipopt.constr_viol_tol": 1e-10})
    res = solver(x0=x0, lbg=lo, ubg=hi)
    assert solver.stats()["success"]
    return np.array(res["x"]).ravel(), float(res["f"])


def random_qp(n: int, rows: int, seed: int, curvature: float = 0.1, width: float = 1.0):
    """A random banded QP, strictly convex (its least eigenvalue ``curvature``; negative: not
    convex), with random two-sided rows around a known point (up to ``width`` away), and an
    infeasible start: (nlp, x0, Q, c, A, lo, hi)."""
    rng = np.random.default_rng(seed)
    kd = 3
    ab = np.zeros((n, kd + 1))
    ab[:, :kd] = rng.normal(scale=0.2, size=(n, kd))
    ab[:, kd] = 2.0
    Q = dense_band(ab)
    Q += (curvature - np.linalg.eigvalsh(Q).min()) * np.eye(n)
    band = ab.copy()
    band[:, kd] = np.diag(Q)
    c = rng.normal(size=n)
    start, vals, A = random_rows(rng, n, kd, rows)
    centre = rng.normal(size=n)            # the rows hold around a known point, so feasible
    Ac = A @ centre
    lo, hi = Ac - width * rng.random(rows) - 0.01, Ac + width * rng.random(rows) + 0.01
    nlp = interior.BandedNLP(n, start, vals, lo, hi, (),
                             lambda x: (0.5 * x @ Q @ x + c @ x, Q @ x + c, band))
    return nlp, centre + 3 * rng.normal(size=n), Q, c, A, lo, hi


@settings(max_examples=25, deadline=None)
@given(n=st.integers(5, 30), rows=st.integers(1, 40), seed=st.integers(0, 2**31 - 1),
       strategy=st.sampled_from(["mehrotra", "monotone"]))
def test_banded_qp_matches_ipopt(n, rows, seed, strategy):
    """Random strictly convex banded QPs with random two-sided rows, from an infeasible start:
    the same optimum as IPOPT's."""
    nlp, x0, Q, c, A, lo, hi = random_qp(n, rows, seed)
    res = interior.solve(nlp, x0, tol=1e-10, strategy=strategy)
    assert res.success, res.status
    x_ref, f_ref = ipopt_qp(Q, c, A, lo, hi, x0)
    # Both stop at tol = 1e-10 on the scaled complementarity, a duality gap of that order per
    # row side.
    assert res.objective == pytest.approx(f_ref, rel=1e-8, abs=1e-8)
    np.testing.assert_allclose(res.x, x_ref, atol=1e-4)
    Ax = A @ res.x
    assert np.all(Ax >= lo - 1e-9) and np.all(Ax <= hi + 1e-9)


# derandomize: the same cases every run; two floating-point loops that may round a test
# either way are compared (the stress runs behind the tolerances are in the docstrings)
@settings(max_examples=40, deadline=None, derandomize=True)
@given(n=st.integers(5, 30), rows=st.integers(0, 40), seed=st.integers(0, 2**31 - 1),
       strategy=st.sampled_from(["mehrotra", "monotone"]),
       curvature=st.sampled_from([0.1, 1e-3, -0.05, -1.0]), max_iter=st.integers(1, 3),
       width=st.sampled_from([1.0, 1e9]))
def test_the_loop_in_c_takes_the_numpy_statements_steps(n, rows, seed, strategy, curvature,
                                                        max_iter, width):
    """interior._solve (the loop in C, headscan_ocp_ipm_solve) against _solve_numpy on random
    banded QPs, convex or not (the inertia correction, from a delta or from the last one), with
    rows so wide that the monotone rule's safeguard on z binds or not, over their first
    iterations: the same evaluations and x, and the same status but where the termination test
    falls at the last iterate allowed. The two add their sums in different orders (NumPy
    pairwise), so over a whole solve a termination test can fall one iteration apart (29 of
    3000 random solves): the whole solves are compared below by their optimum (20,000 random
    cases of this test: one
    such status, no other difference, x within 5.3e-12; 8000 more with the curvature -1, whose
    inertia correction runs on from one iteration's delta: none; /work/notes/cvn4.py and
    cvn5.py in the speed issue's notes)."""
    nlp, x0, *_ = random_qp(n, rows, seed, curvature, width)
    args = (nlp, x0, 1e-10, 1e-9, 1e-3, max_iter, strategy)
    a, b = interior._solve(*args), interior._solve_numpy(*args)
    assert (a.iterations, a.evaluations) == (b.iterations, b.evaluations)
    if a.status != b.status:
        # the termination test at the last iterate allowed, on either side by rounding (1 of
        # 20,000 random cases, /work/notes/cvn4.py in the speed issue's notes)
        assert {a.status, b.status} == {"converged", "maximum iterations"}
        assert a.iterations == max_iter
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-9 * max(1.0, np.abs(b.x).max()))


@settings(max_examples=25, deadline=None, derandomize=True)
@given(n=st.integers(5, 30), rows=st.integers(0, 40), seed=st.integers(0, 2**31 - 1),
       strategy=st.sampled_from(["mehrotra", "monotone"]))
def test_the_loop_in_c_reaches_the_numpy_statements_optimum(n, rows, seed, strategy):
    """Whole solves of random convex banded QPs: both converge, to the same x and f (about 1000
    random cases: x within 1.6e-8, /work/notes/cvn2.py in the speed issue's notes)."""
    nlp, x0, *_ = random_qp(n, rows, seed)
    args = (nlp, x0, 1e-10, 1e-9, 1e-3, 500, strategy)
    a, b = interior._solve(*args), interior._solve_numpy(*args)
    assert a.success and b.success, (a.status, b.status)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-6 * max(1.0, np.abs(b.x).max()))
    assert a.objective == pytest.approx(b.objective, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("overrides", [[], ["robot.payload_mass=3"],
                                       ["limits.head_clearance=0.08", "limits.tau3_max=12.5"]])
def test_the_loop_in_c_solves_the_spline_nlp_as_the_statement(overrides):
    """The spline NLP of the short scenario (the model phase, then the NLP): the same
    iterations and evaluations as the NumPy statement, the same coefficients to 1e-9 m."""
    sc = load("environment.toml", [*SHORT, *overrides])
    prob = statement(plan(sc), sc, (1, 2) if overrides[:1] == ["robot.payload_mass=3"] else (1, 1))
    guess = initial_guess(prob).d2
    tr = Spline(prob, guess, prob.valid_intervals(guess))
    a = interior.solve(tr.banded(), tr.x0())
    with interior.numpy_loop():
        b = interior.solve(tr.banded(), tr.x0())
    assert a.success and b.success, (a.status, b.status)
    assert (a.iterations, a.evaluations) == (b.iterations, b.evaluations)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-9)
    assert a.objective == pytest.approx(b.objective, rel=1e-12)


def test_the_loop_in_c_reports_what_stopped_it():
    """A non-finite f at the start and an exception inside evaluate: the statement's status,
    and the exception raised through the C loop."""
    nlp, x0, *_ = random_qp(8, 6, 3)
    bad = replace(nlp, evaluate=lambda x: (np.nan, np.zeros(8), np.zeros((8, 4))))
    args = (x0, 1e-10, 1e-9, 1e-3, 50, "mehrotra")
    c, numpy = interior._solve(bad, *args), interior._solve_numpy(bad, *args)
    assert c.status == numpy.status == "evaluation not finite"
    calls = []

    def failing(x):
        calls.append(x)
        if len(calls) == 3:
            raise RuntimeError("evaluation failed here")
        return nlp.evaluate(x)

    with pytest.raises(RuntimeError, match="failed here"):
        interior._solve(replace(nlp, evaluate=failing), *args)

    def nan_gradient_at_the_second_call() -> interior.BandedNLP:
        calls = []

        def evaluate(x):
            f, g, H = nlp.evaluate(x)
            calls.append(x)
            return (f + 1e3, np.full_like(g, np.nan), H) if len(calls) == 2 else (f, g, H)

        return replace(nlp, evaluate=evaluate)

    # a trial point with a NaN gradient: the KKT test of Mehrotra's step is NaN, so it does
    # not pass (Python's max keeps a NaN in first place, where C's fmax would drop it)
    c, numpy = (impl(nan_gradient_at_the_second_call(), *args)
                for impl in (interior._solve, interior._solve_numpy))
    assert (c.status, c.iterations, c.evaluations) == (
        numpy.status, numpy.iterations, numpy.evaluations)
    assert numpy.success


@pytest.fixture(scope="module")
def spline_problem():
    sc = load("environment.toml", SHORT)
    prob = statement(plan(sc), sc, (1, 1))
    guess = initial_guess(prob)
    return prob, guess, Spline(prob, guess.d2, prob.valid_intervals(guess.d2))


def test_banded_form_is_the_casadi_nlp(spline_problem):
    """The interior point's rows and bounds are IPOPT's: the same matrix and limits."""
    _, _, tr = spline_problem
    nlp, band = tr.nlp, tr.banded()
    m = band.n
    rng = np.random.default_rng(0)
    c = rng.normal(size=m)
    J = ca.Function("J", [nlp.x], [ca.jacobian(nlp.g, nlp.x)])(c)
    Jd = np.array(ca.DM(J))
    A = np.vstack([np.eye(m), Jd])
    y = rng.normal(size=A.shape[0])
    np.testing.assert_allclose(band.rows(c), A @ c, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(band.rows_t(y), A.T @ y, rtol=1e-12, atol=1e-9)
    np.testing.assert_array_equal(band.lo, np.concatenate([nlp.lbx, nlp.lbg]))
    np.testing.assert_array_equal(band.hi, np.concatenate([nlp.ubx, nlp.ubg]))
    # f, its gradient and Hessian band: the CasADi NLP's f and finite differences
    f, g, H = band.evaluate(c)
    assert f == pytest.approx(float(ca.Function("f", [nlp.x], [nlp.f])(c)), rel=1e-12)
    e = np.zeros(m)
    e[m // 2] = 1e-6
    g_fd = (band.evaluate(c + e)[0] - band.evaluate(c - e)[0]) / 2e-6
    assert g[m // 2] == pytest.approx(g_fd, rel=1e-5, abs=1e-6)
    h_fd = (band.evaluate(c + e)[1] - band.evaluate(c - e)[1]) / 2e-6
    Hd = dense_band(H)
    np.testing.assert_allclose(Hd[m // 2], h_fd, rtol=1e-4, atol=1e-5 * np.abs(h_fd).max())


@pytest.mark.parametrize(("strategy", "model_start"), [("mehrotra", True), ("mehrotra", False),
                                                      ("monotone", True)])
def test_interior_and_ipopt_reach_the_same_optimum(spline_problem, strategy, model_start):
    """The spline NLP (nonconvex criterion, infeasible start) by both solvers, with and
    without the model phase: the same objective to 1e-9 relative and the same d2 to 1 um."""
    prob, guess, _ = spline_problem
    opts = {"interior.strategy": strategy, "interior.model_start": model_start}
    a = solvers.solve(prob, guess.d2, opts, solver="interior")
    b = solvers.solve(prob, guess.d2, solver="ipopt")
    assert a.ok and b.ok, (a.status, b.status)
    assert a.info["solver"] == "interior" and b.info["solver"] == "ipopt"
    assert prob.value(a.d2) == pytest.approx(prob.value(b.d2), rel=1e-9)
    np.testing.assert_allclose(a.d2, b.d2, atol=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("overrides", [[], ["robot.payload_mass=3"],
                                       ["limits.head_clearance=0.08", "limits.tau3_max=12.5",
                                        "limits.tau4_max=8.3", "limits.tau5_max=1.0"],
                                       ["robot.L1=1.4", "robot.payload_mass=3"]])
def test_whole_scenarios_agree_with_ipopt(root, overrides):
    """The default scenario, the 3 kg payload and the clearance-and-ratings case (the bench's),
    and the sweep's case whose free mode, at the barrier's floor without IPOPT's test of
    progress, cycled between two points until the iteration limit: "auto" (the interior point)
    and IPOPT give the same branch and objective to 1e-8."""
    sc = load(root / "environment.toml", overrides)
    traj = plan(sc)
    a = optimal.solve(traj, sc)
    b = optimal.solve(traj, replace(sc, ocp=replace(sc.ocp, solver="ipopt")))
    assert a.ok and b.ok, (a.status, b.status)
    assert a.info["solver"] == "interior" and b.info["solver"] == "ipopt"
    assert a.branch == b.branch
    J = statement(traj, sc, a.branch).value
    assert J(a.d2) == pytest.approx(J(b.d2), rel=1e-8)


def test_model_phase_ends_feasible_and_centred(spline_problem):
    """The model phase's point meets every row to 1e-9 with slacks and multipliers near the
    central path of mu0, and is skipped where the Hessian at the guess is indefinite."""
    _, _, tr = spline_problem
    nlp, x0 = tr.banded(), tr.x0()
    _, g0, H0 = nlp.evaluate(x0)
    first = interior.model_phase(nlp, x0, g0, H0, 1e-9, 1e-3)
    assert first is not None and first.success
    Ax = nlp.rows(first.x)
    assert np.all(Ax >= nlp.lo - 1e-9) and np.all(Ax <= nlp.hi + 1e-9)
    s, z = first.sz
    assert np.all(s > 0) and np.all(z > 0)
    # on the central path of mu0 every s z is mu0; stopped within KAPPA_EPS mu0 of it
    assert np.mean(s * z) == pytest.approx(1e-3, rel=0.2)
    assert np.all((s * z >= 0.05e-3) & (s * z <= 20e-3))
    indefinite = H0.copy()
    indefinite[0, -1] = -1.0
    assert interior.model_phase(nlp, x0, g0, indefinite, 1e-9, 1e-3) is None


def test_convex_model_drops_only_the_negative_curvature(spline_problem):
    """The model phase's Hessian: positive semidefinite (NumPy's eigenvalues), the Hessian
    itself where every sample curves upwards, and below it by exactly the negative part."""
    _, _, tr = spline_problem
    nlp, ev = tr.banded(), tr.ev
    rng = np.random.default_rng(4)
    for c in (tr.x0(), tr.x0() + 0.2 * rng.standard_normal(ev.m)):
        _, _, H = nlp.evaluate(c)
        M = nlp.convex_model(c)
        ddc = ev.curvature(c)
        eig = np.linalg.eigvalsh(interior.dense(M))
        assert eig.min() >= -1e-9 * eig.max()
        expected = H - ev.hmap.band(ev.w * np.minimum(ddc, 0.0)) + ev.hmap.g_band
        np.testing.assert_allclose(M, expected, atol=1e-9 * np.abs(H).max())


def test_interior_needs_the_banded_nlp(root):
    from ocp.base.scenario import ScenarioError
    with pytest.raises(ScenarioError, match="solver: \"interior\" needs"):
        load(root / "environment.toml", ['ocp.solver="interior"', 'ocp.objective="peak"',
                                         "limits.tau3_max=12.5", "limits.tau4_max=8.3",
                                         "limits.tau5_max=1.0"])


def test_correctors_lengthen_the_steps_of_a_solve(monkeypatch):
    """On the Newton systems of a solve (the spline NLP's at 3 kg, recorded), Gondzio's
    correctors lengthen the shorter step by at least 1 % on some, and shorten it on none, so
    the property above sees corrected directions too."""
    sc = load("environment.toml", [*SHORT, "robot.payload_mass=3"])
    prob = statement(plan(sc), sc, (1, 2))
    guess = initial_guess(prob).d2
    tr = Spline(prob, guess, prob.valid_intervals(guess))
    calls = []
    real = clib.ipm_direction

    def record(*args):
        if args[-1]:
            calls.append(args)
        return real(*args)

    monkeypatch.setattr(interior.clib, "ipm_direction", record)
    # the NumPy statement of the loop, whose Newton systems pass through clib.ipm_direction
    with interior.numpy_loop():
        assert interior.solve(tr.banded(), tr.x0()).success
    monkeypatch.undo()
    plain = [min(real(*a[:-1], 0)[4:]) for a in calls]
    corrected = [min(real(*a)[4:]) for a in calls]
    assert len(calls) > 5
    assert all(c >= p for c, p in zip(corrected, plain, strict=True))
    assert sum(c >= 1.01 * p for c, p in zip(corrected, plain, strict=True)) >= 3


@settings(max_examples=60, deadline=None)
@given(gmax=st.floats(0.0, 1e12), sign=st.sampled_from([1.0, -1.0]),
       n=st.integers(1, 20), seed=st.integers(0, 2**31 - 1))
def test_objective_scale_is_ipopts_gradient_based_rule(gmax, sign, n, seed):
    """IPOPT's nlp_scaling_method = gradient-based on f: 100 / max|grad f(x0)| where the
    largest gradient entry exceeds 100 (at least nlp_scaling_min_value = 1e-8), else 1."""
    g = np.random.default_rng(seed).uniform(-1.0, 1.0, n) * gmax
    g[n // 2] = sign * gmax
    sigma = interior.objective_scale(g)
    expected = max(1e-8, 100.0 / gmax) if gmax > 100.0 else 1.0
    assert sigma == expected
    assert 0.0 < sigma <= 1.0


@pytest.mark.parametrize("smoothness", [1e5, 1e6])
def test_a_heavy_smoothness_weight_converges_as_with_ipopt(root, smoothness):
    """ocp.smoothness of 1e4 and more (valid up to 1e6): the smoothness term's gradient has
    terms of 1e7 and more, whose rounding alone exceeded the unscaled dual tolerance 1e-8, and
    the interior point stalled at the iteration limit where IPOPT, which scales f, succeeded
    (from 1e4 on the whole inspection, from 1e5 on this short one, which these cases take).
    With IPOPT's scaling both converge to the same optimum: the NLP's objective (the criterion
    and rho times the smoothness) to 1e-10 relative (measured: 2e-14 to 5e-13) and d2 to
    1 um (3e-8 to 1e-7 m); the criterion alone, flat along what the smoothness decides, moved
    up to 1.5e-7."""
    sc = load(root / "environment.toml", [*SHORT, f"ocp.smoothness={smoothness:g}"])
    traj = plan(sc)
    a = optimal.solve(traj, sc)
    b = optimal.solve(traj, replace(sc, ocp=replace(sc.ocp, solver="ipopt")))
    assert a.ok and b.ok, (a.status, b.status)
    assert a.info["solver"] == "interior" and a.info["nlp_iterations"] < 100
    assert a.info["nlp_objective"] == pytest.approx(b.info["nlp_objective"], rel=1e-10)
    np.testing.assert_allclose(a.d2, b.d2, atol=1e-6)


@settings(max_examples=15, deadline=None, derandomize=True)
@given(n=st.integers(5, 30), rows=st.integers(1, 40), seed=st.integers(0, 2**31 - 1))
def test_a_scaled_objective_meets_ipopts_unscaled_tests(n, rows, seed):
    """A random banded QP with f 1e7 times larger: f is scaled by objective_scale (about 1e-5
    here) and the solve still ends where IPOPT's tests on the unscaled problem hold, the
    complementarity of the unscaled multipliers z / sigma within compl_inf_tol (on the scaled
    problem alone it would stop at 1e-8 / sigma, 1e-3), its dual infeasibility within
    dual_inf_tol; the objective returned is f's, unscaled."""
    nlp, x0, _, _, A, _, _ = random_qp(n, rows, seed)
    big = 1e7
    f0 = nlp.evaluate
    heavy = replace(nlp, evaluate=lambda x: tuple(big * v for v in f0(x)))
    sigma = interior.objective_scale(heavy.evaluate(x0)[1])
    assert sigma < 1e-3
    res = interior.solve(heavy, x0)
    assert res.success, res.status
    s, z = res.sz
    assert float((s * z).max(initial=0.0)) / sigma <= interior.COMPL_INF_TOL
    row, sign, _, _ = interior._sides(heavy)
    g = heavy.evaluate(res.x)[1] * sigma
    rd = g - heavy.rows_t(np.bincount(row, weights=sign * z, minlength=A.shape[0]))
    assert float(np.abs(rd).max()) / sigma <= interior.DUAL_INF_TOL
    assert res.objective == pytest.approx(heavy.evaluate(res.x)[0], rel=1e-12)
