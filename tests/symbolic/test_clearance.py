"""The head clearance (symbolic/clearance.py) against a brute-force search of the head's surface.

K = {r <= a, z <= d + b sqrt(1 - r^2/a^2)}; the clearance is the signed distance to its surface
(positive inside). The reference samples the meridian boundary densely (the quarter-ellipse arc
and the wall r = a below z = d), refines every local minimum of the samples on ever finer grids
and takes the sign from the membership test of K. The generated code is reached through
`clearances(q, p, h)`: d2, L1, L2, L3 and the angles put the joint centres O2, O3, O4 at any
three points of one meridian half-plane.
"""

from __future__ import annotations

import ctypes
from dataclasses import replace

import numpy as np
import pytest
from conftest import igm_inputs
from hypothesis import example, given, settings
from hypothesis import strategies as st
from reference import brute_force

from ocp.base.scenario import BRANCHES
from ocp.methods.problem import bound_vector, sample_constraints, sample_groups
from ocp.model import clib
from ocp.model.functions import evaluate, function
from ocp.model.poses import branch_signs
from symbolic.generated import BOUND_NAMES, RESIDUAL_GROUPS

TOL = 1e-9  # [m]; the brute force resolves the distance to about 1e-15 m
ROWS = slice(*RESIDUAL_GROUPS["head clearance"])
CLEARANCE_MIN = BOUND_NAMES.index("clearance_min")
NRESIDUAL = max(end for _, end in RESIDUAL_GROUPS.values())
DEFAULT_HEAD = (1.69, 1.04, 0.845)


# --- joint centres placed at chosen points ---------------------------------------------------

