"""The B-spline transcription's pieces against independent computations."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ocp.methods.optimal.interior import dense
from ocp.methods.optimal.spline import (
    SplineEvaluator,
    hessian_map,
    quasi_interpolant,
    spline_acceleration_gram,
    spline_basis,
    spline_weights,
)
from ocp.methods.problem import statement
from ocp.task.planner import plan


def bspline_second_derivative(c: np.ndarray, u: np.ndarray) -> np.ndarray:
    """d2ddot * h^2 of the uniform cubic B-spline at parameter u, written out independently."""
    span = np.minimum(np.floor(u).astype(int), c.size - 4)
    x = u - span
    return (c[span] * (1 - x) + c[span + 1] * (3 * x - 2) + c[span + 2] * (1 - 3 * x)
            + c[span + 3] * x)


@settings(max_examples=50, deadline=None)
@given(st.integers(5, 40), st.integers(1, 12), st.integers(0, 2**31))
def test_basis_is_a_partition_of_unity_and_interpolates_constants(m_spans, stride, seed):
    n = m_spans * stride + 1
    t = np.arange(n) * 0.01
    B = np.array(spline_basis(t, stride).full())
    np.testing.assert_allclose(B.sum(axis=1), 1.0, atol=1e-14)
    assert np.all(B >= -1e-15)
    c = np.random.default_rng(seed).normal(size=B.shape[1])
    span, w, m = spline_weights(n, stride)
    assert m == B.shape[1]
    np.testing.assert_allclose(B @ c, sum(w[a] * c[span + a] for a in range(4)), atol=1e-13)


@settings(max_examples=50, deadline=None)
@given(st.integers(6, 30), st.floats(0.05, 0.5), st.integers(0, 2**31))
def test_gram_is_the_integral_of_the_squared_acceleration(m, h, seed):
    c = np.random.default_rng(seed).normal(size=m)
    G = dense(spline_acceleration_gram(m, h))
    # Gauss-Legendre on every span: exact for the (quadratic) integrand.
    xg, wg = np.polynomial.legendre.leggauss(3)
    spans = np.arange(m - 3)
    u = (spans[:, None] + (xg[None, :] + 1) / 2).ravel()
    a = bspline_second_derivative(c, u) / h**2
    integral = np.sum(np.tile(wg / 2, m - 3) * a**2) * h
    assert np.isclose(c @ G @ c, integral, rtol=1e-10)


@settings(max_examples=50, deadline=None)
@given(st.integers(6, 30), st.integers(2, 10), st.integers(0, 2**31))
def test_rate_bounds_hold_on_the_samples(m_spans, stride, seed):
    """Sample differences never exceed the coefficient bounds the NLP constrains."""
    rng = np.random.default_rng(seed)
    dt = 0.01
    n = m_spans * stride + 1
    B = np.array(spline_basis(np.arange(n) * dt, stride).full())
    c = np.cumsum(rng.normal(size=B.shape[1]) * 0.01)
    h = stride * dt
    d2 = B @ c
    v_bound = np.abs(np.diff(c)).max() / h
    a_bound = np.abs(np.diff(c, 2)).max() / h**2
    assert np.abs(np.diff(d2)).max() / dt <= v_bound * (1 + 1e-9)
    assert np.abs(np.diff(d2, 2)).max() / dt**2 <= a_bound * (1 + 1e-9)


def test_hessian_map_equals_dense_product():
    rng = np.random.default_rng(3)
    n, stride = 121, 10
    span, w, m = spline_weights(n, stride)
    B = np.array(spline_basis(np.arange(n) * 0.01, stride).full())
    G = dense(spline_acceleration_gram(m, stride * 0.01))
    hmap = hessian_map(span, w, m, 2 * spline_acceleration_gram(m, stride * 0.01))
    v = rng.normal(size=n)
    import casadi as ca

    expected = B.T @ np.diag(v) @ B + 2 * G
    H = np.array(ca.DM(hmap.S, hmap.nonzeros(v)).full())
    np.testing.assert_allclose(H, np.triu(expected), atol=1e-12)
    np.testing.assert_allclose(dense(hmap.band(v)), expected, atol=1e-12)


def test_evaluator_gradient_and_hessian_by_finite_differences(short_scenario):
    traj = plan(short_scenario)
    ev = SplineEvaluator(statement(traj, short_scenario, (1, 1)), 10)
    d2 = np.full(traj.samples, 0.4)
    c = quasi_interpolant(d2, 10, ev.m) + 0.01 * np.sin(np.arange(ev.m))
    f, g = ev.f_grad(c)
    assert f == ev.f(c)
    eps = 1e-6
    for j in (0, 7, ev.m // 2, ev.m - 1):
        e = np.zeros(ev.m)
        e[j] = eps
        fd = (ev.f(c + e) - ev.f(c - e)) / (2 * eps)
        assert np.isclose(g[j], fd, rtol=1e-6, atol=1e-6)
        gd = (ev.f_grad(c + e)[1] - ev.f_grad(c - e)[1]) / (2 * eps)
        import casadi as ca

        H = np.array(ca.DM(ev.S, ev.hessian_nonzeros(c, 1.0)).full())
        H = H + np.triu(H, 1).T
        np.testing.assert_allclose(H[:, j], gd, rtol=1e-5, atol=1e-4)


def test_split_samples_give_the_unsplit_terms_on_any_thread_count(short_scenario, monkeypatch):
    """clib.spline_terms and clib.windowed_intervals over the samples' chunks: the unsplit
    call's values (sums to rounding), and bit for bit the same on one thread and on two."""
    from ocp.base import parallel
    from ocp.model import clib

    traj = plan(short_scenario)
    prob = statement(traj, short_scenario, (1, 1))
    ev = SplineEvaluator(prob, 10)
    c = quasi_interpolant(np.full(traj.samples, 0.4), 10, ev.m) + 0.01 * np.sin(np.arange(ev.m))
    d2 = ev.d2(c)
    window = (d2 - 0.05, d2 + 0.05)

    def both():
        terms = clib.spline_terms(c, *ev._c_args, ev.X, ev.F, ev.p, ev.si, ev.sj, ev.pre)
        per = prob.per_sample
        spans = clib.windowed_intervals(ev.X, ev.F, d2, per.branch, per.params, per.bounds,
                                        window)
        return terms, spans

    monkeypatch.setattr(parallel, "MIN_SAMPLES", traj.samples + 1)
    (f1, g1, h1, dd1), spans1 = both()
    monkeypatch.setattr(parallel, "MIN_SAMPLES", 0)
    results = {}
    for threads in ("1", "2"):
        monkeypatch.setenv(parallel.ENV, threads)
        results[threads] = both()
    (f, g, h, dd), spans = results["2"]
    assert np.isclose(f, f1, rtol=1e-14, atol=0)
    np.testing.assert_allclose(g, g1, rtol=1e-13, atol=1e-13 * np.abs(g1).max())
    np.testing.assert_allclose(h, h1, rtol=1e-13, atol=1e-13 * np.abs(h1).max())
    np.testing.assert_array_equal(dd, dd1)
    for a, b in zip(spans, spans1, strict=True):
        np.testing.assert_array_equal(a, b)
    (fa, ga, ha, dda), spans_a = results["1"]
    assert fa == f
    for a, b in zip((ga, ha, dda, *spans_a), (g, h, dd, *spans), strict=True):
        np.testing.assert_array_equal(a, b)


