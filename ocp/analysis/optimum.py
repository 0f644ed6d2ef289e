"""The per-sample global minimum of the criterion over d2: the lower bound no trajectory can
beat, and the certificate of the pointwise optimum."""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass
from functools import partial

import numpy as np

from ocp.base.scenario import BRANCHES, Branch, Scenario
from ocp.methods.problem import (
    SampleConstraints,
    reach_constraints,
    sample_constraints,
    statement,
)
from ocp.model import cgrid
from ocp.model.poses import branch_signs, criterion, poses, torques
from ocp.task.planner import Trajectory

GRID = 241          # d2 grid points over the stroke for the global search
#: At most this many steps of Brent's method refine the best grid cell; they stop where it is
#: BRENT_XTOL wide. A step is a parabolic one through the last three points, or a golden-section
#: one where the parabola is not trusted; about ten steps on a smooth minimum, where 48 golden
#: ones had shrunk it by 1e-10.
BRENT_STEPS = 100
#: [m]: the refined d2's precision. A minimum on the edge of a valid range, or at the kink of
#: the peak measure, is not flat: there the cost moves with d2 at first order.
BRENT_XTOL = 1e-13
BRENT_GOLDEN = (3 - np.sqrt(5)) / 2  # the golden-section step's share of the bracket


@dataclass(frozen=True)
class Optimum:
    """Per-sample global minimum of the criterion over d2 on the best valid branch."""

    d2: np.ndarray       # (S,) [m], NaN where nothing is valid
    branch: np.ndarray   # (S, 2) branch [i, j] of the minimum, 0 where nothing is valid
    cost: np.ndarray     # (S,) [N^2 m^2], inf where nothing is valid
    per_branch: dict[Branch, tuple[np.ndarray, np.ndarray]]  # branch -> (d2, cost)


def cost(sc: SampleConstraints, X: np.ndarray, F: np.ndarray, d2: np.ndarray,
         ratings: np.ndarray | None = None) -> np.ndarray:
    """The criterion where d2 is valid, inf elsewhere; with ratings r, max_i |tau_i| / r_i."""
    Q, c4 = poses(X, d2, sc.branch, sc.params)
    if ratings is None:
        c = criterion(Q, F, sc.params)
    else:
        r = np.reshape(ratings, (3,) + (1,) * (Q.ndim - 1))
        c = np.abs(torques(Q, F, sc.params) / r).max(axis=0)
    return np.where(sc.valid(X, F, d2, (Q, c4)), c, np.inf)