def pose_through(points: list[tuple[float, float]], theta1: float, p0: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(q, p) with O2, O3, O4 at the points (signed radius rho, z) of the half-plane theta1."""
    (r2, z2), (r3, z3), (r4, z4) = points
    p = p0.copy()
    p[0], p[1], p[2] = z2, np.hypot(r3 - r2, z3 - z2), np.hypot(r4 - r3, z4 - z3)
    th3 = np.arctan2(r3 - r2, z3 - z2)
    th34 = np.arctan2(r4 - r3, z4 - z3)
    return np.array([theta1, r2, th3, th34 - th3, 0.3]), p


def joint_centres(q: np.ndarray, p: np.ndarray) -> list[tuple[float, float]]:
    """(r, z) of O2, O3, O4 from frame_origins (3x6 row-major)."""
    o = evaluate("frame_origins", q, p).ravel().reshape(3, 6)
    return [(float(np.hypot(o[0, j], o[1, j])), float(o[2, j])) for j in (2, 3, 4)]


def clearances(q: np.ndarray, p: np.ndarray, head) -> np.ndarray:
    return evaluate("clearances", q, p, np.asarray(head, float)).ravel()


# --- strategies ------------------------------------------------------------------------------

unit = st.floats(0.0, 1.0)
tiny = st.sampled_from([0.0, 1e-15, 1e-12, 1e-9, 1e-6, 1e-3])
signed_tiny = st.builds(lambda e, s, f: s * e * f, tiny, st.sampled_from([-1.0, 1.0]), unit)
heads = st.one_of(
    st.just(DEFAULT_HEAD),
    st.tuples(st.floats(0.1, 10.0), st.floats(0.1, 10.0), st.floats(-10.0, 10.0)),
    st.builds(lambda a, k, d: (a, a * k, d), st.floats(0.5, 3.0),
              st.sampled_from([1.0, 0.999, 1.001, 0.5, 2.0, 0.01, 100.0]), st.floats(-2.0, 2.0)),
)


@st.composite
def meridian_points(draw, head) -> tuple[float, float]:
    """(u, v) = (r, z - d) in units of the head, from one of the awkward families."""
    a, b, _ = head
    kind = draw(st.sampled_from(["box", "axis", "corner", "surface", "below", "outside",
                                 "major axis", "cusp"]))
    if kind == "box":
        return draw(unit) * 2 * a, (2 * draw(unit) - 1) * 2 * b
    if kind == "axis":
        return abs(draw(signed_tiny)) * a, (2 * draw(unit) - 1) * 2 * b
    if kind == "corner":
        return a * (1 + draw(signed_tiny)), b * draw(signed_tiny)
    if kind == "surface":
        phi = draw(st.floats(0.0, np.pi / 2))
        n = np.array([np.cos(phi) / a, np.sin(phi) / b])
        n /= np.linalg.norm(n)
        eps = draw(signed_tiny) * max(a, b)
        return (max(0.0, a * np.cos(phi) + eps * n[0]), b * np.sin(phi) + eps * n[1])
    if kind == "below":
        return draw(unit) * 2 * a, -draw(unit) * 3 * b
    if kind == "outside":
        return a * (1 + 2 * draw(unit)), (2 * draw(unit) - 1) * 2 * b
    if kind == "major axis":  # v = 0 within the evolute, where the nearest point is off-axis
        return draw(unit) * 1.2 * a, b * draw(signed_tiny)
    # near the cusps of the evolute, ((a^2 - b^2)/a, 0) or (0, (b^2 - a^2)/b)
    if a > b:
        return (a * a - b * b) / a + a * draw(signed_tiny), b * draw(signed_tiny)
    return abs(a * draw(signed_tiny)), (b * b - a * a) / b + b * draw(signed_tiny)


@st.composite
def placed(draw):
    head = draw(heads)
    pts = [draw(meridian_points(head)) for _ in range(3)]
    signs = draw(st.tuples(*[st.sampled_from([-1.0, 1.0])] * 3))
    points = [(s * u, v + head[2]) for s, (u, v) in zip(signs, pts, strict=True)]
    return head, points, draw(st.floats(-np.pi, np.pi))


# --- the clearance against the brute force ---------------------------------------------------

@pytest.mark.parametrize("point, expected", [
    ((0.0, 0.845), 1.04),                   # the centre: the top of the cap (b < a)
    ((0.0, 0.845 + 0.52), 0.52),            # on the axis
    ((0.0, 0.845 - 0.01), 1.05),            # below d near the axis: the cap, not the wall
    ((1.69, 0.845), 0.0),                   # the corner
    ((1.69, -3.0), 0.0),                    # on the wall
    ((1.5, -3.0), 0.19),                    # below d: the wall
    ((1.79, -1.0), -0.1),                   # outside the wall
    ((0.0, 0.845 + 1.04 + 0.2), -0.2),      # above the top
    ((1.69 + 0.3, 0.845), -0.3),            # outside, level with the corner
])
def test_known_values(scenario, point, expected):
    q, p = pose_through([point] * 3, 0.4, scenario.robot.params())
    np.testing.assert_allclose(clearances(q, p, DEFAULT_HEAD), expected, atol=1e-12)


@settings(max_examples=400, deadline=None)
@given(placed())
@example(((1.0, 1.001, 0.0), [(-3.1708989951348633e-81, 0.001999000999000697), (-0.0, -2.002),
                              (-0.0, -2.002)], 0.0))  # drawn in CI: the evolute's cusp
def test_clearance_equals_brute_force(scenario, case):
    head, points, theta1 = case
    q, p = pose_through(points, theta1, scenario.robot.params())
    got = clearances(q, p, head)
    ref = [brute_force(r, z, head) for r, z in joint_centres(q, p)]
    np.testing.assert_allclose(got, ref, rtol=0, atol=TOL)


@pytest.mark.parametrize("head", [(1.0, 1.001, 0.0), (1.0, 1.00001, 0.0), (1.0, 0.999, 0.0)])
def test_clearance_at_the_evolute_cusp_off_the_axis_by_a_hair(scenario, head):
    """The point CI's property test drew: exactly at the cusp of the evolute, (b^2 - a^2) / b
    on the axis (or (a^2 - b^2) / a on the major axis), a tiny distance off it. The iteration
    alone was 2e-5 m off there for a = 1, b = 1.001; symbolic/clearance.py's FLAT."""
    a, b, d = head
    for off in 10.0 ** -np.arange(100.0, 4.0, -3.7):
        point = (off * a, (b * b - a * a) / b + d) if a < b else ((a * a - b * b) / a, off * b + d)
        q, p = pose_through([point] * 3, 0.3, scenario.robot.params())
        ref = [brute_force(r, z, head) for r, z in joint_centres(q, p)]
        np.testing.assert_allclose(clearances(q, p, head), ref, rtol=0, atol=TOL)


def test_clearances_equal_brute_force_at_random_poses(scenario):
    """Joint centres of random poses of the default robot (lengths varied by 20 %)."""
    rng = np.random.default_rng(12)
    p0 = scenario.robot.params()
    head = (scenario.head.a, scenario.head.b, scenario.head.d)
    for _ in range(300):
        q = np.array([rng.uniform(-np.pi, np.pi), rng.uniform(-0.3, 1.8), rng.uniform(-1.6, 1.6),
                      rng.uniform(-2.6, 2.6), rng.uniform(-2.6, 2.6)])
        p = p0.copy()
        p[:4] *= rng.uniform(0.8, 1.2, 4)
        ref = [brute_force(r, z, head) for r, z in joint_centres(q, p)]
        np.testing.assert_allclose(clearances(q, p, head), ref, rtol=0, atol=TOL)

angles = st.floats(-4.0, 4.0)


@settings(max_examples=300, deadline=None)
@given(st.tuples(angles, st.floats(-0.5, 2.0), angles, angles, angles),
       st.lists(st.floats(0.5, 1.5), min_size=4, max_size=4))
def test_joint_centres_are_the_frame_origins_in_the_meridian_plane(scenario, q, scale):
    """joint_centres (the certificate's inputs in C) against frame_origins' (hypot(x, y), z)."""
    q = np.array(q)
    p = scenario.robot.params().copy()
    p[:4] *= scale
    got = evaluate("joint_centres", q, p).ravel().reshape(3, 2)
    np.testing.assert_allclose(got, joint_centres(q, p), rtol=0, atol=1e-14)


@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), branch=st.sampled_from(BRANCHES))
def test_pose_centres_are_the_frame_origins_at_the_igm_pose(scenario, seed, branch):
    """pose_centres (the certificate's inputs in the searches: the IGM's s3, c3, s4, c4
    normalised) against frame_origins at the IGM's pose, reachable or not (clamped: s4 = 0)."""
    args, q = igm_inputs(scenario, seed, branch)
    got = np.array(function("pose_centres")(*args)).ravel().reshape(3, 2)
    np.testing.assert_allclose(got, joint_centres(q[:5], args[-1]), rtol=0, atol=1e-12)



