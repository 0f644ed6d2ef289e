"""Initial guess for the OCP: dynamic programming over a d2 grid, with the speed limit.

Every STAGE_SPACING seconds the criterion is evaluated on a grid over the stroke (d2 outside
the statement's per-sample constraints costs infinity); the cheapest path through the grid that
moves at most d2_speed between samples is found by dynamic programming. This keeps the guess in
one connected valid region over time, which the pointwise optimum does not (it can hop between
disjoint valid d2 intervals). A grid can miss a valid interval narrower than its step: where
no valid or no rate-limited path is found, the search is made again on a FINE_STEP grid, and
only then is the branch called infeasible, at that resolution (the message names it). The
acceleration limit is left to the NLP. On one thread (the branches' guesses side by side) a
stage's costs are evaluated only where a path of the stages before reaches (reached_path):
the same path, and the whole grid's costs only where the first grid finds none.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ocp.base import parallel
from ocp.methods.problem import GuessError, InfeasibleError, Problem
from ocp.model import cgrid, clib
from ocp.model.poses import branch_signs

STAGE_SPACING = 0.2  # [s] between DP stages (at least one sample)
MIN_GRID, MAX_GRID = 101, 801
#: [m] the grid step of the second search, where the first found no path: on the stroke of
#: 1.5 m 3001 points (a torque rating of 4.5 N m left a valid interval of 6.7 mm at one sample,
#: which the first grid's 1 cm missed), at most FINE_MAX; only the stages without a valid
#: point on the first grid are searched on it (_finer).
FINE_STEP, FINE_MAX = 0.5e-3, 20001
#: Grid points times stages at most, for the DP at every sample (its grid coarser if need be).
FINE_CELLS = 4_000_000
#: Grid steps the second search's DP may move beyond d2_speed per stage: a path at the limit,
#: its stages rounded to the grid, needs up to two more than floor(d2_speed dt / h).
FINE_MARGIN = 2


def speed_limit(prob: Problem) -> float:
    """The statement's bound on |d2dot| [m/s] (infinite without one)."""
    return min((r.bound for r in prob.rates if r.order == 1), default=np.inf)


def _grid(prob: Problem, dt_stage: float, fine: bool = False, cells: int | None = None
          ) -> np.ndarray:
    """The DP's grid over the stroke: two points per stage's move at d2_speed (MIN_GRID to
    MAX_GRID, at most ``cells`` where given), or (fine) the FINE_STEP one."""
    lo, hi = prob.stroke
    if hi <= lo:
        return np.array([lo])
    if fine:
        return np.linspace(lo, hi, int(min(np.ceil((hi - lo) / FINE_STEP) + 1, FINE_MAX)))
    move = speed_limit(prob) * dt_stage
    size = int(np.clip(np.ceil(2 * (hi - lo) / move) + 1, MIN_GRID, MAX_GRID))
    return np.linspace(lo, hi, size if cells is None else max(2, min(size, cells)))


def _grid_arguments(prob: Problem, k: np.ndarray) -> tuple:
    """The C grid functions' arguments up to the grid (ocp.model.cgrid) at samples k."""
    traj, per = prob.traj, prob.per_sample
    return (traj.X[:, k].T, traj.F[:, k].T, branch_signs(prob.branch), per.params, per.bounds,
            per.row_flags(), not per.pose_only(), per.stroke)


def _ratings(prob: Problem) -> np.ndarray | None:
    """The ratings of a peak term's cost max_i |tau_i| / r_i; None for the criterion."""
    return prob.ratings() if prob.weight("peak") else None


def stage_costs(prob: Problem, k: np.ndarray, grid: np.ndarray) -> tuple[np.ndarray, int]:
    """The leading term's stage cost (S, G) at samples k and grid d2, in C (the lower bound's
    grid search, ocp.model.cgrid): the criterion, or with a peak term max_i |tau_i| / r_i; inf
    where d2 is not valid. Also the first stage without a valid grid point (-1 if none), where
    the evaluation stops."""
    return cgrid.grid_costs(*_grid_arguments(prob, k), grid, _ratings(prob))


def reached_path(prob: Problem, k: np.ndarray, grid: np.ndarray, dt_stage: float
                 ) -> tuple[np.ndarray | None, np.ndarray, int, bool]:
    """_path's path through stage_costs' costs, those evaluated only where a path of the
    stages before reaches (cgrid.grid_path: on the default scenario's branch [1, 1] 57 % of the
    grid, 39 % with the clearance and ratings): (path, cost, -1, True), cost inf where not
    evaluated; or (None, cost, the first stage no path reaches, whether it has a valid grid
    point)."""
    return cgrid.grid_path(*_grid_arguments(prob, k), grid, _reach(prob, grid, dt_stage, 0),
                           bool(prob.weight("peak")), _ratings(prob))


