"""The per-sample grid search in C (c/headscan_grid.c) against its NumPy statement.

Both evaluate the same generated model, but NumPy's arctan2 is not libm's atan2 (they differ in
the last bit on some arguments), so the costs agree to rounding, not bit for bit. Without
Brent's steps the search returns a grid point, the same d2 exactly; with them, the minimum's
cost agrees to 1e-12 and its d2 to what a flat minimum determines (a change of the cost in the
last bit moves a parabolic step by about sqrt(eps) of the cell).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from conftest import OUTER, SHORT

from ocp.analysis import optimum
from ocp.analysis.validation import iteration_minimum
from ocp.base.scenario import BRANCHES, load
from ocp.methods.problem import statement
from ocp.task.planner import plan

#: |d2_C - d2_NumPy| allowed at a refined minimum [m]: sqrt(eps) of the 12.5 mm cell, x100.
FLAT_D2 = 100 * np.sqrt(np.finfo(float).eps) * 0.0125


def constraint_sets(scenario):
    """The two feasible sets the analyses search: the lower bound's, and the iteration's with
    the stroke widened so that branch i = 2 is reachable too."""
    lo, hi = scenario.limits.d2
    return {"bound": optimum.bound_constraints(scenario),
            "reach": optimum.reach_only(scenario, BRANCHES, (lo - 1.0, hi + 1.0))}


@pytest.fixture(scope="module")
def traj(short_scenario):
    return plan(short_scenario)


def agree(c, numpy_, rtol):
    (d2c, cc), (d2n, cn) = c, numpy_
    finite = np.isfinite(cn)
    assert np.array_equal(finite, np.isfinite(cc))
    assert np.array_equal(np.isnan(d2c), ~finite) and np.array_equal(np.isnan(d2n), ~finite)
    np.testing.assert_allclose(cc[finite], cn[finite], rtol=rtol, atol=0)
    return d2c[finite], d2n[finite]


@pytest.mark.parametrize("kind", ["bound", "reach"])
def test_grid_points_are_the_numpy_ones(short_scenario, traj, kind, monkeypatch):
    monkeypatch.setattr(optimum, "BRENT_STEPS", 0)
    for branch, sc in constraint_sets(short_scenario)[kind].items():
        d2c, d2n = agree(optimum.branch_minimum(sc, traj.X, traj.F),
                         optimum.branch_minimum_numpy(sc, traj.X, traj.F), 1e-12)
        assert np.array_equal(d2c, d2n), branch


@pytest.mark.parametrize("kind", ["bound", "reach"])
def test_refined_minimum_is_the_numpy_one(short_scenario, traj, kind):
    found = 0
    for sc in constraint_sets(short_scenario)[kind].values():
        d2c, d2n = agree(optimum.branch_minimum(sc, traj.X, traj.F),
                         optimum.branch_minimum_numpy(sc, traj.X, traj.F), 1e-12)
        assert np.abs(d2c - d2n).max(initial=0.0) <= FLAT_D2
        found += d2c.size
    assert found > traj.samples  # the branches i = 1 at least are reachable


def test_peak_measure_is_the_numpy_one(root, traj):
    """With ratings the cost is max |tau_i| / r_i; the torque rows (path_residuals) count."""
    sc = load(root / "environment.toml",
              [*SHORT, "limits.tau3_max=9", "limits.tau4_max=9", "limits.tau5_max=9"])
    prob = statement(traj, sc, (1, 1))
    assert not prob.per_sample.pose_only()  # the torque rows decide validity
    r = prob.ratings()
    d2c, d2n = agree(optimum.branch_minimum(prob.per_sample, traj.X, traj.F, ratings=r),
                     optimum.branch_minimum_numpy(prob.per_sample, traj.X, traj.F, ratings=r),
                     1e-12)
    assert np.abs(d2c - d2n).max() <= FLAT_D2


def test_dwell_samples_are_copied_exactly(short_scenario, traj):
    """A sample equal to the previous one gets its answer; the others are searched: the same
    search on each sample alone gives the same bits."""
    sc = constraint_sets(short_scenario)["bound"][(1, 1)]
    d2, cost = optimum.branch_minimum(sc, traj.X, traj.F)
    same = np.all(traj.X[:, 1:] == traj.X[:, :-1], axis=0)
    assert same.sum() > traj.samples / 4  # the dwells
    for k in [0, 1, *np.flatnonzero(same)[:3] + 1, traj.samples - 1]:
        d2k, ck = optimum.branch_minimum(sc, traj.X[:, k:k + 1], traj.F[:, k:k + 1])
        assert (d2k[0], ck[0]) == (d2[k], cost[k]) or (np.isnan(d2k[0]) and np.isnan(d2[k]))


def test_certificate_branches_come_from_one_search(short_scenario, traj):
    """The certificate's same-branch minimum is the all-branch search restricted to it: what a
    search over that branch alone gives."""
    everywhere = iteration_minimum(traj, short_scenario)
    lo, hi = short_scenario.limits.d2
    alone = optimum.global_minimum(optimum.reach_only(short_scenario, ((1, 1),),
                                                      (lo - 1.0, hi + 1.0)), traj.X, traj.F)
    mine = optimum.restrict(everywhere, ((1, 1),))
    for a, b in ((mine.cost, alone.cost), (mine.d2, alone.d2), (mine.branch, alone.branch)):
        assert np.array_equal(a, b, equal_nan=True)
    assert np.all(everywhere.cost <= mine.cost)


def test_branches_searched_on_a_pool_give_the_serial_minimum(short_scenario, traj):
    """global_minimum with ``submit`` (what `headscan solve` does while the methods run) is the
    serial search, whichever branch finishes first."""
    per = optimum.bound_constraints(short_scenario)
    serial = optimum.global_minimum(per, traj.X, traj.F)
    with ThreadPoolExecutor(max_workers=2) as pool:
        pooled = optimum.global_minimum(per, traj.X, traj.F, submit=pool.submit)
    for a, b in ((serial.cost, pooled.cost), (serial.d2, pooled.d2),
                 (serial.branch, pooled.branch)):
        assert np.array_equal(a, b, equal_nan=True)
    assert list(pooled.per_branch) == list(per)


def test_the_iterations_feasible_set_ignores_every_optional_limit(root):
    """iteration_minimum searches what the pointwise iteration sees, reachability alone: with
    every optional limit of the scenario given (joint ranges, ratings, head clearance) it is
    the same search, bit for bit, as with none; and the pointwise solution is in that set, so no
    sample of the certificate's same-branch minimum is above the solution's criterion."""
    from dataclasses import fields, replace

    from ocp.base.scenario import Limits
    from ocp.methods import pointwise
    from ocp.methods.solution import along
    from ocp.model.poses import criterion

    bare = load(root / "environment.toml", OUTER)
    traj = plan(bare)
    limited = load(root / "environment.toml",
                   [*OUTER, "limits.theta1=[-3.0, 3.0]", "limits.theta4=[-2.5, 2.5]",
                    "limits.theta5=[-2.5, 2.5]", "limits.tau3_max=9", "limits.tau4_max=9",
                    "limits.tau5_max=9", "limits.head_clearance=0.08"])
    optional = [f.name for f in fields(Limits) if f.default is None]
    assert all(getattr(limited.limits, name) is not None for name in optional)
    bare = replace(bare, limits=replace(bare.limits, **dict.fromkeys(optional)))
    got, ref = iteration_minimum(traj, limited), iteration_minimum(traj, bare)
    for a, b in ((got.cost, ref.cost), (got.d2, ref.d2), (got.branch, ref.branch)):
        assert np.array_equal(a, b, equal_nan=True)
    sol = pointwise.solve(traj, limited)
    assert along(sol, traj, limited).least_clearance.min() < 0.08  # the clearance would bind
    mine = criterion(sol.Q, traj.F, limited.robot.params())
    assert np.all(optimum.restrict(got, (sol.branch,)).cost <= mine * (1 + 1e-12))


@pytest.mark.parametrize("kind", ["bound", "reach"])
def test_refined_minimum_is_not_above_a_dense_scan(short_scenario, traj, kind):
    """Brent's refinement against brute force: at every 25th sample, on each reachable branch,
    the refined cost is not above the least cost of 4001 points spread over the two grid cells
    around it (a spacing of 6 um: a minimum on a range edge or left unconverged would be above
    it by the slope times that), nor above the grid's best point."""
    checked = 0
    for sc in constraint_sets(short_scenario)[kind].values():
        k = np.arange(0, traj.samples, 25)
        X, F = traj.X[:, k], traj.F[:, k]
        d2, c = optimum.branch_minimum(sc, X, F)
        g = np.linspace(*sc.stroke, optimum.GRID)
        cell = g[1] - g[0]
        grid_best = optimum.cost(sc, X[:, :, None], F[:, :, None],
                                 np.broadcast_to(g, (k.size, g.size))).min(axis=1)
        found = np.isfinite(c)
        assert np.array_equal(found, np.isfinite(grid_best))
        dense = d2[found, None] + np.linspace(-cell, cell, 4001)
        scan = optimum.cost(sc, X[:, found, None], F[:, found, None], dense).min(axis=1)
        assert np.all(c[found] <= scan * (1 + 1e-12))
        assert np.all(c[found] <= grid_best[found])
        checked += found.sum()
    assert checked > k.size
