"""Poses over the redundant d2: reachability, joint ranges, criterion, global optimum per sample.

Everything is vectorised with the generated NumPy path: X has shape (4, ...) and d2 broadcasts
against the trailing axes, so a whole trajectory times a d2 grid is one evaluation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocp.base.scenario import BRANCHES, Branch, Limits, Scenario
from ocp.model.functions import evaluate

GRID = 241          # d2 grid points over the stroke for the global search
GOLDEN_STEPS = 48   # golden-section refinements of the best grid cell (shrinks it by 1e-10)


def branch_signs(branch: Branch) -> tuple[float, float]:
    """(si, sj) of the generated IGM: +1 for index 1, -1 for index 2 (eq. 7-8)."""
    i, j = branch
    return (1.0 if i == 1 else -1.0, 1.0 if j == 1 else -1.0)


def poses(X: np.ndarray, d2: np.ndarray, branch: Branch, p: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray]:
    """Q (5, ...) and c4 (...) of the IGM at X (4, ...) and d2 (...) on one branch."""
    si, sj = branch_signs(branch)
    out = evaluate("igm", X, np.asarray(d2, float)[None], np.array([si]), np.array([sj]), p)
    return out[:5], out[5]


def wrap_into(theta: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """theta shifted by a multiple of 2 pi into [lo, hi] where possible (unchanged otherwise)."""
    shifted = lo + np.mod(theta - lo, 2 * np.pi)
    return np.where(shifted <= hi, shifted, theta)


def within_ranges(Q: np.ndarray, limits: Limits, tol: float = 0.0) -> np.ndarray:
    """True where d2 is in the stroke and every given joint range holds (theta1 modulo 2 pi)."""
    lo, hi = limits.d2
    ok = (Q[1] >= lo - tol) & (Q[1] <= hi + tol)
    for joint, (a, b) in limits.joint_ranges().items():
        th = Q[joint - 1]
        if joint == 1:
            th = wrap_into(th, a, b)
        ok &= (th >= a - tol) & (th <= b + tol)
    return ok


def valid(X: np.ndarray, d2: np.ndarray, branch: Branch, scenario: Scenario,
          limits: Limits | None = None, c4_max: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(Q, ok): the poses and where they exist (|c4| <= c4_max) within stroke and joint ranges
    (of ``limits``, default the scenario's)."""
    Q, c4 = poses(X, d2, branch, scenario.robot.params())
    return Q, (np.abs(c4) <= c4_max) & within_ranges(Q, limits or scenario.limits)


def criterion(Q: np.ndarray, F: np.ndarray, p: np.ndarray) -> np.ndarray:
    """tau3^2 + tau4^2 + tau5^2 (eq. 24) [N^2 m^2] at poses Q (5, ...) and forces F (3, ...)."""
    return evaluate("criterion", Q, F, p)[0]


def reachable_intervals(X: np.ndarray, branch: Branch, scenario: Scenario,
                        grid: int = 1501) -> list[tuple[float, float]]:
    """Maximal d2 intervals where the pose on ``branch`` is valid (edges to 1e-9 m)."""
    lo, hi = scenario.limits.d2
    d2 = np.linspace(lo, hi, grid)
    _, ok = valid(X[:, None], d2, branch, scenario)

    def edge(a: float, b: float) -> float:
        # a valid, b not: bisect the boundary between them.
        for _ in range(60):
            m = 0.5 * (a + b)
            if valid(X, np.array(m), branch, scenario)[1]:
                a = m
            else:
                b = m
            if abs(b - a) < 1e-10:
                break
        return a

    out = []
    k = 0
    while k < grid:
        if not ok[k]:
            k += 1
            continue
        start = k
        while k + 1 < grid and ok[k + 1]:
            k += 1
        a = d2[start] if start == 0 else edge(d2[start], d2[start - 1])
        b = d2[k] if k == grid - 1 else edge(d2[k], d2[k + 1])
        out.append((float(a), float(b)))
        k += 1
    return out


