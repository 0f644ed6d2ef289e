"""The OCP's grid work in C (ocp/model/c/headscan_ocp_grid.c, and the stage costs of
headscan_grid.c) against independent evaluations:
the DP's stage costs against the generated NumPy model and the statement's own validity, the DP
path against a brute-force search over every path, and the lazily searched intervals against
the whole-interval search at every sample."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest
from conftest import OUTER, SHORT
from hypothesis import given, settings
from hypothesis import strategies as st

from ocp.analysis import optimum
from ocp.base import parallel
from ocp.base.scenario import BRANCHES, load
from ocp.methods.optimal.guess import (
    _grid,
    _grid_arguments,
    _ratings,
    moved,
    repair,
    stage_costs,
)
from ocp.methods.problem import (
    BOUND_INSET,
    CHECK_TOL,
    INTERVAL_STEP,
    GuessError,
    Intervals,
    statement,
)
from ocp.model import cgrid, clib
from ocp.model.functions import evaluate
from ocp.model.poses import branch_signs, criterion, poses, torques
from ocp.task.planner import plan
from symbolic.generated import BOUND_NAMES, RESIDUAL_GROUPS

CLEARANCE_MIN = BOUND_NAMES.index("clearance_min")
#: [m] beyond the rounding by which the C and NumPy clearance rows differ (5e-16 measured).
ROUNDING_M = 1e-14
CASES = {
    "default": [],
    # Ratings and a clearance: the full residual rows decide validity, not the pose rows.
    "ratings and clearance": ["limits.tau3_max=30", "limits.tau4_max=12", "limits.tau5_max=5",
                              "limits.head_clearance=0.02"],
    # The clearance alone on the outer penetrations, where it binds: the edges are the
    # clearance rows', which the certificate of headscan_clearance.h leaves to the exact rows,
    # beyond them it decides.
    "clearance": [*OUTER, "limits.head_clearance=0.08"],
}


def numpy_costs(prob, k: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """The stage costs from the generated Python model and the statement's validity."""
    traj = prob.traj
    X, F = traj.X[:, k, None], traj.F[:, k, None]
    d2 = np.broadcast_to(grid, (k.size, grid.size))
    Q, _ = poses(X, d2, prob.branch, prob.params)
    if prob.weight("peak"):
        cost = np.abs(torques(Q, F, prob.params) / prob.ratings().reshape(3, 1, 1)).max(axis=0)
    else:
        cost = criterion(Q, F, prob.params)
    return np.where(prob.valid(X, F, d2), cost, np.inf)


@pytest.fixture(scope="module", params=list(CASES))
def problem(request):
    sc = load("environment.toml", [*SHORT, *CASES[request.param]])
    return statement(plan(sc), sc, (1, 1))


def with_objective(problem, objective: str):
    """problem, or for "peak" the short scenario's statement with a peak objective and
    ratings."""
    if objective != "peak":
        return problem
    sc = load("environment.toml", [*SHORT, 'ocp.objective="peak"', "limits.tau3_max=30",
                                   "limits.tau4_max=12", "limits.tau5_max=5"])
    return statement(plan(sc), sc, (1, 1))


@pytest.mark.parametrize("objective", ["criterion", "peak"])
def test_stage_costs_match_the_numpy_model(problem, objective):
    prob = with_objective(problem, objective)
    k = np.arange(0, prob.traj.samples, 7)
    grid = _grid(prob, 0.1)
    cost, dead = stage_costs(prob, k, grid)
    ref = numpy_costs(prob, k, grid)
    assert dead == -1
    assert 0.2 < np.isfinite(ref).mean() < 1.0  # both valid and invalid points are compared
    np.testing.assert_array_equal(np.isfinite(cost), np.isfinite(ref))
    fin = np.isfinite(ref)
    np.testing.assert_allclose(cost[fin], ref[fin], rtol=1e-12, atol=1e-12)


def test_stage_costs_stop_at_the_first_stage_without_a_valid_point(problem):
    """A grid of the d2 invalid at the tightest stage: the C search reports the first stage
    whose row is all infinite in the NumPy evaluation."""
    prob = problem
    k = np.arange(0, prob.traj.samples, 5)
    grid = np.linspace(*prob.stroke, 61)
    ref = numpy_costs(prob, k, grid)
    tightest = int(np.argmin(np.isfinite(ref).sum(axis=1)))
    keep = ~np.isfinite(ref[tightest])
    ref_k = ref[:, keep]
    dead_ref = np.flatnonzero(~np.isfinite(ref_k).any(axis=1))
    assert 0 < dead_ref[0] <= tightest and keep.any()
    cost, dead = stage_costs(prob, k, grid[keep])
    assert dead == dead_ref[0]
    np.testing.assert_allclose(cost[:dead], ref_k[:dead], rtol=1e-12)