@dataclass(frozen=True)
class Guess:
    """The DP path at every sample, and its cost: the integral of the criterion along it, the
    optimum of a relaxation of the branch's OCP (speed limit only, on a grid, integrated on the
    0.2 s stages). Against each feasible branch's OCP optimum it measured -1.7 % to +1.8 % on
    the default, 3 kg, L1 = 1.15 and 1.5 m and 15 s three-penetration cases (at 0.1 s stages
    -1.9 % to +0.7 %, for twice the grid work): close enough to rank branches and to prune
    those more than 5 % above the best (branches.py). tests/methods/test_ocp.py holds every
    estimate within half that margin on those cases (test_estimates_stay_within_half_the_
    prune_margin, test_pruning_keeps_the_best_branch).

    d2, the path made valid at every sample (repair), is computed when first asked for; the
    OCP asks for repaired instead, at the samples its interval search finds not valid
    (problem.Intervals): a branch that is ranked and pruned needs neither, and a solved one
    checks its 9372 samples once, not twice (a check took 1.1-1.8 ms on the 3 kg payload and
    3.5-6.1 ms with the clearance and ratings, by the minute)."""

    prob: Problem
    path: np.ndarray    # [m] the DP path interpolated at every sample, valid at the stages
    estimate: float
    step: float         # [m] the DP grid's spacing
    where: str          # the branch and stroke, for repair's error

    @cached_property
    def d2(self) -> np.ndarray:
        """A valid, speed-limited d2 [m] at every sample (repair of path); GuessError names a
        sample with no valid d2 near the path."""
        return repair(self.prob, self.path, self.step, self.where)

    def repaired(self, guess: np.ndarray, bad: np.ndarray) -> np.ndarray:
        """Valid d2 [m] at the samples ``bad`` of guess (which the caller found not valid), as
        repair moves them: on the path, d2[bad] where bad is every sample repair finds."""
        return moved(self.prob, guess, bad, self.step, self.where)[bad]