@dataclass(frozen=True)
class Optimum:
    """Per-sample global minimum of the criterion over d2 on the best valid branch."""

    d2: np.ndarray       # (S,) [m], NaN where nothing is valid
    branch: np.ndarray   # (S, 2) branch [i, j] of the minimum, 0 where nothing is valid
    cost: np.ndarray     # (S,) [N^2 m^2], inf where nothing is valid
    per_branch: dict[Branch, tuple[np.ndarray, np.ndarray]]  # branch -> (d2, cost)


def _objective(X: np.ndarray, F: np.ndarray, d2: np.ndarray, branch: Branch,
               scenario: Scenario, limits: Limits, c4_max: float) -> np.ndarray:
    Q, ok = valid(X, d2, branch, scenario, limits, c4_max)
    return np.where(ok, criterion(Q, F, scenario.robot.params()), np.inf)


def branch_minimum(X: np.ndarray, F: np.ndarray, branch: Branch, scenario: Scenario,
                   limits: Limits | None = None, grid: int = GRID, c4_max: float = 1.0
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Global minimum over the stroke on one branch for samples X (4, S), F (3, S): (d2, cost).

    A grid over the whole stroke finds the best cell; golden-section search refines it. Cells
    next to an invalid grid point are refined too, so an optimum on a range edge is found.
    """
    limits = limits or scenario.limits
    lo, hi = limits.d2
    S = X.shape[1]
    g = np.linspace(lo, hi, grid)
    Xs, Fs = X[:, :, None], F[:, :, None]
    cost = _objective(Xs, Fs, np.broadcast_to(g, (S, grid)), branch, scenario, limits, c4_max)
    k = np.argmin(cost, axis=1)
    best = cost[np.arange(S), k]
    a = g[np.clip(k - 1, 0, grid - 1)]
    b = g[np.clip(k + 1, 0, grid - 1)]
    ratio = (np.sqrt(5) - 1) / 2
    x1, x2 = b - ratio * (b - a), a + ratio * (b - a)
    f1 = _objective(X, F, x1, branch, scenario, limits, c4_max)
    f2 = _objective(X, F, x2, branch, scenario, limits, c4_max)
    for _ in range(GOLDEN_STEPS):
        left = f1 < f2
        b = np.where(left, x2, b)
        a = np.where(left, a, x1)
        x2n = np.where(left, x1, a + ratio * (b - a))
        x1n = np.where(left, b - ratio * (b - a), x2)
        f_new = _objective(X, F, np.where(left, x1n, x2n), branch, scenario, limits, c4_max)
        f1, f2 = np.where(left, f_new, f2), np.where(left, f1, f_new)
        x1, x2 = x1n, x2n
    xm = np.where(f1 < f2, x1, x2)
    fm = np.minimum(f1, f2)
    better = fm < best
    d2 = np.where(better, xm, g[k])
    cost = np.where(better, fm, best)
    return np.where(np.isfinite(cost), d2, np.nan), cost


def global_minimum(X: np.ndarray, F: np.ndarray, scenario: Scenario,
                   branches: tuple[Branch, ...] = BRANCHES, limits: Limits | None = None
                   ) -> Optimum:
    """Per-sample global minimum over the stroke and every branch (no smoothness, no speed)."""
    per = {b: branch_minimum(X, F, b, scenario, limits) for b in branches}
    costs = np.stack([per[b][1] for b in branches])
    k = np.argmin(costs, axis=0)
    S = X.shape[1]
    cost = costs[k, np.arange(S)]
    d2 = np.stack([per[b][0] for b in branches])[k, np.arange(S)]
    br = np.array(branches)[k]
    br[~np.isfinite(cost)] = 0
    return Optimum(np.where(np.isfinite(cost), d2, np.nan), br, cost, per)
