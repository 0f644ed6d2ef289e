"""The joint certificate of the C searches (ocp/model/c/headscan_joints.h): its arctangent against
math.atan2, its verdicts against the joint-range rows computed with math.atan2, and its inputs
(the generated joint_arguments) against the IGM's angles."""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest
from conftest import igm_inputs
from hypothesis import example, given, settings
from hypothesis import strategies as st

from ocp.base.scenario import BRANCHES
from ocp.model import clib
from ocp.model.functions import function
from symbolic.generated import BOUND_NAMES

ATAN_ERROR = 1e-5    # [rad] JOINT_ATAN_ERROR there
MARGIN = 1e-9        # [rad] JOINT_MARGIN there
MIN_S4 = 1e-3        # JOINT_MIN_S4 there
DRIVER = clib.HANDWRITTEN.parent.parent.parent / "tests" / "model" / "c" / "joints_driver.c"
THETA3_MIN = BOUND_NAMES.index("theta3_min")
_D = ctypes.POINTER(ctypes.c_double)


@pytest.fixture(scope="module")
def driver():
    """joint_atan2_of(y, x) and joints_decided_of(j, b) of headscan_joints.h."""
    path = clib.compile_cached(((DRIVER.parent, DRIVER.name),),
                               ((clib.HANDWRITTEN, "headscan_joints.h"),
                                (clib.GENERATED, "headscan_model.h")),
                               (*clib.CFLAGS, "-shared"), "libjoints_driver.so",
                               "the joint certificate's driver")
    lib = ctypes.CDLL(str(path))
    lib.joint_atan2_of.restype = ctypes.c_double
    lib.joint_atan2_of.argtypes = [ctypes.c_double] * 2
    lib.joints_decided_of.restype = ctypes.c_int
    lib.joints_decided_of.argtypes = [_D, _D]
    return lib


def decided(driver, j: np.ndarray, b: np.ndarray) -> int:
    j, b = np.ascontiguousarray(j, float), np.ascontiguousarray(b, float)
    return driver.joints_decided_of(clib.ptr(j), clib.ptr(b))