def test_clearance_is_finite_and_silent_everywhere(scenario):
    """No NaN, no overflow and no NumPy warning, for wild poses and extreme heads."""
    rng = np.random.default_rng(13)
    q = rng.uniform(-10, 10, (5, 100_000))
    q[1] *= 10
    p = scenario.robot.params()
    with np.errstate(divide="raise", over="raise", invalid="raise"):
        for head in ((1.69, 1.04, 0.845), (0.1, 10, -10), (10, 0.1, 10), (1, 1, 0), (1, 1, 1.2)):
            assert np.isfinite(evaluate("clearances", q, p, np.array(head))).all()
        q0 = np.zeros((5, 1))  # O2 on the axis at L1: the flat case, u = 0
        assert np.isfinite(evaluate("clearances", q0, p, np.array([1.0, 2.0, 1.2]))).all()


# --- the per-sample group --------------------------------------------------------------------

def random_samples(rng, n: int, half: float, z: tuple[float, float],
                   d2: tuple[float, float]):
    """n uniform tasks (x, y, alpha in +-half, z in z), forces in +-30 N and d2 in d2."""
    X = np.stack([rng.uniform(-half, half, n), rng.uniform(-half, half, n),
                  rng.uniform(*z, n), rng.uniform(-half, half, n)])
    return X, rng.uniform(-30, 30, (3, n)), rng.uniform(*d2, n)


def _residuals(X, F, d2, branch, p, b):
    si, sj = branch_signs(branch)
    return evaluate("path_residuals", X, F, d2[None], np.array([si]), np.array([sj]), p, b)


@pytest.mark.parametrize("branch", BRANCHES)
def test_group_rows_are_the_clearances_at_the_igm_pose(scenario, branch):
    X, F, d2 = random_samples(np.random.default_rng(14), 5000, 1.5, (1.0, 2.2), (-0.5, 1.8))
    p = scenario.robot.params()
    b = bound_vector(scenario)
    b[CLEARANCE_MIN] = 0.05
    si, sj = branch_signs(branch)
    Q = evaluate("igm", X, d2[None], np.array([si]), np.array([sj]), p)[:5]
    expected = 0.05 - evaluate("clearances", Q, p, b[-3:])
    np.testing.assert_allclose(_residuals(X, F, d2, branch, p, b)[ROWS], expected, rtol=0,
                               atol=1e-12)