def initial_guess(prob: Problem, every_sample: bool = False) -> Guess:
    """The DP path and its estimate, on stages every STAGE_SPACING, or (every_sample) at every
    sample, so that the path is valid at each (its grid as fine as FINE_CELLS allows, at most
    the first one's). Where the first grid finds no path, the second search (_finer);
    InfeasibleError names where no valid, speed-limited path exists at the resolution it
    names."""
    traj = prob.traj
    n = traj.samples
    stride = 1 if every_sample else max(1, round(STAGE_SPACING / traj.dt))
    k = np.unique(np.r_[np.arange(0, n, stride), n - 1])
    dt_stage = stride * traj.dt
    grid = _grid(prob, dt_stage, cells=FINE_CELLS // k.size if every_sample else None)
    path = None
    lazy = parallel.threads_here() == 1
    if lazy:
        # One thread (the branches' guesses side by side, a sweep's worker): only where a path
        # reaches. A branch alone has two, and the whole grid on both took 3.3 against 4.5 ms
        # on the default scenario (5.4 against 5.2 with the clearance and ratings).
        path, cost, stuck, valid = reached_path(prob, k, grid, dt_stage)
        if path is None and not valid:
            # stuck is stage_costs' first stage without a valid grid point: the fine grid's
            # claim there first, which needs no other stage's costs
            _fine_row(prob, k[stuck], _grid(prob, dt_stage, fine=True))
    if path is None:
        # the second search reads the whole grid's costs; the DP on them finds no path where
        # the lazy one found none (the same path: cgrid.grid_path)
        cost, dead = stage_costs(prob, k, grid)
        if dead < 0 and not lazy:
            path = _path(prob, grid, cost, dt_stage)[0]
        if path is None:
            path = _finer(prob, k, dt_stage, grid, cost, dead)
    along = cost[np.arange(k.size), path]
    peak = bool(prob.weight("peak"))
    estimate = float(along.max() if peak else np.trapezoid(along, traj.t[k]))
    return Guess(prob, np.interp(np.arange(n), k, grid[path]), estimate, _step(grid),
                 _where(prob))


def _finer(prob: Problem, k: np.ndarray, dt_stage: float, coarse: np.ndarray,
           cost: np.ndarray, dead: int) -> np.ndarray:
    """The DP's path (grid indices per stage) from the second search, where the DP on the
    first grid (coarse, its stage costs cost up to the stage dead without a valid point, -1 if
    none) found no path; cost is completed in place. Every stage without a
    valid point on it is searched alone on the FINE_STEP grid (about 0.2 ms a stage): one
    without a valid point there either is the claim; at one with, each first-grid point takes
    the cost of the nearest valid fine point within half a step (the repair then moves the
    path onto it). The DP then moves up to FINE_MARGIN grid steps a stage beyond d2_speed: a
    stage it cannot reach is the claim, on that relaxation of the speed limit."""
    finest = _grid(prob, dt_stage, fine=True)
    h = _step(coarse)
    while dead >= 0:
        fine = _fine_row(prob, k[dead], finest)
        ok = np.isfinite(fine)
        near = np.clip(np.rint((finest[ok] - coarse[0]) / h).astype(np.int64), 0,
                       coarse.size - 1)
        keep = np.abs(coarse[near] - finest[ok]) <= h / 2
        row = np.full(coarse.size, np.inf)
        np.minimum.at(row, near[keep], fine[ok][keep])
        cost[dead] = row
        if dead + 1 == k.size:
            break
        rest, later = stage_costs(prob, k[dead + 1:], coarse)
        cost[dead + 1:] = rest
        dead = dead + 1 + later if later >= 0 else -1
    path, stuck = _path(prob, coarse, cost, dt_stage, FINE_MARGIN)
    if path is None:
        raise InfeasibleError(f"no d2 path {_where(prob, coarse)} ({FINE_MARGIN} steps a stage "
                              f"beyond the limit) within d2_speed = {speed_limit(prob)} m/s "
                              f"reaches {prob.traj.describe(int(k[stuck]))}")
    return path


def _fine_row(prob: Problem, sample: int, finest: np.ndarray) -> np.ndarray:
    """The stage cost of one sample on the fine grid; InfeasibleError (the claim, on the fine
    grid) where it has no valid point."""
    fine, none = stage_costs(prob, np.array([sample]), finest)
    if none == 0:
        raise _dead(prob, sample, finest)
    return fine[0]


def _step(grid: np.ndarray) -> float:
    """The grid's spacing [m] (1 for a single point)."""
    return float(grid[1] - grid[0]) if grid.size > 1 else 1.0


def _where(prob: Problem, grid: np.ndarray | None = None) -> str:
    """'on branch [1, 1] in the stroke [0.0, 1.5] m', and the grid's step where given."""
    at = f"on branch {list(prob.branch)} in the stroke {list(prob.stroke)} m"
    return at if grid is None else f"{at} (on a {1e3 * _step(grid):.3g} mm grid)"


def _dead(prob: Problem, sample: int, grid: np.ndarray) -> InfeasibleError:
    """The claim that sample has no valid d2 on grid."""
    groups = ", ".join(g.name for g in prob.per_sample.groups)
    return InfeasibleError(f"no valid d2 {_where(prob, grid)} at "
                           f"{prob.traj.describe(int(sample))} ({groups} applied)")


def _reach(prob: Problem, grid: np.ndarray, dt_stage: float, margin: int) -> int:
    """Grid steps a stage the DP may move: d2_speed dt_stage, at least one, plus margin."""
    return max(1, int(np.floor(min(speed_limit(prob) * dt_stage / _step(grid), grid.size)
                               + 1e-9))) + margin


def _path(prob: Problem, grid: np.ndarray, cost: np.ndarray, dt_stage: float,
          margin: int = 0) -> tuple[np.ndarray | None, int]:
    """The DP's path through cost (stages at most dt_stage [s] apart, over grid), moving
    _reach grid steps a stage: (grid indices per stage, -1), or (None, the first stage no
    such path reaches)."""
    path, stuck = clib.dp_path(cost, _reach(prob, grid, dt_stage, margin),
                               bottleneck=bool(prob.weight("peak")))
    return (None, stuck) if stuck >= 0 else (path, -1)


def repair(prob: Problem, guess: np.ndarray, h: float, where: str) -> np.ndarray:
    """Move samples between DP stages that fell outside the valid set to the nearest valid d2."""
    traj, per = prob.traj, prob.per_sample
    return moved(prob, guess, np.flatnonzero(per.first_valid(traj.X, traj.F, guess[:, None]) < 0),
                 h, where)


def moved(prob: Problem, guess: np.ndarray, bad: np.ndarray, h: float, where: str
          ) -> np.ndarray:
    """guess with the samples ``bad`` moved to the nearest valid d2 within two grid steps h
    [m]; GuessError names the first that has none and carries them all (``samples``: the path
    between two DP stages crossed a gap between valid intervals there;
    initial_guess(every_sample=True) has no such samples)."""
    if not bad.size:
        return guess
    traj, per = prob.traj, prob.per_sample
    offsets = np.linspace(-2 * h, 2 * h, 81)
    offsets = offsets[np.argsort(np.abs(offsets))]
    lo, hi = prob.stroke
    cand = np.clip(guess[bad, None] + offsets[None, :], lo, hi)
    first = per.first_valid(traj.X[:, bad], traj.F[:, bad], cand)
    if (first < 0).any():
        none = bad[first < 0]
        raise GuessError(f"no valid d2 near the DP path {where} at "
                         f"{traj.describe(int(none[0]))}", samples=none)
    out = guess.copy()
    out[bad] = cand[np.arange(bad.size), first]
    return out