@pytest.mark.parametrize("dead_in", [None, 0, 1])
def test_stage_costs_are_the_same_on_one_thread_and_two(problem, monkeypatch, dead_in):
    """The rows in two halves at once (parallel.chunks by a row's G points) against one call:
    the same costs bit for bit, the same first dead stage, inf after it, with that stage in
    neither, the first or the second half."""
    prob = problem
    k = np.arange(0, prob.traj.samples, 5)
    grid = np.linspace(*prob.stroke, 61)
    if dead_in is not None:
        ref = numpy_costs(prob, k, grid)
        tightest = int(np.argmin(np.isfinite(ref).sum(axis=1)))
        grid = grid[~np.isfinite(ref[tightest])]
        k = np.roll(k, (k.size // 4 if dead_in == 0 else 3 * k.size // 4) - tightest)
    halves = parallel.chunks(k.size, cost=grid.size)
    assert len(halves) == 2
    monkeypatch.setenv(parallel.ENV, "1")
    one, dead_one = stage_costs(prob, k, grid)
    monkeypatch.setenv(parallel.ENV, "2")
    two, dead_two = stage_costs(prob, k, grid)
    assert dead_two == dead_one
    if dead_in is None:
        assert dead_one == -1
    else:
        assert halves[dead_in].start <= dead_one < halves[dead_in].stop
        assert np.isinf(two[dead_one + 1:]).all()
    np.testing.assert_array_equal(two, one)


def random_samples(traj, seed: int, count: int, dwell: bool) -> tuple[np.random.Generator,
                                                                     np.ndarray]:
    """A generator from seed and count random sample indices; with dwell, ten in a row the
    same sample (a dwell, which the C searches copy from the sample before)."""
    rng = np.random.default_rng(seed)
    k = rng.choice(traj.samples, count)
    if dwell:
        k[10:20] = k[10]
    return rng, k


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 9), dwell=st.booleans())
def test_first_valid_is_the_numpy_validity_first_true(problem, seed, m, dwell):
    """The repair's C test (cgrid.first_valid) against the statement's NumPy validity at
    random d2, beyond the stroke and NaN included; a run of equal samples (a dwell) keeps each
    sample's own d2."""
    prob, traj = problem, problem.traj
    rng, k = random_samples(traj, seed, 40, dwell)
    lo, hi = prob.stroke
    d2 = rng.uniform(lo - 0.05, hi + 0.05, (k.size, m))
    d2[rng.random(d2.shape) < 0.05] = np.nan
    X, F = traj.X[:, k], traj.F[:, k]
    ok = prob.valid(X[:, :, None], F[:, :, None], d2)
    ref = np.where(ok.any(axis=1), np.argmax(ok, axis=1), -1)
    np.testing.assert_array_equal(prob.per_sample.first_valid(X, F, d2), ref)


def test_first_valid_finds_both_valid_and_invalid_points(problem):
    """The property above sees both outcomes: on a grid over the stroke some samples have
    their first valid point beyond the first grid point, and every sample has one."""
    traj = problem.traj
    d2 = np.broadcast_to(np.linspace(*problem.stroke, 31), (traj.samples, 31))
    first = problem.per_sample.first_valid(traj.X, traj.F, d2)
    assert (first >= 0).all() and (first > 0).any()


def test_first_valid_keeps_to_the_stroke():
    """With a stroke narrower than the valid set, the points outside it are not valid."""
    sc = load("environment.toml", [*SHORT, "limits.d2=[0.5, 0.9]"])
    prob = statement(plan(sc), sc, (1, 1))
    traj = prob.traj
    d2 = np.broadcast_to(np.linspace(0.0, 1.5, 31), (traj.samples, 31))
    ok = prob.valid(traj.X[:, :, None], traj.F[:, :, None], d2)
    ref = np.where(ok.any(axis=1), np.argmax(ok, axis=1), -1)
    assert (d2[np.arange(traj.samples), ref] >= 0.5).all() and (ref > 0).all()
    np.testing.assert_array_equal(prob.per_sample.first_valid(traj.X, traj.F, d2), ref)


def brute_force(cost: np.ndarray, reach: int, bottleneck: bool) -> tuple[float, int]:
    """(least path cost, -1), or (inf, first stage no path reaches), over every path."""
    S, G = cost.shape
    for s in range(1, S + 1):
        best = min((max if bottleneck else sum)(cost[t, p[t]] for t in range(s))
                   for p in itertools.product(range(G), repeat=s)
                   if all(abs(p[t + 1] - p[t]) <= reach for t in range(s - 1)))
        if not np.isfinite(best):
            return np.inf, s - 1
    return best, -1


@settings(max_examples=150, deadline=None)
@given(S=st.integers(1, 4), G=st.integers(1, 5), reach=st.integers(1, 2),
       bottleneck=st.booleans(), seed=st.integers(0, 2**32 - 1),
       holes=st.floats(0.0, 0.7))
def test_dp_path_is_the_cheapest_path(S, G, reach, bottleneck, seed, holes):
    rng = np.random.default_rng(seed)
    cost = rng.uniform(0, 10, (S, G)).round(1)  # ties happen
    cost[rng.uniform(size=(S, G)) < holes] = np.inf
    path, stuck = clib.dp_path(cost, reach, bottleneck)
    best, stuck_ref = brute_force(cost, reach, bottleneck)
    assert stuck == stuck_ref
    if stuck_ref < 0:
        assert np.all(np.abs(np.diff(path)) <= reach)
        along = cost[np.arange(S), path]
        assert (along.max() if bottleneck else along.sum()) == pytest.approx(best, abs=1e-12)


def ties_first_step(cost: np.ndarray, reach: int, bottleneck: bool) -> np.ndarray | int:
    """headscan_ocp_dp_path's rule stated in Python: each point's predecessor the cheapest
    within reach, a tie to the step tried first (d = -reach, ..., reach; src = g - d), the last
    stage's cheapest point the first; the path, or the first stage no path reaches."""
    S, G = cost.shape
    V = cost[0].copy()
    if not np.isfinite(V).any():
        return 0
    back = np.zeros((S, G), dtype=int)
    for s in range(1, S):
        best = np.full(G, np.inf)
        for g in range(G):
            for d in range(-reach, reach + 1):
                if 0 <= g - d < G and V[g - d] < best[g]:
                    best[g], back[s, g] = V[g - d], g - d
        V = np.maximum(cost[s], best) if bottleneck else cost[s] + best
        if not np.isfinite(V).any():
            return s
    path = [int(np.argmin(V))]
    for s in range(S - 1, 0, -1):
        path.append(int(back[s, path[-1]]))
    return np.array(path[::-1])


@settings(max_examples=100, deadline=None)
@given(S=st.integers(1, 12), G=st.integers(1, 12), reach=st.integers(0, 14),
       bottleneck=st.booleans(), seed=st.integers(0, 2**32 - 1),
       holes=st.floats(0.0, 0.6))