def branch_minimum(sc: SampleConstraints, X: np.ndarray, F: np.ndarray, grid: int = GRID,
                   ratings: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Global minimum over the stroke on one branch for samples X (4, S), F (3, S): (d2, cost).

    The search of branch_minimum_numpy, sample by sample in C (ocp.model.cgrid) on the same
    generated model, the same grid and the same validity (SampleConstraints.valid: the rows of
    the groups, of pose_residuals where every group is a pose row).
    """
    return cgrid.grid_minimum(X.T, F.T, branch_signs(sc.branch), sc.params, sc.bounds,
                              sc.row_flags(), not sc.pose_only(), sc.stroke,
                              np.linspace(*sc.stroke, grid), BRENT_STEPS, BRENT_XTOL,
                              ratings)


def branch_minimum_numpy(sc: SampleConstraints, X: np.ndarray, F: np.ndarray, grid: int = GRID,
                         ratings: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """branch_minimum in NumPy, all samples at once: the statement of the search, and the
    reference the C search is tested against.

    A grid over the whole stroke finds the best cell; Brent's method refines it from the best
    grid point. Cells next to an invalid grid point are refined too, so an optimum on a range
    edge is found.
    """
    lo, hi = sc.stroke
    S = X.shape[1]
    g = np.linspace(lo, hi, grid)
    Xs, Fs = X[:, :, None], F[:, :, None]
    c = cost(sc, Xs, Fs, np.broadcast_to(g, (S, grid)), ratings)
    k = np.argmin(c, axis=1)
    a = g[np.clip(k - 1, 0, grid - 1)]
    b = g[np.clip(k + 1, 0, grid - 1)]
    x = w = v = g[k]
    fx = fw = fv = c[np.arange(S), k]
    d = e = np.zeros(S)
    tol = BRENT_XTOL
    going = np.ones(S, bool)
    for _ in range(BRENT_STEPS):
        xm = 0.5 * (a + b)
        going &= ~(np.abs(x - xm) <= 2 * tol - 0.5 * (b - a))
        if not going.any():
            break
        with np.errstate(invalid="ignore"):  # inf - inf in the fit: a golden step, as in C
            r = (x - w) * (fx - fv)
            q = (x - v) * (fx - fw)
            p = (x - v) * q - (x - w) * r
            q = 2 * (q - r)
            p = np.where(q > 0, -p, p)
            q = np.abs(q)
            parabolic = ((np.abs(e) > tol) & (np.abs(p) < np.abs(0.5 * q * e))
                         & (p > q * (a - x)) & (p < q * (b - x)))
            step = np.where(parabolic, p / np.where(parabolic, q, 1.0), 0.0)
        to_edge = (x + step - a < 2 * tol) | (b - (x + step) < 2 * tol)
        step = np.where(to_edge, np.where(xm >= x, tol, -tol), step)
        golden = np.where(x >= xm, a - x, b - x)
        e = np.where(going, np.where(parabolic, d, golden), e)
        d_new = np.where(parabolic, step, BRENT_GOLDEN * golden)
        u = np.where(np.abs(d_new) >= tol, x + d_new,
                     x + np.where(d_new >= 0, tol, -tol))
        d = np.where(going, d_new, d)
        fu = cost(sc, X, F, u, ratings)
        down = going & (fu <= fx)
        up = going & ~(fu <= fx)
        a = np.where(down & (u >= x), x, np.where(up & (u < x), u, a))
        b = np.where(down & (u < x), x, np.where(up & (u >= x), u, b))
        to_w = up & ((fu <= fw) | (w == x))
        to_v = up & ~to_w & ((fu <= fv) | (v == x) | (v == w))
        v, fv = (np.where(down | to_w, w, np.where(to_v, u, v)),
                 np.where(down | to_w, fw, np.where(to_v, fu, fv)))
        w, fw = np.where(down, x, np.where(to_w, u, w)), np.where(down, fx, np.where(to_w, fu, fw))
        x, fx = np.where(down, u, x), np.where(down, fu, fx)
    return np.where(np.isfinite(fx), x, np.nan), fx


#: Runs a search elsewhere: concurrent.futures.Executor.submit's signature.
Submit = Callable[..., Future]


def global_minimum(per_sample: dict[Branch, SampleConstraints], X: np.ndarray, F: np.ndarray,
                   search: Callable[..., tuple[np.ndarray, np.ndarray]] | None = None,
                   submit: Submit | None = None) -> Optimum:
    """Per-sample global minimum over the given branches' valid sets (no rates, no smoothness);
    ``search`` is branch_minimum (C, the default) or branch_minimum_numpy; with ``submit`` (an
    executor's, not one this call runs on) the branches are searched there, concurrently."""
    search = search or branch_minimum
    if submit is None:
        return best_of({b: search(sc, X, F) for b, sc in per_sample.items()})
    jobs = {b: submit(search, sc, X, F) for b, sc in per_sample.items()}
    return best_of({b: job.result() for b, job in jobs.items()})


def best_of(per: dict[Branch, tuple[np.ndarray, np.ndarray]]) -> Optimum:
    """The Optimum of per-branch minima (d2, cost): per sample the branch of least cost, the
    first of the dict's order on a tie."""
    branches = tuple(per)
    costs = np.stack([per[b][1] for b in branches])
    k = np.argmin(costs, axis=0)
    S = costs.shape[1]
    c = costs[k, np.arange(S)]
    d2 = np.stack([per[b][0] for b in branches])[k, np.arange(S)]
    br = np.array(branches)[k]
    br[~np.isfinite(c)] = 0
    return Optimum(np.where(np.isfinite(c), d2, np.nan), br, c, per)


def restrict(opt: Optimum, branches: tuple[Branch, ...]) -> Optimum:
    """The global minimum over some of opt's branches, from its per-branch minima."""
    return best_of({b: opt.per_branch[b] for b in branches})


def bound_constraints(scenario: Scenario, branches: tuple[Branch, ...] = BRANCHES
                      ) -> dict[Branch, SampleConstraints]:
    """The statement's per-sample constraints with the reach relaxed to |c4| <= 1: what no
    method can beat (no reach margin, no rates)."""
    return {b: sample_constraints(scenario, b, reach_margin=0.0) for b in branches}


def reach_only(scenario: Scenario, branches: tuple[Branch, ...], stroke: tuple[float, float]
               ) -> dict[Branch, SampleConstraints]:
    """Reachability |c4| <= 1 alone, over ``stroke``: the feasible set the pointwise iteration
    sees (problem.reach_constraints)."""
    return {b: reach_constraints(scenario, b, stroke) for b in branches}


def peak_lower_bound(traj: Trajectory, scenario: Scenario) -> float:
    """max over samples of the least max_i |tau_i| / r_i (r_i: tau_i_max, 1 N m where none) that
    any d2 within the per-sample limits allows on any branch, rates ignored: no trajectory within
    those limits has a lower peak."""
    ratings = statement(traj, scenario, BRANCHES[0]).ratings()
    best = global_minimum(bound_constraints(scenario), traj.X, traj.F,
                          partial(branch_minimum, ratings=ratings))
    return float(best.cost.max())