def test_no_limit_leaves_every_other_row_and_the_valid_set_as_they_were(scenario):
    """clearance_min = -inf: the group's rows are -inf (valid everywhere, also in C), and the
    other rows do not depend on the new bounds."""
    X, F, d2 = random_samples(np.random.default_rng(15), 20000, 2.0, (0.0, 3.0), (-1.0, 2.0))
    p = scenario.robot.params()
    b = bound_vector(scenario)
    assert b[CLEARANCE_MIN] == -np.inf
    assert "head clearance" not in [g.name for g in sample_groups(b)]
    r = _residuals(X, F, d2, (1, 1), p, b)
    assert (r[ROWS] == -np.inf).all()
    other = b.copy()
    other[CLEARANCE_MIN:] = [0.3, 2.0, 0.5, 0.1]
    r2 = _residuals(X, F, d2, (1, 1), p, other)
    np.testing.assert_array_equal(r2[:ROWS.start], r[:ROWS.start])


def test_limit_given_makes_the_group_bind(scenario):
    limited = replace(scenario, limits=replace(scenario.limits, head_clearance=0.05))
    b = bound_vector(limited)
    assert b[CLEARANCE_MIN] == 0.05
    assert list(b[-3:]) == [scenario.head.a, scenario.head.b, scenario.head.d]
    group = next(g for g in sample_groups(b) if g.name == "head clearance")
    assert group.rows == RESIDUAL_GROUPS["head clearance"] and group.unit == "m"
    # A clearance no pose can keep: no d2 of a sample is valid.
    b[CLEARANCE_MIN] = 10.0
    sc = sample_constraints(limited, (1, 2))
    sc = replace(sc, bounds=b, groups=sample_groups(b))
    X = np.array([0.7, 0.0, 1.6, 0.3])
    F = np.array([0.0, 0.0, -20.0])
    assert not sc.valid(X[:, None], F[:, None], np.linspace(0.0, 1.5, 301)).any()
    assert sc.intervals(X, F) == []


def test_casadi_equals_numpy(scenario):
    """CasADi never skips the group (m.skip is False there): same rows, -inf without a limit."""
    rng = np.random.default_rng(17)
    p = scenario.robot.params()
    for clearance_min in (0.03, -np.inf):
        b = bound_vector(scenario)
        b[CLEARANCE_MIN] = clearance_min
        for _ in range(100):
            q = rng.uniform(-3, 3, 5)
            np.testing.assert_allclose(np.array(function("clearances")(q, p, b[-3:])).ravel(),
                                       clearances(q, p, b[-3:]), rtol=0, atol=1e-14)
            X = np.array([rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), rng.uniform(1.0, 2.2),
                          rng.uniform(-1.5, 1.5)])
            F = rng.uniform(-30, 30, 3)
            d2 = rng.uniform(-0.5, 1.8)
            got = np.array(function("path_residuals")(X, F, d2, 1, 1, p, b)).ravel()[ROWS]
            ref = _residuals(X, F, np.array([d2]), (1, 1), p, b)[ROWS].ravel()
            np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)


# --- C equals NumPy --------------------------------------------------------------------------

@pytest.mark.parametrize("clearance_min", [0.02, -np.inf])
def test_c_clearances_and_residuals_equal_numpy(scenario, clearance_min):
    lib = clib.library()
    D = ctypes.POINTER(ctypes.c_double)
    cl = lib.headscan_clearances_eval
    cl.restype, cl.argtypes = None, [D, D, D, D]
    pr = lib.headscan_path_residuals_eval
    pr.restype = None
    pr.argtypes = [D, D, ctypes.c_double, ctypes.c_double, ctypes.c_double, D, D, D]
    rng = np.random.default_rng(16)
    p = scenario.robot.params()
    b = bound_vector(scenario)
    b[CLEARANCE_MIN] = clearance_min
    for _ in range(1000):
        q = rng.uniform(-3, 3, 5)
        head = np.array([rng.uniform(0.1, 3), rng.uniform(0.1, 3), rng.uniform(-1, 2)])
        out = np.zeros(3)
        cl(clib.ptr(q), clib.ptr(p), clib.ptr(head), clib.ptr(out))
        np.testing.assert_allclose(out, clearances(q, p, head), rtol=0, atol=1e-12)
        X = np.array([rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), rng.uniform(1.0, 2.2),
                      rng.uniform(-1.5, 1.5)])
        F = rng.uniform(-30, 30, 3)
        d2 = rng.uniform(-0.5, 1.8)
        r = np.zeros(NRESIDUAL)
        pr(clib.ptr(X), clib.ptr(F), d2, 1.0, -1.0, clib.ptr(p), clib.ptr(b), clib.ptr(r))
        np.testing.assert_allclose(r[ROWS], _residuals(X, F, np.array([d2]), (1, 2), p, b)
                                   [ROWS].ravel(), rtol=0, atol=1e-12)