def test_dp_path_breaks_ties_by_the_first_step(S, G, reach, bottleneck, seed, holes):
    # costs of a few values, so that most choices tie: the path itself is the rule's
    rng = np.random.default_rng(seed)
    cost = rng.integers(0, 3, (S, G)).astype(float)
    cost[rng.uniform(size=(S, G)) < holes] = np.inf
    path, stuck = clib.dp_path(cost, reach, bottleneck)
    ref = ties_first_step(cost, reach, bottleneck)
    if isinstance(ref, int):
        assert stuck == ref
    else:
        assert stuck == -1
        np.testing.assert_array_equal(path, ref)


def whole_grid_path(prob, k: np.ndarray, grid: np.ndarray, reach: int
                    ) -> tuple[np.ndarray, np.ndarray | None, int, int]:
    """The DP on the whole grid's stage costs (grid_costs, then dp_path): (cost, path or
    None, the first stage no path reaches, the first stage without a valid point)."""
    cost, dead = stage_costs(prob, k, grid)
    path, stuck = clib.dp_path(cost, reach, bool(prob.weight("peak")))
    return cost, None if stuck >= 0 else path, stuck, dead


def lazy_path(prob, k: np.ndarray, grid: np.ndarray, reach: int):
    """cgrid.grid_path with the statement's arguments and ``reach``."""
    return cgrid.grid_path(*_grid_arguments(prob, k), grid, reach, bool(prob.weight("peak")),
                           _ratings(prob))


def assert_same_path(prob, k: np.ndarray, grid: np.ndarray, reach: int) -> tuple[int, bool]:
    """grid_path against the DP on the whole grid: the same path (or the same stage where
    none goes on), each evaluated cost the whole grid's bits, the points left unevaluated
    ones no path reaches; where it is stuck, that stage's whole row and whether it has a valid
    point. Returns (stuck, the fraction of the grid evaluated before it)."""
    cost, path, stuck, dead = whole_grid_path(prob, k, grid, reach)
    lazy, lcost, lstuck, valid = lazy_path(prob, k, grid, reach)
    assert lstuck == stuck
    rows = k.size if stuck < 0 else stuck + 1
    if stuck < 0:
        np.testing.assert_array_equal(lazy, path)
        assert valid
    else:
        assert lazy is None
        np.testing.assert_array_equal(lcost[stuck], cost[stuck])
        assert valid == bool(np.isfinite(cost[stuck]).any())
        assert valid or dead == stuck
        assert np.isinf(lcost[stuck + 1:]).all()
    seen = np.isfinite(lcost[:rows])
    np.testing.assert_array_equal(lcost[:rows][seen], cost[:rows][seen])
    # an unevaluated point is one no path of the stages before reaches (finite on a path:
    # its cost finite and a finite point of the stage before within reach), every other point
    # is evaluated
    on_path = np.isfinite(cost[0])
    for t in range(1, rows):
        near = np.array([on_path[max(0, g - reach):g + reach + 1].any()
                         for g in range(grid.size)])
        if t != stuck:
            assert np.isinf(lcost[t][~near]).all()
        np.testing.assert_array_equal(lcost[t][near], cost[t][near])
        on_path = near & np.isfinite(cost[t])
    return stuck, float(seen.mean())


@pytest.mark.parametrize("objective", ["criterion", "peak"])
def test_grid_path_is_the_whole_grids_path(problem, objective):
    """The DP that evaluates only where a path reaches against the DP on the whole grid, on
    the statement's stage costs: the same path, fewer costs."""
    prob = with_objective(problem, objective)
    k = np.arange(0, prob.traj.samples, 7)
    grid = _grid(prob, 0.1)
    stuck, seen = assert_same_path(prob, k, grid, 2)
    assert stuck == -1 and seen < 0.9   # not the whole grid


def test_grid_path_stops_where_the_whole_grids_dp_does(problem):
    """Stuck at a stage without a valid point (the grid of the d2 invalid at the tightest
    stage), and with reach 0 at one whose valid points no path reaches."""
    prob = problem
    k = np.arange(0, prob.traj.samples, 5)
    grid = np.linspace(*prob.stroke, 61)
    ref = numpy_costs(prob, k, grid)
    tightest = int(np.argmin(np.isfinite(ref).sum(axis=1)))
    assert assert_same_path(prob, k, grid[~np.isfinite(ref[tightest])], 2)[0] >= 0
    # a point a valid from the first stage up to a stage s, and one b valid at s but not at a
    # stage before: standing still (reach 0), no path gets past s, where b is valid
    ok = np.isfinite(ref)
    first_out = [int(np.argmin(ok[:, a])) for a in range(grid.size)]
    a, b, s = next((a, b, first_out[a]) for a in np.flatnonzero(ok[0]) if first_out[a] > 0
                   for b in range(grid.size) if ok[first_out[a], b]
                   and not ok[:first_out[a], b].all())
    stuck, _ = assert_same_path(prob, k, grid[np.sort([a, b])], 0)
    assert stuck == s
    assert lazy_path(prob, k, grid[np.sort([a, b])], 0)[3]   # b valid there, on no path


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), reach=st.integers(0, 4), size=st.integers(1, 40),
       dwell=st.booleans())
def test_grid_path_matches_on_random_stages(problem, seed, reach, size, dwell):
    """Random stages (in time order, a run of one sample repeated: a dwell, whose costs are
    reused), reaches and grids, both outcomes."""
    prob, traj = problem, problem.traj
    rng, k = random_samples(traj, seed, 30, dwell)
    k = np.sort(k) if not dwell else np.r_[np.sort(k[:10]), k[10:20], np.sort(k[20:])]
    lo, hi = prob.stroke
    grid = np.sort(rng.uniform(lo, hi, size))
    assert_same_path(prob, k, grid, reach)


