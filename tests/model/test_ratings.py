"""The torque ratings' certificate of the C searches (ocp/model/c/headscan_ratings.h): its
verdicts against the exact rating rows, and its inputs (the generated pose_screen: one pose for
the ratings', joints' and clearance's certificates) against the functions each of those reads
otherwise."""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest
from conftest import igm_inputs
from hypothesis import given, settings
from hypothesis import strategies as st

from ocp.base.scenario import BRANCHES
from ocp.model import clib
from ocp.model.functions import function
from symbolic.generated import BOUND_NAMES

MARGIN = 1e-9        # [N m] RATING_MARGIN there
DRIVER = clib.HANDWRITTEN.parent.parent.parent / "tests" / "model" / "c" / "ratings_driver.c"
TAU3_MAX = BOUND_NAMES.index("tau3_max")
_D = ctypes.POINTER(ctypes.c_double)
_I = ctypes.POINTER(ctypes.c_int)


@pytest.fixture(scope="module")
def driver():
    """ratings_decided_of(tau, b, counts) of headscan_ratings.h."""
    path = clib.compile_cached(((DRIVER.parent, DRIVER.name),),
                               ((clib.HANDWRITTEN, "headscan_ratings.h"),
                                (clib.HANDWRITTEN, "headscan_joints.h"),
                                (clib.HANDWRITTEN, "headscan_clearance.h"),
                                (clib.GENERATED, "headscan_model.h")),
                               (*clib.CFLAGS, "-shared"), "libratings_driver.so",
                               "the ratings certificate's driver")
    lib = ctypes.CDLL(str(path))
    lib.ratings_decided_of.restype = ctypes.c_int
    lib.ratings_decided_of.argtypes = [_D, _D, _I]
    return lib


def decided(driver, tau: np.ndarray, b: np.ndarray, counts: np.ndarray) -> int:
    tau, b = np.ascontiguousarray(tau, float), np.ascontiguousarray(b, float)
    counts = np.ascontiguousarray(counts, np.intc)
    return driver.ratings_decided_of(clib.ptr(tau), clib.ptr(b),
                                     counts.ctypes.data_as(_I))


torques = st.one_of(st.floats(-1e4, 1e4), st.sampled_from([0.0, -0.0, math.nan]),
                    st.floats(-1e-12, 1e-12))


@st.composite
def rating_cases(draw):
    """Torques, a bound vector whose ratings are drawn anywhere, absent (+inf), or within a
    hair of the torque's magnitude, and which of the three rows count."""
    tau = np.array([draw(torques) for _ in range(3)])
    b = np.zeros(len(BOUND_NAMES))
    for k in range(3):
        b[TAU3_MAX + k] = draw(st.one_of(st.floats(0.0, 1e4), st.just(math.inf),
                                         st.floats(-3e-9, 3e-9).map(
                                             lambda h, t=tau[k]: abs(t) + h)))
    return tau, b, np.array([draw(st.booleans()) for _ in range(3)])


@settings(max_examples=3000, deadline=None)
@given(case=rating_cases())
def test_a_verdict_is_the_exact_rows_with_the_margin_to_spare(driver, case):
    tau, b, counts = case
    verdict = decided(driver, tau, b, counts)
    rows = (np.abs(tau) - b[TAU3_MAX:TAU3_MAX + 3])[counts]
    if verdict > 0:
        assert (rows <= -MARGIN).all(), rows
    elif verdict < 0:
        assert (rows > MARGIN).any(), rows
    if np.isnan(rows).any() and verdict != 0:
        assert verdict < 0 and (rows > MARGIN).any()   # a NaN row never holds


def test_verdicts_are_taken_away_from_the_ratings(driver):
    """Not vacuous: torques at least 1e-6 N m from every counted rating are all decided,
    either way; a row that does not count is never read."""
    rng = np.random.default_rng(7)
    b = np.zeros(len(BOUND_NAMES))
    b[TAU3_MAX:TAU3_MAX + 3] = (12.5, 8.3, 1.0)
    tau = rng.normal(scale=8.0, size=(4000, 3))
    rows = np.abs(tau) - b[TAU3_MAX:TAU3_MAX + 3]
    far = (np.abs(rows) > 1e-6).all(axis=1)
    verdicts = np.array([decided(driver, t, b, np.ones(3)) for t in tau])
    assert (verdicts[far] == np.where((rows[far] > 0).any(axis=1), -1, 1)).all()
    assert (verdicts == 1).sum() > 200 and (verdicts == -1).sum() > 200
    assert decided(driver, np.array([1e9, np.nan, 0.0]), b, np.array([0, 0, 1])) == 1


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), branch=st.sampled_from(BRANCHES))
def test_the_screen_is_each_certificates_own_input(scenario, seed, branch):
    """pose_screen's rows against what each certificate read before: the holding torques at
    the IGM pose (static_torques of igm's pose), the IGM's theta3, theta4 and theta5 through
    atan2 of its s3, c3, s4, c4 and alpha_arm (joint_arguments'), and pose_centres, reachable
    or not (clamped: s4 = 0)."""
    (X, d2, si, sj, p), q = igm_inputs(scenario, seed, branch)
    F = np.random.default_rng(seed).uniform(-30, 30, 3)
    sc = np.array(function("pose_screen")(X, F, d2, si, sj, p)).ravel()
    tau = np.array(function("static_torques")(q[:5], F, p)).ravel()
    np.testing.assert_allclose(sc[:3], tau, rtol=0, atol=1e-9)
    t3, t4 = math.atan2(sc[3], sc[4]), math.atan2(sc[5], sc[6])
    np.testing.assert_allclose([t3, t4, sc[7] - t3 - t4], q[2:5], rtol=0, atol=1e-12)
    centres = np.array(function("pose_centres")(X, d2, si, sj, p)).ravel()
    np.testing.assert_allclose(sc[8:], centres, rtol=0, atol=1e-12)
