"""Generated code: reproducible from one command, and the C library equals the CasADi model."""

from __future__ import annotations

import ctypes
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ocp.base.scenario import BRANCHES
from ocp.methods.problem import sample_constraints
from ocp.model import cgrid, clib
from ocp.model.functions import function
from symbolic.codegen import GENERATED, GENERATED_NAMES, SAMPLE_ROWS, derive
from symbolic.generated import BOUND_NAMES, PARAM_NAMES
from symbolic.generated.model import SHAPES


@pytest.mark.slow
def test_regenerating_gives_the_committed_files():
    files = derive()
    assert tuple(files) == GENERATED_NAMES
    for name, text in files.items():
        committed = GENERATED / name
        assert committed.exists(), f"{name} is generated but not committed"
        assert text == committed.read_text(), (
            f"symbolic/generated/{name} differs from a fresh `headscan derive`")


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



#: The split functions' signatures after pre: for each input, "v" a vector, "s" a scalar.
SPLIT_INPUTS = {"igm": "vsssv", "criterion": "vvv", "static_torques": "vvv",
                "path_residuals": "vvsssvv", "pose_centres": "vsssv",
                "joint_arguments": "vsssv", "pose_criterion": "vvsssv", "pose_screen": "vvsssv"}


def _nfixed(name: str) -> int:
    header = (GENERATED / "headscan_model.h").read_text()
    return int(re.search(rf"#define HEADSCAN_{name.upper()}_NFIXED (\d+)", header).group(1))


def _call(fn, kinds: str, args: list, out: np.ndarray, pre: np.ndarray | None = None) -> None:
    conv = [clib.ptr(a) if k == "v" else ctypes.c_double(a)
            for k, a in zip(kinds, args, strict=True)]
    fn(*([clib.ptr(pre)] if pre is not None else []), *conv, clib.ptr(out))


def _split_inputs(name: str, scenario, rng) -> tuple[list, list]:
    """(inputs, what *_fixed gets): the varying inputs (d2; q[1:] for the pose functions)
    replaced by NaN, which *_fixed must not read."""
    p = scenario.robot.params() * rng.uniform(0.8, 1.2, len(PARAM_NAMES))
    X = np.array([rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), rng.uniform(1.0, 2.2),
                  rng.uniform(-1.5, 1.5)])
    F = rng.uniform(-30, 30, 3) * rng.integers(0, 2)
    d2, si, sj = rng.uniform(-0.5, 1.8), rng.choice([-1.0, 1.0]), rng.choice([-1.0, 1.0])
    if name in ("igm", "pose_centres", "joint_arguments"):
        return [X, d2, si, sj, p], [X, np.nan, si, sj, p]
    if name in ("pose_criterion", "pose_screen"):
        return [X, F, d2, si, sj, p], [X, F, np.nan, si, sj, p]
    if name in ("criterion", "static_torques"):
        q = rng.uniform(-3, 3, 5)
        blind = q.copy()
        blind[1:] = np.nan
        return [q, F, p], [blind, F, p]
    b = sample_constraints(scenario, (1, 1)).bounds.copy()
    # the torque rows and the clearance rows each on, or skipped (their blocks apart)
    if rng.integers(0, 2):
        b[BOUND_NAMES.index("tau3_max"):BOUND_NAMES.index("tau5_max") + 1] = (
            rng.uniform(1, 20), rng.uniform(1, 20), rng.uniform(0.5, 5))
    if rng.integers(0, 2):
        b[BOUND_NAMES.index("clearance_min")] = rng.uniform(0, 0.1)
    return [X, F, d2, si, sj, p, b], [X, F, np.nan, si, sj, p, b]


@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), name=st.sampled_from(sorted(SPLIT_INPUTS)))
def test_split_functions_give_the_eval_bit_for_bit_without_reading_the_varying_inputs(
        seed, name, scenario):
    """headscan_<name>_fixed then _at (the grid search's per-sample split, SAMPLE_FIXED)
    equals headscan_<name>_eval exactly, with *_fixed blind to d2 and the pose's q[1:]."""
    lib = cgrid.library()
    rng = np.random.default_rng(seed)
    args, blind = _split_inputs(name, scenario, rng)
    kinds = SPLIT_INPUTS[name]
    n_out = int(np.prod(SHAPES[name]))
    whole, split = np.full(n_out, 7.0), np.full(n_out, -7.0)
    pre = np.full(_nfixed(name), np.nan)
    _call(getattr(lib, f"headscan_{name}_eval"), kinds, args, whole)
    _call(getattr(lib, f"headscan_{name}_fixed"), kinds, blind, pre)
    _call(getattr(lib, f"headscan_{name}_at"), kinds, args, split, pre)
    assert np.array_equal(whole.view(np.int64), split.view(np.int64)), (name, whole, split)
    for subset, rows in SAMPLE_ROWS.get(name, ()):
        alone = np.full(n_out, -9.0)
        _call(getattr(lib, f"headscan_{name}_{subset}_at"), kinds, args, alone, pre)
        rows = list(rows)
        assert np.array_equal(whole[rows].view(np.int64), alone[rows].view(np.int64)), subset
        assert np.all(np.delete(alone, rows) == -9.0), f"{subset} wrote other rows"



@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_torque_rating_rows_are_the_static_torques_at_the_igm_pose(seed, scenario):
    """path_residuals' torque ratings rows (sin and cos of theta3, theta4 of its pose as steps)
    against the IGM and static_torques (the k-form, itself held to Pinocchio) called one after
    the other."""
    rng = np.random.default_rng(seed)
    args, _ = _split_inputs("path_residuals", scenario, rng)
    X, F, d2, si, sj, p, b = args
    b = b.copy()
    b[BOUND_NAMES.index("tau3_max"):BOUND_NAMES.index("tau5_max") + 1] = rng.uniform(0.5, 20, 3)
    rows = np.array(function("path_residuals")(X, F, d2, si, sj, p, b)).ravel()
    q = np.array(function("igm")(X, d2, si, sj, p)).ravel()
    tau = np.array(function("static_torques")(q[:5], F, p)).ravel()
    ratings = b[BOUND_NAMES.index("tau3_max"):BOUND_NAMES.index("tau5_max") + 1]
    np.testing.assert_allclose(rows[9:12], np.abs(tau) - ratings, rtol=0, atol=1e-12)