@pytest.fixture(scope="module")
def guess_and_full(problem):
    """A valid guess near edges (two grid steps above the lowest valid grid d2 with its two
    upper neighbours valid) and the whole interval around it at every sample."""
    prob, traj = problem, problem.traj
    grid = np.linspace(*prob.stroke, 301)
    ok = np.isfinite(numpy_costs(prob, np.arange(traj.samples), grid))
    run = ok[:, :-2] & ok[:, 1:-1] & ok[:, 2:]
    assert run.any(axis=1).all()
    guess = grid[np.argmax(run, axis=1) + 2]
    lo, hi, ok = prob.per_sample.intervals_around(traj.X, traj.F, guess)
    assert ok.all()
    mid = 0.5 * (lo + hi)
    return guess, np.minimum(lo + BOUND_INSET, mid), np.maximum(hi - BOUND_INSET, mid)


def test_lazy_intervals_agree_with_the_whole_search(problem, guess_and_full):
    prob = problem
    guess, lo, hi = guess_and_full
    iv = Intervals(prob, guess)
    np.testing.assert_allclose(iv.every()[0], lo, atol=2e-9)
    np.testing.assert_allclose(iv.every()[1], hi, atol=2e-9)
    iv = Intervals(prob, guess)
    d = 0.03
    near_ref = np.flatnonzero(np.minimum(guess - lo, hi - guess) < d)
    # Where the whole interval ends at the stroke, the stroke (a bound of the NLP) is the
    # edge; the lazy search does not report it.
    at_stroke = (lo <= prob.stroke[0] + 2 * BOUND_INSET) | (hi >= prob.stroke[1] - 2 * BOUND_INSET)
    near = iv.near(d)
    assert set(near) <= set(near_ref)
    assert set(near_ref) - set(near) <= set(np.flatnonzero(at_stroke))
    assert near.size > 0


@pytest.mark.parametrize("shift", [0.01, 0.04, 0.08, 0.3])
def test_outside_finds_exactly_the_samples_out_of_their_interval(problem, guess_and_full, shift):
    guess, lo, hi = guess_and_full
    iv = Intervals(problem, guess)
    rng = np.random.default_rng(7)
    d2 = guess + shift * rng.choice([-1.0, 1.0], guess.size)
    ref = np.flatnonzero((d2 < lo - 2e-9) | (d2 > hi + 2e-9))
    out = iv.outside(d2)
    # Agreement up to the 1e-9 m edge search.
    edge = np.flatnonzero((np.abs(d2 - lo) < 2e-9) | (np.abs(d2 - hi) < 2e-9))
    assert set(ref) - set(out) <= set(edge)
    assert set(out) - set(ref) <= set(edge)


def test_windowed_search_is_the_whole_interval_clipped(problem, guess_and_full):
    prob, traj = problem, problem.traj
    guess, lo, hi = guess_and_full
    w = 0.05
    wlo = np.maximum(guess - w, prob.stroke[0])
    whi = np.minimum(guess + w, prob.stroke[1])
    per = prob.per_sample
    a, b, ok = clib.windowed_intervals(traj.X.T, traj.F.T, guess, per.branch, per.params,
                                       per.bounds, (wlo, whi), INTERVAL_STEP)
    assert ok.all()
    np.testing.assert_allclose(a, np.maximum(lo, wlo), atol=2e-7)
    np.testing.assert_allclose(b, np.minimum(hi, whi), atol=2e-7)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), dwell=st.booleans())
def test_windowed_search_accepts_exactly_the_valid_guesses(problem, seed, dwell):
    """The interval search's test at the guess (its ok) is the statement's NumPy validity and
    the repair's C test (first_valid), at random d2 in the stroke and at its ends (Intervals
    refuses a guess outside the stroke, NaN included, before it searches): Intervals moves the
    samples it rejects (problem.Intervals' repair), which must be the ones repair would."""
    prob, traj = problem, problem.traj
    rng, k = random_samples(traj, seed, 60, dwell)
    lo, hi = prob.stroke
    d2 = rng.uniform(lo, hi, k.size)
    d2[rng.random(k.size) < 0.05] = lo
    d2[rng.random(k.size) < 0.05] = hi
    if dwell:   # the C copies a sample's answer where X, F, d2 and window repeat
        d2[10:20] = d2[10]
    X, F, per = traj.X[:, k], traj.F[:, k], prob.per_sample
    window = (np.maximum(d2 - 0.05, lo), np.minimum(d2 + 0.05, hi))
    ok = clib.windowed_intervals(X.T, F.T, d2, per.branch, per.params, per.bounds, window,
                                 INTERVAL_STEP)[2]
    np.testing.assert_array_equal(ok, prob.valid(X, F, d2))
    np.testing.assert_array_equal(ok, per.first_valid(X, F, d2[:, None]) == 0)