def chunk_by_chunk(ev: SplineEvaluator, c: np.ndarray, edges: list[int]
                   ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """The criterion term as headscan_ocp_spline on each chunk, summed here in chunk order."""
    import ctypes

    from ocp.model import clib

    span, bw, w, nnz = ev._c_args
    lib = clib.ocp_stage_batch()
    f, grad, hess, ddc = 0.0, np.zeros(c.size), np.zeros(nnz), []
    for a, b in itertools.pairwise(edges):
        s = slice(a, b)
        terms, d2 = np.empty(3 * (b - a)), np.empty(b - a)
        fk, gk, hk = ctypes.c_double(), np.empty(c.size), np.empty(nnz)
        rc = lib.headscan_ocp_spline(
            b - a, c.size, clib.ptr(c), span[s].ctypes.data_as(clib._I), clib.ptr(bw[s]),
            clib.ptr(w[s]), nnz, clib.ptr(ev.X[s]), clib.ptr(ev.F[s]), clib.ptr(ev.p), ev.si, ev.sj,
            clib.ptr(ev.pre[s]), clib.ptr(terms), clib.ptr(d2), ctypes.byref(fk), clib.ptr(gk),
            clib.ptr(hk))
        assert rc == 0
        if a == 0:
            f, grad, hess = fk.value, gk, hk
        else:
            f, grad, hess = f + fk.value, grad + gk, hess + hk
        ddc.append(terms[2 * (b - a):])
    return f, grad, hess, np.concatenate(ddc)


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**31), st.integers(1, 6), st.sampled_from(["1", "2"]))
def test_chunks_on_threads_are_the_chunks_summed_in_order(short_scenario, seed, chunks,
                                                          threads):
    """clib.spline_terms splits the samples and sums the chunks in C, on threads made there:
    bit for bit the chunks called one by one and summed in order, for any split (empty chunks
    included) and thread count."""
    from ocp.base import parallel
    from ocp.model import clib

    rng = np.random.default_rng(seed)
    traj = plan(short_scenario)
    ev = SplineEvaluator(statement(traj, short_scenario, (1, 2)), 10)
    c = rng.uniform(0.2, 1.2, ev.m)
    edges = [0, *sorted(rng.integers(0, ev.n + 1, chunks - 1).tolist()), ev.n]
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(parallel, "edges", lambda n: edges)
        mp.setenv(parallel.ENV, threads)
        got = clib.spline_terms(c, *ev._c_args, ev.X, ev.F, ev.p, ev.si, ev.sj, ev.pre)
    want = chunk_by_chunk(ev, c, edges)
    assert got[0] == want[0]
    for a, b in zip(got[1:], want[1:], strict=True):
        np.testing.assert_array_equal(a, b)


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 2**31), st.sampled_from(["1", "2"]))
def test_the_bound_terms_are_the_fresh_call_at_every_point(short_scenario, seed, threads):
    """clib.SplineTerms (the inputs' pointers and the scratch made once, for an NLP's many
    evaluations) gives spline_terms' bits at each of several points in turn, its outputs not
    overwritten by the next call, also where the chunks change between calls."""
    from ocp.base import parallel
    from ocp.model import clib

    rng = np.random.default_rng(seed)
    traj = plan(short_scenario)
    ev = SplineEvaluator(statement(traj, short_scenario, (1, 2)), 10)
    bound = clib.SplineTerms(*ev._c_args, ev.X, ev.F, ev.p, ev.si, ev.sj, ev.pre)
    points = [rng.uniform(0.2, 1.2, ev.m) for _ in range(3)]
    fresh = lambda c: clib.spline_terms(c, *ev._c_args, ev.X, ev.F, ev.p, ev.si,  # noqa: E731
                                        ev.sj, ev.pre)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(parallel.ENV, threads)
        got = [bound(c) for c in points]
        want = [fresh(c) for c in points]
        mp.setattr(parallel, "edges", lambda n: [0, n // 3, n // 2, n])
        got.append(bound(points[0]))
        want.append(fresh(points[0]))
    for g, w in zip(got, want, strict=True):
        assert g[0] == w[0]
        for a, b in zip(g[1:], w[1:], strict=True):
            np.testing.assert_array_equal(a, b)


def test_chunks_out_of_order_are_refused(short_scenario, monkeypatch):
    """Edges that do not start at 0, decrease or do not end at the samples' count, or too many
    chunks: -1, a RuntimeError."""
    from ocp.base import parallel
    from ocp.model import clib

    traj = plan(short_scenario)
    ev = SplineEvaluator(statement(traj, short_scenario, (1, 1)), 10)
    c = np.full(ev.m, 0.5)
    n = ev.n
    for edges in ([1, n], [0, n // 2, n // 3, n], [0, *range(1, 66), n], [0, n // 2, n + 1]):
        monkeypatch.setattr(parallel, "edges", lambda n, e=edges: e)
        with pytest.raises(RuntimeError, match="spline_chunks failed with -1"):
            clib.spline_terms(c, *ev._c_args, ev.X, ev.F, ev.p, ev.si, ev.sj, ev.pre)


@settings(max_examples=10, deadline=None)
@given(st.sampled_from([(1, 1), (1, 2), (2, 1), (2, 2)]), st.integers(0, 2**31))
def test_the_split_stage_is_the_whole_stage_bit_for_bit(short_scenario, branch, seed):
    """spline_terms evaluates the stage function in two parts (clib.stage_fixed once per
    sample, the generated _at per NLP point): its second d2 derivative per sample is
    headscan_ocp_all's, evaluated whole through CasADi, bit for bit, at any d2 (unreachable
    ones included), and its criterion sum is the whole function's."""
    import casadi as ca

    from ocp.model import clib

    traj = plan(short_scenario)
    ev = SplineEvaluator(statement(traj, short_scenario, branch), 10)
    c = np.random.default_rng(seed).uniform(0.0, 1.5, ev.m)
    f, _, _, ddc = clib.spline_terms(c, *ev._c_args, ev.X, ev.F, ev.p, ev.si, ev.sj, ev.pre)
    whole = ca.external("headscan_ocp_all", str(clib.ocp_stage_library())).map(ev.n)
    out = whole(ev.d2(c)[None, :], ev.X.T, ev.F.T, ev.p, ev.si, ev.sj)
    c_whole, ddc_whole = (np.array(o.full()).ravel() for o in (out[0], out[2]))
    assert np.array_equal(ddc, ddc_whole, equal_nan=True)
    assert np.isclose(f, float(ev.w @ c_whole), rtol=1e-13, atol=0)


@settings(max_examples=10, deadline=None)
@given(st.sampled_from([(1, 1), (1, 2), (2, 1), (2, 2)]), st.integers(0, 2**31))
def test_the_stage_is_the_criterion_and_its_d2_derivatives(short_scenario, branch, seed):
    """headscan_ocp_all (the joint angles carried by their cosines and sines,
    symbolic/angles.py) against the criterion of the IGM's angles evaluated another way: the
    value in NumPy (libm's atan2, sin and cos), both derivatives by CasADi's AD of the graph
    built with CasADi's own atan2, sin and cos, at reachable d2 (to 1e-12 of each row's
    largest); finite wherever it is not reachable."""
    import casadi as ca

    from ocp.model import clib
    from ocp.model.functions import CASADI_MATH, NUMPY_MATH
    from ocp.model.poses import branch_signs
    from symbolic.generated import model

    traj = plan(short_scenario)
    p = statement(traj, short_scenario, branch).params
    si, sj = branch_signs(branch)
    rng = np.random.default_rng(seed)
    k = rng.integers(0, traj.samples, 400)
    d2 = rng.uniform(-0.5, 2.0, k.size)
    X, F = traj.X[:, k], traj.F[:, k]
    whole = ca.external("headscan_ocp_all", str(clib.ocp_stage_library())).map(k.size)
    got = [np.array(o.full()).ravel() for o in whole(d2[None, :], X, F, p, si, sj)]
    q = model.igm(X, [d2], [si], [sj], p, NUMPY_MATH)
    reach = np.abs(q[5]) < 0.99
    assert 20 <= reach.sum() < k.size   # both kinds of d2 are drawn
    value = model.criterion(q, F, p, NUMPY_MATH)[0]

    a = [ca.SX.sym(n, *s) for n, s in (("d2", (1,)), ("X", (4,)), ("F", (3,)), ("p", (p.size,)),
                                       ("si", (1,)), ("sj", (1,)))]
    qs = ca.vertcat(*model.igm(a[1], [a[0]], [a[4]], [a[5]], a[3], CASADI_MATH))
    c = ca.vertcat(*model.criterion(qs, a[2], a[3], CASADI_MATH))
    dc = ca.gradient(c, a[0])
    ref = ca.Function("ref", a, [c, dc, ca.gradient(dc, a[0])]).map(k.size)
    want = [np.array(o.full()).ravel() for o in ref(d2[None, :], X, F, p, si, sj)]
    want[0] = value
    for g, w in zip(got, want, strict=True):
        scale = np.abs(w[reach]).max()
        np.testing.assert_allclose(g[reach], w[reach], rtol=0, atol=1e-12 * scale)
        assert np.all(np.isfinite(g))


@settings(max_examples=10, deadline=None)
@given(st.sampled_from([(1, 1), (1, 2)]), st.integers(0, 2**31), st.sampled_from(["1", "2"]))
def test_the_criterion_sums_are_numpys_in_the_samples_order(short_scenario, branch, seed,
                                                            threads):
    """spline_terms' gradient B^T (w c') and Hessian band (its run of samples on one span in
    registers) against NumPy's np.add.at of the same terms in the samples' order, on one chunk:
    bit for bit; its value the stage's w-weighted sum."""
    from ocp.base import parallel
    from ocp.model import clib

    traj = plan(short_scenario)
    ev = SplineEvaluator(statement(traj, short_scenario, branch), 10)
    c = np.random.default_rng(seed).uniform(0.2, 1.2, ev.m)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(parallel, "edges", lambda n: [0, n])
        mp.setenv(parallel.ENV, threads)
        f, grad, hess, ddc = clib.spline_terms(c, *ev._c_args, ev.X, ev.F, ev.p, ev.si, ev.sj,
                                               ev.pre)
    val, dc, ddc_ref = clib.stage_samples(ev.d2(c), ev.X, ev.F, ev.p, ev.si, ev.sj, ev.pre)
    np.testing.assert_array_equal(ddc, ddc_ref)
    g_ref = np.zeros(ev.m)
    np.add.at(g_ref, (ev.span[:, None] + np.arange(4)[None, :]).ravel(),
              (ev.bw.T * (ev.w * dc)[:, None]).ravel())
    h_ref = np.zeros(4 * ev.m)
    np.add.at(h_ref, ev.hmap.pos.T.ravel(), (ev.hmap.vals.T * (ev.w * ddc)[:, None]).ravel())
    np.testing.assert_array_equal(grad, g_ref)
    np.testing.assert_array_equal(hess, h_ref)
    assert np.isclose(f, float(ev.w @ val), rtol=1e-13, atol=0)


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 2**31), st.sampled_from([1.0, 0.37, 3e-5]), st.sampled_from(["1", "2"]))
def test_the_native_objective_is_the_terms_and_the_smoothness(short_scenario, seed, sigma,
                                                             threads):
    """clib.SplineNLP (the objective in C, which the interior point's loop calls without
    Python) against its statement: spline_terms plus _smooth in NumPy, all times sigma; the
    gradient and the band bit for bit, the value to the smoothness sum's order (1e-14), and
    the same bits from Python as from the interior point's loop (clib.ipm_solve); its calls
    counted."""
    from ocp.base import parallel
    from ocp.methods.optimal import interior
    from ocp.model import clib

    traj = plan(short_scenario)
    prob = statement(traj, short_scenario, (1, 2))
    ev = SplineEvaluator(prob, 10)
    c = np.random.default_rng(seed).uniform(0.2, 1.2, ev.m)
    native = ev.native.scaled(sigma)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(parallel.ENV, threads)
        f, g, H = native(c)
        ft, gt, Ht, _ = clib.spline_terms(c, *ev._c_args, ev.X, ev.F, ev.p, ev.si, ev.sj,
                                          ev.pre)
    sv, sg = ev._smooth(c)
    np.testing.assert_array_equal(g, sigma * (gt + sg))
    np.testing.assert_array_equal(H, sigma * (Ht + ev.hmap.g_band.ravel()).reshape(ev.m, 4))
    assert np.isclose(f, sigma * (ft + sv), rtol=1e-14, atol=0)
    assert native.counts()[0] == 1
    # the loop's own call at x0: a solve stopped at once (max_iter 0) returns f there
    nlp = interior.scaled(spline_nlp(prob, ev), sigma)
    assert isinstance(nlp.evaluate, clib.SplineNLP)
    out = interior._solve(nlp, c, 1e-8, 1e-9, 1e-3, 0, "mehrotra")
    assert out.objective == f and out.evaluations == 1


def spline_nlp(prob, ev):
    """The banded NLP of ev with no interval rows."""
    from ocp.methods.optimal.spline import banded

    empty = np.zeros(0, dtype=int)
    return banded(prob, ev, empty, (np.zeros(0), np.zeros(0)))


@settings(max_examples=25, deadline=None)
@given(st.integers(4, 40), st.integers(0, 3), st.integers(0, 2**31))
def test_the_native_band_model_is_the_quadratic(n, kd, seed):
    """clib.BandModel (the model phase's quadratic in C) against NumPy: g0 + M d with
    interior.band_times' terms bit for bit, M's band itself, the value g0 d + d M d / 2 to the
    sums' order."""
    from ocp.methods.optimal import interior
    from ocp.model import clib

    rng = np.random.default_rng(seed)
    ab = rng.standard_normal((n, kd + 1))
    x0, g0, x = rng.standard_normal(n), rng.standard_normal(n), rng.standard_normal(n)
    f, g, H = clib.BandModel(x0, g0, ab)(x)
    d = x - x0
    Md = interior.band_times(ab, d)
    np.testing.assert_array_equal(g, g0 + Md)
    np.testing.assert_array_equal(H, ab)
    np.testing.assert_allclose(f, g0 @ d + 0.5 * d @ (interior.dense(ab) @ d), rtol=1e-12,
                               atol=1e-12 * (np.abs(g0 @ d) + np.abs(d) @ np.abs(Md)))


def test_the_native_evaluations_refuse_what_does_not_fit(short_scenario):
    """SplineNLP and BandModel: arrays of the wrong sizes, and a point of the wrong length, are
    a ValueError naming them; so is a native evaluation of another size in ipm_solve."""
    from ocp.methods.optimal import interior
    from ocp.model import clib

    traj = plan(short_scenario)
    ev = SplineEvaluator(statement(traj, short_scenario, (1, 1)), 10)
    with pytest.raises(ValueError, match="tdiag"):
        clib.SplineNLP(ev.terms, ev.m, ev.h**2, ev.h / 6, ev.rho, ev.tdiag[:-1], ev.hmap.g_band)
    with pytest.raises(ValueError, match="g_band"):
        clib.SplineNLP(ev.terms, ev.m, ev.h**2, ev.h / 6, ev.rho, ev.tdiag, ev.hmap.g_band[1:])
    with pytest.raises(ValueError, match=r"x \(3,\)"):
        ev.native(np.zeros(3))
    with pytest.raises(ValueError, match="do not fit the band"):
        clib.BandModel(np.zeros(4), np.zeros(5), np.eye(5, 4))
    with pytest.raises(ValueError, match="x"):
        clib.BandModel(np.zeros(5), np.zeros(5), np.ones((5, 4)))(np.zeros(4))
    nlp = spline_nlp(statement(traj, short_scenario, (1, 1)), ev)
    small = clib.BandModel(np.zeros(5), np.zeros(5), np.ones((5, 4)))
    x0 = np.full(ev.m, 0.5)
    with pytest.raises(ValueError, match="native evaluation is for"):
        interior._solve(replace(nlp, evaluate=small), x0, 1e-8, 1e-9, 1e-3, 5, "mehrotra",
                        at_x0=ev.native(x0))


def test_the_values_kept_for_python_survive_the_loops_calls(short_scenario):
    """SplineNLP.at keeps the last point evaluated from Python, read only: the interior point's
    calls in C at other points between two calls from Python change neither what is kept nor
    the next fresh values (held to a new SplineNLP's)."""
    from ocp.methods.optimal import interior
    from ocp.model import clib

    traj = plan(short_scenario)
    prob = statement(traj, short_scenario, (1, 2))
    ev = SplineEvaluator(prob, 10)
    rng = np.random.default_rng(3)
    p1, p2 = (rng.uniform(0.4, 0.9, ev.m) for _ in range(2))
    f1, g1, H1, d1 = ev.native.at(p1)
    kept = (f1, g1.copy(), H1.copy(), d1.copy())
    with pytest.raises(ValueError, match="read-only"):
        g1[0] = 1.0
    before = ev.native.counts()[0]
    interior._solve(spline_nlp(prob, ev), p2, 1e-8, 1e-9, 1e-3, 3, "mehrotra")
    assert ev.native.counts()[0] > before + 1      # the loop's own calls, in C
    again = ev.native.at(p1)
    assert again[0] == kept[0]
    for a, b in zip(again[1:], kept[1:], strict=True):
        np.testing.assert_array_equal(a, b)
    fresh = clib.SplineNLP(ev.terms, ev.m, ev.h**2, ev.h / 6, ev.rho, ev.tdiag,
                           ev.hmap.g_band).at(p2)
    for a, b in zip(ev.native.at(p2)[1:], fresh[1:], strict=True):
        np.testing.assert_array_equal(a, b)


def test_a_native_evaluation_that_fails_in_the_loop_is_an_error(short_scenario, monkeypatch):
    """Chunks that headscan_ocp_spline_chunks refuses, met inside the interior point's loop
    in C: a RuntimeError, not a status or an answer."""
    from ocp.base import parallel
    from ocp.methods.optimal import interior

    traj = plan(short_scenario)
    prob = statement(traj, short_scenario, (1, 1))
    ev = SplineEvaluator(prob, 10)
    x0 = np.full(ev.m, 0.5)
    at_x0 = ev.native(x0)
    monkeypatch.setattr(parallel, "edges", lambda n: [1, n])
    with pytest.raises(RuntimeError, match="SplineNLP: the evaluation in C failed"):
        interior._solve(spline_nlp(prob, ev), x0, 1e-8, 1e-9, 1e-3, 5, "mehrotra",
                        at_x0=at_x0)


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 60), st.integers(4, 30), st.integers(0, 2**31))
def test_the_band_scatter_is_bincount_bit_for_bit(n, nbins, seed):
    """clib.band_scatter (HessianMap.band's sums in C, runs of one bin in a register) against
    np.bincount of the same (10, n) terms: the same bits, runs and repeats included; a position
    outside the bins is a ValueError."""
    from ocp.model import clib

    rng = np.random.default_rng(seed)
    # runs of equal positions, as a span's samples make, and jumps back and forth
    pos = np.repeat(rng.integers(0, nbins, (10, n)), rng.integers(1, 4, n), axis=1)[:, :n]
    vals, v = rng.standard_normal((10, n)), rng.standard_normal(n)
    want = np.bincount(pos.ravel(), weights=(vals * v[None, :]).ravel(), minlength=nbins)
    np.testing.assert_array_equal(clib.band_scatter(pos, vals, v, nbins), want)
    bad = pos.copy()
    bad[rng.integers(0, 10), rng.integers(0, n)] = nbins
    with pytest.raises(ValueError, match="outside"):
        clib.band_scatter(bad, vals, v, nbins)