# --- the certificate of the C searches (ocp/model/c/headscan_clearance.h) ---------------------

CERTIFICATE_MARGIN = 1e-9  # [m] CLEARANCE_MARGIN there
DRIVER = clib.HANDWRITTEN.parent.parent.parent / "tests" / "model" / "c" / "clearance_driver.c"


@pytest.fixture(scope="module")
def certificate():
    """clearance_side(u, v, a, b, h) of headscan_clearance.h: 1 surely at least h from the
    surface, -1 surely less, 0 undecided."""
    path = clib.compile_cached(((DRIVER.parent, DRIVER.name),),
                               ((clib.HANDWRITTEN, "headscan_clearance.h"),
                                (clib.GENERATED, "headscan_model.h")),
                               (*clib.CFLAGS, "-shared"), "libclearance_driver.so",
                               "the clearance certificate's driver")
    fn = ctypes.CDLL(str(path)).clearance_side_of
    fn.restype = ctypes.c_int
    fn.argtypes = [ctypes.c_double] * 5
    return fn


@settings(max_examples=600, deadline=None)
@given(st.data())
def test_certificate_never_contradicts_the_brute_force(certificate, data):
    """A decided side holds with the margin to spare, for every head shape and the awkward
    points of the clearance's own tests, the limit drawn anywhere or at the point's clearance
    within a hair."""
    head = data.draw(heads)
    a, b, d = head
    u, v = data.draw(meridian_points(head))
    ref = brute_force(u, v + d, head)
    h = data.draw(st.one_of(st.floats(0.0, 1.0),
                            st.builds(lambda e: max(0.0, ref + e), signed_tiny)))
    side = certificate(u, v, a, b, h)
    if side > 0:
        assert ref >= h + CERTIFICATE_MARGIN - TOL / 100
    elif side < 0:
        assert ref < h - CERTIFICATE_MARGIN + TOL / 100


@pytest.mark.parametrize("u", [7.130635095377657e-162, 1e-160, 1e-200, 5e-324, 1e-154])
@pytest.mark.parametrize("v", [-0.0, 0.0, -1e-170])
def test_certificate_near_the_centre_of_a_sphere(certificate, u, v):
    """At the centre of a = b = 1, d = 0 (clearance 1), within 1e-154 of the axis and z = d,
    where the squared gradient underflows: never "surely less" than 1 or 1 - 1e-9 (hypothesis
    found u = 7.1e-162, v = -0.0, h = 1 declared nearer)."""
    for h in (1.0, 1.0 - CERTIFICATE_MARGIN, 1.0 - 2 * CERTIFICATE_MARGIN):
        assert certificate(u, v, 1.0, 1.0, h) >= 0
    assert certificate(u, v, 1.0, 1.0, 1.0 + 2 * CERTIFICATE_MARGIN) <= 0


def test_certificate_decides_away_from_the_limit(certificate):
    """Not vacuous: on the default head, points at least 1 mm inside or beyond the 0.08 m
    limit, uniform over the cap and the wall below it, are nearly all decided (the wrist's
    positions in the clearance OCP: 99 % of the DP grid, 99 % of the interval windows)."""
    a, b, d = DEFAULT_HEAD
    rng = np.random.default_rng(21)
    u, v = rng.uniform(0, a, 4000), rng.uniform(-1.0, b, 4000)
    ref = np.array([brute_force(x, y + d, DEFAULT_HEAD) for x, y in zip(u, v, strict=True)])
    side = np.array([certificate(x, y, a, b, 0.08) for x, y in zip(u, v, strict=True)])
    far = np.abs(ref - 0.08) > 1e-3
    assert (side[far & (ref > 0.08)] == 1).mean() > 0.99
    assert (side[far & (ref < 0.08)] == -1).mean() > 0.99
    assert certificate(0.0, 0.0, a, b, 0.08) == 1                  # the centre
    assert certificate(0.0, b - 0.01, a, b, 0.08) == -1            # 1 cm under the top
    assert certificate(a - 0.01, -0.5, a, b, 0.08) == -1           # 1 cm from the wall
    assert certificate(np.nan, 0.0, a, b, 0.08) == 0