def test_windowed_search_is_never_looser_than_first_valid_at_an_edge(problem):
    """At the edges of the valid intervals, bisected to neighbouring doubles, and four doubles
    either side: where the interval search's test accepts a guess, first_valid does too. (It
    may refuse the last valid double or so, by its own rounding: then Intervals refuses the
    guess whether or not repair moved it, as before repair moved into it.) A looser search
    would leave unmoved a sample that repair moves."""
    prob, traj, per = problem, problem.traj, problem.per_sample
    lo, hi = prob.stroke
    k = np.arange(0, traj.samples, 7)
    X, F = traj.X[:, k], traj.F[:, k]
    grid = np.linspace(lo, hi, 301)
    first = per.first_valid(X, F, np.broadcast_to(grid, (k.size, grid.size)))
    X, F, start = X[:, first >= 0], F[:, first >= 0], grid[first[first >= 0]]
    a, b, ok = per.intervals_around(X, F, start)
    assert ok.all()
    checked = 0
    for edge, side in ((a, -1.0), (b, 1.0)):
        good, bad = edge.copy(), np.clip(edge + side * 1e-7, lo, hi)
        inner = per.first_valid(X, F, bad[:, None]) < 0     # an edge inside the stroke
        good, bad, Xe, Fe = good[inner], bad[inner], X[:, inner], F[:, inner]
        for _ in range(60):
            mid = 0.5 * (good + bad)
            v = per.first_valid(Xe, Fe, mid[:, None]) == 0
            good, bad = np.where(v, mid, good), np.where(v, bad, mid)
        for step in range(-4, 5):
            pts = good.copy()
            for _ in range(abs(step)):
                pts = np.nextafter(pts, side * np.inf if step > 0 else -side * np.inf)
            pts = np.clip(pts, lo, hi)
            window = (np.maximum(pts - 0.05, lo), np.minimum(pts + 0.05, hi))
            accepts = clib.windowed_intervals(Xe.T, Fe.T, pts, per.branch, per.params,
                                              per.bounds, window, INTERVAL_STEP)[2]
            assert not (accepts & (per.first_valid(Xe, Fe, pts[:, None]) != 0)).any()
            checked += pts.size
    assert checked > 500


def test_repair_within_the_search_is_repair_before_it(problem, guess_and_full):
    """Intervals with a repair (the samples its search rejects moved, then searched again)
    gives the guess and windows that repairing first and searching once gives."""
    prob = problem
    guess = guess_and_full[0].copy()
    h = (prob.stroke[1] - prob.stroke[0]) / 300
    rng = np.random.default_rng(3)
    bad = rng.choice(guess.size, 40, replace=False)
    guess[bad] -= 3 * h   # below the lowest valid grid point: not valid
    fixed = repair(prob, guess, h, "in the test")
    assert (fixed != guess).sum() >= 20
    whole = Intervals(prob, fixed)
    within = Intervals(prob, guess, lambda g, b: moved(prob, g, b, h, "in the test")[b])
    for name in ("guess", "wlo", "whi", "win_lo", "win_hi", "edged"):
        np.testing.assert_array_equal(getattr(within, name), getattr(whole, name))
    with pytest.raises(GuessError, match="not valid"):
        Intervals(prob, guess)
    # a repair that leaves a sample invalid is refused as before, and one that finds none
    # says so
    with pytest.raises(GuessError, match="not valid"):
        Intervals(prob, guess, lambda g, b: g[b])
    with pytest.raises(GuessError, match="no valid d2 near the DP path"):
        Intervals(prob, guess, lambda g, b: moved(prob, g, b, 1e-6, "in the test")[b])
    # every sample moved: the search again over all of them
    everywhere = guess_and_full[0] - 3 * h
    traj = prob.traj
    assert (prob.per_sample.first_valid(traj.X, traj.F, everywhere[:, None]) < 0).all()
    whole = Intervals(prob, repair(prob, everywhere, h, "in the test"))
    within = Intervals(prob, everywhere, lambda g, b: moved(prob, g, b, h, "in the test")[b])
    np.testing.assert_array_equal(within.guess, whole.guess)
    np.testing.assert_array_equal(within.win_lo, whole.win_lo)


@pytest.mark.parametrize("step", [INTERVAL_STEP, 0.3])
def test_interval_edges_are_found_to_tol(problem, guess_and_full, step):
    """Each edge of the whole search (the library's march, then regula falsi on the largest
    row) is the edge to tol by the statement's NumPy validity: valid there, invalid 2 tol
    beyond; ratings and a clearance included (the fixture's other cases). Long steps land the
    march deep beyond an edge, where the clearance's certificate decides."""
    prob, traj = problem, problem.traj
    guess = guess_and_full[0]
    tol = 1e-9
    per = prob.per_sample
    lo, hi, ok = clib.valid_intervals(traj.X.T, traj.F.T, guess, per.branch, per.params,
                                      per.bounds, per.stroke, step, tol)
    assert ok.all()
    s0, s1 = per.stroke
    for edge, out, inside in ((lo, lo - 2 * tol, lo > s0), (hi, hi + 2 * tol, hi < s1)):
        k = np.flatnonzero(inside)
        assert k.size > 100
        assert prob.valid(traj.X[:, k], traj.F[:, k], edge[k]).all()
        assert not prob.valid(traj.X[:, k], traj.F[:, k], out[k]).any()


def test_bad_shapes_are_refused_before_c_reads_them(problem):
    prob, traj = problem, problem.traj
    per = prob.per_sample
    X, F = traj.X[:, :50].T, traj.F[:, :50].T
    spec = (per.params, per.bounds, per.row_flags(), False, per.stroke, np.linspace(0, 1, 5))
    with pytest.raises(ValueError, match="are not"):
        cgrid.grid_costs(X[:, :3], F, (1.0, 1.0), *spec)
    with pytest.raises(ValueError, match="ratings"):
        cgrid.grid_costs(X, F, (1.0, 1.0), *spec, np.ones(2))
    with pytest.raises(ValueError, match="are not"):
        clib.windowed_intervals(X, F[:10], np.full(50, 0.5), (1, 1), per.params, per.bounds,
                                (np.zeros(50), np.ones(50)))
    with pytest.raises(ValueError, match="a row per sample"):
        prob.per_sample.first_valid(traj.X[:, :50], traj.F[:, :50], np.zeros((49, 2)))
    with pytest.raises(ValueError, match="not \\(samples, values\\)"):
        prob.per_sample.first_valid(traj.X[:, :50], traj.F[:, :50], np.zeros(50))
    with pytest.raises(ValueError, match="needs a stage"):
        clib.dp_path(np.zeros((0, 3)), 1, False)
    with pytest.raises(ValueError, match="needs a stage"):
        cgrid.grid_path(X[:0], F[:0], (1.0, 1.0), *spec, 1, False)
    with pytest.raises(ValueError, match="refused its arguments"):
        cgrid.grid_path(X, F, (1.0, 0.5), *spec, 1, False)


