"""Generated code: reproducible from one command, and the C library equals the CasADi model."""

from __future__ import annotations

import numpy as np
import pytest

from ocp.base.scenario import BRANCHES
from ocp.model import clib
from ocp.model.functions import function
from symbolic.codegen import GENERATED, derive


@pytest.mark.slow
def test_regenerating_gives_the_committed_files(tmp_path):
    written = derive(tmp_path)
    assert written
    for path in written:
        committed = GENERATED / path.name
        assert committed.exists(), f"{path.name} is generated but not committed"
        assert path.read_text() == committed.read_text(), (
            f"symbolic/generated/{path.name} differs from a fresh `headscan derive`")


@pytest.fixture(scope="module")
def lib():
    return clib.library()


def _c(lib, name, n_out, *args):
    out = np.zeros(n_out)
    conv = [clib.ptr(np.ascontiguousarray(a, float)) if isinstance(a, np.ndarray) else a
            for a in args]
    rc = getattr(lib, name)(*conv, clib.ptr(out))
    return rc, out


def test_c_equals_casadi_at_random_inputs(lib, scenario):
    rng = np.random.default_rng(3)
    p0 = scenario.robot.params()
    for _ in range(2000):
        q = rng.uniform(-3, 3, 5)
        F = rng.uniform(-30, 30, 3)
        p = p0 * rng.uniform(0.8, 1.2, p0.size)
        p[-1] = rng.uniform(0, 5)
        for name, ref, n, args in (
            ("headscan_dgm", "dgm", 4, (q, p)),
            ("headscan_jacobian", "jacobian", 20, (q, p)),
            ("headscan_static_torques", "static_torques", 3, (q, F, p)),
            ("headscan_criterion_gradient", "criterion_gradient", 5, (q, F, p)),
        ):
            _, got = _c(lib, name, n, *args)
            expected = np.array(function(ref)(*args)).ravel()  # row-major, as C
            scale = np.abs(expected).max()
            np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12 * scale)


def test_c_igm_equals_casadi_and_leaves_q_untouched_when_unreachable(lib, scenario):
    rng = np.random.default_rng(4)
    p = scenario.robot.params()
    igm = function("igm")
    reached = 0
    for _ in range(2000):
        X = np.array([rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), rng.uniform(1.0, 2.2),
                      rng.uniform(-1.5, 1.5)])
        d2 = rng.uniform(-0.5, 1.8)
        for i, j in BRANCHES:
            q = np.full(5, 7.0)
            rc = lib.headscan_igm(clib.ptr(X), d2, i, j, clib.ptr(p), clib.ptr(q))
            ref = np.array(igm(X, d2, 1 if i == 1 else -1, 1 if j == 1 else -1, p)).ravel()
            if abs(ref[5]) <= 1:
                reached += 1
                assert rc == 0
                np.testing.assert_allclose(q, ref[:5], rtol=1e-12, atol=1e-12)
            else:
                assert rc == 1
                assert np.all(q == 7.0)
    assert reached > 1000
    q = np.full(5, 7.0)
    assert lib.headscan_igm(clib.ptr(X), 0.5, 3, 1, clib.ptr(p), clib.ptr(q)) == -1


def test_c_pointwise_step_is_eq26(lib, scenario):
    """The C step against eq. 26 written out with NumPy's pseudo-inverse."""
    rng = np.random.default_rng(5)
    p = scenario.robot.params()
    for _ in range(500):
        q = rng.uniform(-2, 2, 5)
        q[3] = rng.choice([-1, 1]) * rng.uniform(0.2, 2.5)
        Xd = np.array(function("dgm")(q, p)).ravel() + rng.normal(0, 0.01, 4)
        F = rng.uniform(-20, 20, 3)
        K, k0 = 0.7, 1e-3
        rc, got = _c(lib, "headscan_pointwise_step", 5, q, Xd, F, p, K, k0)
        assert rc == 0
        J = np.array(function("jacobian")(q, p))
        Jp = np.linalg.pinv(J)
        dw = -np.array(function("criterion_gradient")(q, F, p)).ravel()
        X = np.array(function("dgm")(q, p)).ravel()
        expected = q + Jp @ (K * (Xd - X)) + (np.eye(5) - Jp @ J) @ (k0 * dw)
        np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-12)