def exact_rows(j: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The joint-range rows as path_residuals forms them, from math.atan2."""
    t3, t4 = math.atan2(j[0], j[1]), math.atan2(j[2], j[3])
    theta = (t3, t4, j[4] - t3 - t4)
    lo, hi = b[THETA3_MIN:THETA3_MIN + 6:2], b[THETA3_MIN + 1:THETA3_MIN + 6:2]
    return np.array([r for k in range(3) for r in (lo[k] - theta[k], theta[k] - hi[k])])


components = st.one_of(st.floats(-1e6, 1e6), st.sampled_from([0.0, -0.0, 1e-300, -1e-300]),
                       st.floats(-1e-12, 1e-12))


@settings(max_examples=2000, deadline=None)
@given(y=components, x=components)
@example(y=-0.0, x=-1.0)      # the branch cut: -pi, as atan2's
@example(y=0.0, x=-1.0)
@example(y=1e-300, x=1e300)
@example(y=5e-324, x=-5e-324)
def test_arctangent_is_atan2_within_a_quarter_of_its_bound(driver, y, x):
    got = driver.joint_atan2_of(y, x)
    if x == 0.0 and y == 0.0:
        assert math.isnan(got)
        return
    assert abs(got - math.atan2(y, x)) <= ATAN_ERROR / 4


def test_arctangent_on_a_dense_octant_and_its_reflections(driver):
    """The polynomial's error on 200,001 points of [0, 1] and in every octant: at most a quarter
    of the bound (its largest, 1.7e-6 at t = 0.877, against 1e-5)."""
    t = np.linspace(0.0, 1.0, 200_001)
    worst = 0.0
    for y, x in ((t, 1.0 + 0 * t), (1.0 + 0 * t, t), (t, -1.0 - 0 * t), (-t, -1.0 - 0 * t),
                 (-1.0 - 0 * t, t), (-t, 1.0 + 0 * t)):
        got = np.array([driver.joint_atan2_of(a, b) for a, b in zip(y[::7], x[::7],
                                                                     strict=True)])
        worst = max(worst, float(np.abs(got - np.arctan2(y[::7], x[::7])).max()))
    assert 1e-7 < worst <= ATAN_ERROR / 4


def test_arctangent_of_what_is_not_finite_is_nan(driver):
    for y, x in ((math.nan, 1.0), (1.0, math.nan), (math.inf, 1.0), (1.0, -math.inf),
                 (0.0, 0.0), (-0.0, -0.0)):
        assert math.isnan(driver.joint_atan2_of(y, x))


ranges = st.tuples(st.floats(-3.5, 3.5), st.floats(0.0, 5.0)).map(lambda a: (a[0], a[0] + a[1]))


@st.composite
def joint_cases(draw):
    """Joint arguments (u3, v3, u4, v4, alpha_arm) and a bound vector whose joint ranges are
    drawn anywhere, absent, or put within a hair of the pose's own angles."""
    j = np.array([draw(components), draw(components), draw(components), draw(components),
                  draw(st.floats(-4.0, 4.0))])
    b = np.zeros(len(BOUND_NAMES))
    for k in range(3):
        lo, hi = draw(st.one_of(ranges, st.just((-math.inf, math.inf))))
        b[THETA3_MIN + 2 * k], b[THETA3_MIN + 2 * k + 1] = lo, hi
    if draw(st.booleans()) and not (j[0] == j[1] == 0 or j[2] == j[3] == 0):
        rows = exact_rows(j, np.r_[np.zeros(THETA3_MIN), np.zeros(6), np.zeros(7)])
        k = draw(st.integers(0, 5))
        hair = draw(st.floats(-3e-5, 3e-5))
        # row k of the zero ranges is -theta (lo) or theta (hi): move that bound onto it
        b[THETA3_MIN + k] = (-rows[k] if k % 2 == 0 else rows[k]) + hair
    return j, b


@settings(max_examples=3000, deadline=None)
@given(case=joint_cases())
def test_a_verdict_is_the_exact_rows_with_the_margin_to_spare(driver, case):
    j, b = case
    verdict = decided(driver, j, b)
    rows = exact_rows(j, b)   # atan2(0, 0) = 0 here as in libm; the certificate's NaN votes not
    if verdict > 0:
        assert (rows <= -MARGIN).all(), rows
    elif verdict < 0:
        assert (rows > MARGIN).any(), rows
    if not abs(j[2]) >= MIN_S4 * math.hypot(j[2], j[3]):
        assert verdict == 0      # near the straight and the folded arm: the exact rows decide


def test_verdicts_are_taken_away_from_the_bounds(driver):
    """Not vacuous: random poses against the default ranges are nearly all decided, either
    way, and NaN is never decided."""
    rng = np.random.default_rng(5)
    b = np.zeros(len(BOUND_NAMES))
    b[THETA3_MIN:THETA3_MIN + 6] = (-1.6, 1.6, -2.6, 2.6, -2.6, 2.6)
    j = np.column_stack([rng.normal(size=(4000, 4)), rng.uniform(-3, 3, 4000)])
    verdicts = np.array([decided(driver, v, b) for v in j])
    rows = np.array([exact_rows(v, b) for v in j])
    bent = np.abs(j[:, 2]) > 2 * MIN_S4 * (np.abs(j[:, 2]) + np.abs(j[:, 3]))
    far = (np.abs(rows).min(axis=1) > 1e-4) & bent
    assert bent.mean() > 0.99
    assert (verdicts[far] != 0).all()
    assert (verdicts == 1).sum() > 500 and (verdicts == -1).sum() > 500
    assert decided(driver, np.array([np.nan, 1.0, 0.5, 0.5, 0.0]), b) == 0


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), branch=st.sampled_from(BRANCHES))
def test_joint_arguments_are_the_igm_angles_before_atan2(scenario, seed, branch):
    """atan2 of the generated joint_arguments is the IGM's theta3 and theta4, and alpha_arm
    less both its theta5, reachable or not (clamped: s4 = 0): multiples of the IGM's (s3, c3)
    and (s4, c4) by positive factors, 2 L2 (u^2 + w^2) and 2 L2 L3."""
    args, q = igm_inputs(scenario, seed, branch)
    j = np.array(function("joint_arguments")(*args)).ravel()
    t3, t4 = math.atan2(j[0], j[1]), math.atan2(j[2], j[3])
    np.testing.assert_allclose([t3, t4, j[4] - t3 - t4], q[2:5], rtol=0, atol=1e-12)