def test_nan_costs_are_no_path():
    path, stuck = clib.dp_path(np.array([[np.nan, 5.0, 1.0]]), 1, False)
    assert stuck == -1 and path.tolist() == [2]
    assert clib.dp_path(np.array([[np.nan, np.inf]]), 1, False)[1] == 0


def test_a_guess_outside_the_stroke_is_a_guess_error(problem, guess_and_full):
    """A guess outside the stroke (NaN included) says so, as a claim about the guess
    (GuessError), not a proof that the branch is infeasible."""
    guess = guess_and_full[0].copy()
    guess[3] = np.nan
    with pytest.raises(GuessError, match="outside the stroke"):
        Intervals(problem, guess)
    guess[3] = problem.stroke[1] + 0.2
    with pytest.raises(GuessError, match="outside the stroke"):
        Intervals(problem, guess)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1),
       off=st.sampled_from([-1e-6, -2e-9, -5e-10, -1e-12, 0.0, 1e-12, 5e-10, 2e-9, 1e-6]))
def test_validity_at_the_clearance_limit_is_the_exact_rows(seed, off):
    """The C validity, whose clearance rows a certificate decides first where it can
    (ocp/model/c/headscan_clearance.h), against the NumPy rows, with the limit placed at one
    point's own clearance within a hair (inside and outside the certificate's 1e-9 m margin):
    the same verdict at every point, that one included unless the limit is its clearance to the
    rounding."""
    sc = load("environment.toml", [*SHORT, "limits.head_clearance=0.08"])
    prob = statement(plan(sc), sc, (1, 1))
    per, traj = prob.per_sample, prob.traj
    rng = np.random.default_rng(seed)
    k = rng.choice(traj.samples, 60)
    X, F = traj.X[:, k], traj.F[:, k]
    d2 = rng.uniform(*prob.stroke, k.size)
    rows = slice(*RESIDUAL_GROUPS["head clearance"])
    least = per.bounds[CLEARANCE_MIN] - per.residuals(X, F, d2)[rows].max(axis=0)
    j = int(np.flatnonzero(np.isfinite(least))[0])
    b = per.bounds.copy()
    b[CLEARANCE_MIN] = least[j] + off
    at = replace(per, bounds=b)
    first = at.first_valid(X, F, d2[:, None])
    # A point whose clearance is the limit to the rounding gets each implementation's verdict:
    # the C and NumPy clearance rows differ by up to 5e-16 m (300 seeds), 2000 times below
    # 1e-12. Not only j: in contact the wrist centre is the probe's length (0.095 m) from the
    # surface at every d2, so many points share one clearance.
    decided = ~(np.abs(least - b[CLEARANCE_MIN]) < ROUNDING_M)
    assert decided.sum() > k.size / 2
    np.testing.assert_array_equal((first == 0)[decided], at.valid(X, F, d2)[decided])
    if decided[j]:
        assert (first[j] == 0) == (at.residuals(X, F, d2)[:, j] <= 0).all()


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_path_residuals_in_c_are_the_numpy_rows(problem, seed):
    """The check's rows from the generated C (cgrid.path_residuals, in chunks on threads)
    against the generated NumPy model at random d2, beyond the stroke, unreachable and NaN
    included: the same rows to rounding, non-finite where NumPy's are."""
    prob, traj = problem, problem.traj
    rng = np.random.default_rng(seed)
    k = rng.choice(traj.samples, 3000)
    d2 = rng.uniform(prob.stroke[0] - 1.0, prob.stroke[1] + 1.0, k.size)
    d2[rng.random(k.size) < 0.02] = np.nan
    X, F = traj.X[:, k], traj.F[:, k]
    per = prob.per_sample
    got = cgrid.path_residuals(X.T, F.T, branch_signs(per.branch), per.params, per.bounds, d2)
    ref = evaluate("path_residuals", X, F, d2[None], np.array([branch_signs(per.branch)[0]]),
                   np.array([branch_signs(per.branch)[1]]), per.params, per.bounds)
    fin = np.isfinite(ref)
    np.testing.assert_array_equal(np.isfinite(got), fin)
    np.testing.assert_array_equal(got[~fin & ~np.isnan(ref)], ref[~fin & ~np.isnan(ref)])
    np.testing.assert_allclose(got[fin], ref[fin], rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="not"):
        cgrid.path_residuals(X.T, F.T, (1.0, 1.0), per.params, per.bounds, d2[:-1])


#: [m] the certificate's margin (headscan_clearance.h CLEARANCE_MARGIN).
CERTIFICATE_MARGIN = 1e-9


def exact_violations(prob, d2: np.ndarray, tol: float) -> list[tuple[str, float, int]]:
    """The per-sample groups a check at tol fails, from every exact row (cgrid.path_residuals):
    (group, excess, sample), as Problem.check reports them (a NaN row fails, at the first)."""
    traj, per = prob.traj, prob.per_sample
    r = cgrid.path_residuals(traj.X.T, traj.F.T, branch_signs(per.branch), per.params,
                             per.bounds, d2)
    out = []
    for g in per.groups:
        worst = r[g.rows[0]:g.rows[1]].max(axis=0)
        if np.isnan(worst).any():
            out.append((g.name, np.nan, int(np.flatnonzero(np.isnan(worst))[0])))
        elif worst.max() > tol:
            out.append((g.name, float(worst.max()), int(np.argmax(worst))))
    return out


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), tol=st.sampled_from([0.0, CHECK_TOL, 1e-3]))
def test_the_checks_rows_are_the_exact_ones_where_they_can_fail(problem, guess_and_full, seed,
                                                                tol):
    """cgrid.check_residuals against every exact row (cgrid.path_residuals), at the guess (its
    dwells copied), near it and anywhere in and beyond the stroke (NaN included), with the
    poses given and without: the rows of the other groups the same bits; a clearance row the
    same bits, or -inf where the exact one is at most tol less the certificate's margin. So
    the check fails the same groups, by the same excess, at the same sample."""
    prob, traj = problem, problem.traj
    per = prob.per_sample
    rng = np.random.default_rng(seed)
    guess = guess_and_full[0]
    end = RESIDUAL_GROUPS["head clearance"][0]
    for d2 in (guess, guess + rng.normal(0.0, 0.05, guess.size),
               np.where(rng.random(guess.size) < 0.01, np.nan,
                        rng.uniform(per.stroke[0] - 0.2, per.stroke[1] + 0.2, guess.size))):
        ref = cgrid.path_residuals(traj.X.T, traj.F.T, branch_signs(per.branch), per.params,
                                   per.bounds, d2)
        Q, _ = poses(traj.X, d2, prob.branch, prob.params)
        for pose in (None, Q):
            got = cgrid.check_residuals(traj.X.T, traj.F.T, branch_signs(per.branch),
                                        per.params, per.bounds, d2, tol, pose)
            np.testing.assert_array_equal(got[:end], ref[:end])
            same = (got[end:] == ref[end:]) | (np.isnan(got[end:]) & np.isnan(ref[end:]))
            cut = ~same
            assert np.isneginf(got[end:][cut]).all()
            assert (ref[end:][cut] <= tol - CERTIFICATE_MARGIN).all()
            if pose is not None and np.isfinite(per.bounds[CLEARANCE_MIN]) and d2 is guess:
                assert cut.any()  # the certificate decides somewhere
        with_pose = [(v.group, v.excess, v.sample) for v in
                     prob.check(d2, poses(traj.X, d2, prob.branch, prob.params))
                     if v.group not in ("stroke", "d2_speed", "d2_accel")]
        if not per.pose_only() and tol == CHECK_TOL:
            # NaN compares unequal to itself: as strings
            assert str(with_pose) == str(exact_violations(prob, d2, tol))
            if np.isnan(d2).any():  # a NaN d2 fails the check, every group (none "passes")
                assert {v[0] for v in with_pose} == {g.name for g in per.groups}


@pytest.fixture(scope="module")
def exact_libraries():
    """The library and the grid search built with HEADSCAN_EXACT_CLEARANCE,
    HEADSCAN_EXACT_JOINTS and HEADSCAN_EXACT_RATINGS: the certificates
    (ocp/model/c/headscan_clearance.h, headscan_joints.h, headscan_ratings.h) give no verdict,
    the exact rows decide."""
    flags = ("-DHEADSCAN_EXACT_CLEARANCE", "-DHEADSCAN_EXACT_JOINTS", "-DHEADSCAN_EXACT_RATINGS")
    grid = clib.compile_cached(cgrid.SOURCES, cgrid.HEADERS, (*cgrid.CFLAGS, *flags),
                               "libheadscan_grid.so", "the grid search")
    return clib.load_library(clib.build(flags)), cgrid.load_library(grid)


def test_the_certificates_change_no_bit(problem, guess_and_full, exact_libraries, monkeypatch):
    """The interval march (whole intervals, short and long steps), the DP stage costs (the
    criterion and the peak term's), the grid minimum and the first valid grid point with the
    certificates, bit for bit as where the exact rows decide everywhere: their verdicts are the
    rows', and the march's regula falsi reads the same largest rows. The default case is the
    joints' certificate's (pose rows alone), the others the ratings' and the clearance's."""
    prob, traj = problem, problem.traj
    per = prob.per_sample
    guess = guess_and_full[0]
    lib, exact_grid = exact_libraries
    k = np.arange(0, traj.samples, 3)
    grid = _grid(prob, 0.1)
    X, F, signs = traj.X[:, k].T, traj.F[:, k].T, branch_signs(per.branch)
    rng = np.random.default_rng(3)
    draws = np.sort(rng.uniform(per.stroke[0] - 0.1, per.stroke[1] + 0.1, (k.size, 40)))

    def results():
        out = [clib.valid_intervals(traj.X.T, traj.F.T, guess, per.branch, per.params,
                                    per.bounds, per.stroke, step) for step in (INTERVAL_STEP, 0.3)]
        out.append(stage_costs(prob, k, grid))
        out.append(cgrid.grid_costs(X, F, signs, per.params, per.bounds, per.row_flags(),
                                    not per.pose_only(), per.stroke, grid, prob.ratings()))
        out.append(cgrid.grid_minimum(X, F, signs, per.params, per.bounds, per.row_flags(),
                                      not per.pose_only(), per.stroke,
                                      np.linspace(*per.stroke, 61), 20, optimum.BRENT_XTOL))
        out.append((cgrid.first_valid(X, F, signs, per.params, per.bounds, per.row_flags(),
                                      not per.pose_only(), per.stroke, draws),))
        return out

    def searches(b, rows, path):
        # the window march, the stage costs and the first valid point with bounds b and rows
        out = [clib.valid_intervals(traj.X.T, traj.F.T, guess, per.branch, per.params, b,
                                    per.stroke, INTERVAL_STEP)]
        out.append(cgrid.grid_costs(X, F, signs, per.params, b, rows, path, per.stroke, grid))
        out.append((cgrid.first_valid(X, F, signs, per.params, b, rows, path, per.stroke,
                                      draws),))
        return out

    def tightened():
        # the pose rows' case with a theta1 range and narrow joint ranges, which bind inside
        # the march's windows and on the grid: where the joints' certificate decides near edges
        b, rows = per.bounds.copy(), per.row_flags().copy()
        Q, _ = poses(traj.X, guess, prob.branch, prob.params)
        names = [*(f"theta{j}_{e}" for j in (1, 3, 4, 5) for e in ("min", "max"))]
        for j, (name_lo, name_hi) in zip((0, 2, 3, 4), zip(names[::2], names[1::2],
                                                             strict=True), strict=True):
            lo, hi = np.quantile(Q[j], [0.25, 0.75] if j == 0 else [0.1, 0.9])
            b[BOUND_NAMES.index(name_lo)], b[BOUND_NAMES.index(name_hi)] = lo, hi
        rows[slice(*RESIDUAL_GROUPS["theta1 range"])] = True
        return searches(b, rows, False)

    def rated():
        # the path rows' case with ratings at the torques' medians along the guess, which bind
        # inside the march's windows and on the grid: where the ratings' certificate decides
        # near edges (headscan_ratings.h)
        b, rows = per.bounds.copy(), per.row_flags().copy()
        Q, _ = poses(traj.X, guess, prob.branch, prob.params)
        tau = np.abs(torques(Q, traj.F, prob.params))
        for j in range(3):
            b[BOUND_NAMES.index(f"tau{j + 3}_max")] = np.median(tau[j])
        rows[slice(*RESIDUAL_GROUPS["torque ratings"])] = True
        return searches(b, rows, True)

    def extra():
        return tightened() if per.pose_only() else rated()

    with_certificate = results() + extra()
    monkeypatch.setattr(clib, "library", lambda: lib)
    monkeypatch.setattr(cgrid, "library", lambda: exact_grid)
    exact = results() + extra()
    for got, ref in zip(with_certificate, exact, strict=True):
        for a, b in zip(got, ref, strict=True):
            np.testing.assert_array_equal(a, b)
    # not vacuous: the tightened ranges or ratings leave some samples invalid
    assert not with_certificate[-3][2].all() and with_certificate[-3][2].any()


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), branch=st.sampled_from(BRANCHES),
       threads=st.sampled_from(["1", "2"]))
def test_poses_and_torques_in_c_are_the_generated_numpy(scenario, seed, branch, threads):
    """cgrid.poses and cgrid.torques (poses' and torques' path for one d2 per sample) against
    the generated NumPy functions, reachable or not, NaN where NumPy has NaN, on one thread and
    two: the same expressions, so equal but where NumPy's sin and cos are not libm's."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(parallel.ENV, threads)
        _poses_and_torques_against_numpy(scenario, np.random.default_rng(seed), branch)


def _poses_and_torques_against_numpy(scenario, rng, branch) -> None:
    n = int(rng.integers(0, 5000))
    p = scenario.robot.params() * rng.uniform(0.9, 1.1, scenario.robot.params().size)
    X = np.stack([rng.uniform(-1.5, 1.5, n), rng.uniform(-1.5, 1.5, n), rng.uniform(0.5, 2.5, n),
                  rng.uniform(-4, 4, n)])
    d2 = rng.uniform(-0.5, 2.0, n)
    d2[rng.random(n) < 0.01] = np.nan
    F = rng.uniform(-30, 30, (3, n))
    si, sj = branch_signs(branch)
    Q, c4 = cgrid.poses(X, d2, (si, sj), p)
    ref = evaluate("igm", X, d2[None], np.array([si]), np.array([sj]), p)
    np.testing.assert_allclose(Q, ref[:5], rtol=0, atol=1e-12)
    np.testing.assert_allclose(c4, ref[5], rtol=0, atol=1e-12)
    np.testing.assert_allclose(cgrid.torques(Q, F, p), evaluate("static_torques", Q, F, p),
                               rtol=0, atol=1e-10)
    got_q, _ = poses(X, d2, branch, p)                    # the dispatch to C
    np.testing.assert_array_equal(got_q, Q)
    np.testing.assert_array_equal(torques(Q, F, p), cgrid.torques(Q, F, p))


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), branch=st.sampled_from(BRANCHES),
       threads=st.sampled_from(["1", "2"]))
def test_draws_in_c_are_the_generated_numpy(scenario, seed, branch, threads):
    """cgrid.draws (the perturbation's m values of d2 per sample, the sample's fixed parts
    once) against the generated igm and criterion in NumPy at every draw, reachable or not,
    NaN where NumPy has NaN, on one thread and two."""
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(0, 400)), int(rng.integers(0, 40))
    p = scenario.robot.params() * rng.uniform(0.9, 1.1, scenario.robot.params().size)
    X = np.stack([rng.uniform(-1.5, 1.5, n), rng.uniform(-1.5, 1.5, n), rng.uniform(0.5, 2.5, n),
                  rng.uniform(-4, 4, n)])
    F = rng.uniform(-30, 30, (3, n))
    d2 = rng.uniform(-0.5, 2.0, (n, m))
    d2[rng.random((n, m)) < 0.01] = np.nan
    signs = branch_signs(branch)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(parallel.ENV, threads)
        cost, c4 = cgrid.draws(X, F, d2, signs, p)
    ref = evaluate("igm", X[:, :, None], d2[None], np.array([signs[0]]), np.array([signs[1]]), p)
    np.testing.assert_allclose(c4, ref[5], rtol=0, atol=1e-12)
    want = criterion(ref[:5], F[:, :, None], p)
    np.testing.assert_allclose(cost, want, rtol=1e-12, atol=1e-9)
    assert np.array_equal(np.isnan(cost), np.isnan(want))


def test_draws_refuse_what_does_not_fit(scenario):
    """A d2 block that is not one row per sample, or a branch sign that is not +-1."""
    p, X, F = scenario.robot.params(), np.zeros((4, 3)), np.zeros((3, 3))
    with pytest.raises(ValueError, match="do not fit"):
        cgrid.draws(X, F, np.zeros((2, 5)), (1.0, 1.0), p)
    with pytest.raises(ValueError, match="refused"):
        cgrid.draws(X, F, np.zeros((3, 5)), (0.5, 1.0), p)
