"""The report's intuitive choice (eq. 29): d2 = sqrt(x^2 + y^2), the IGUS base under the tip."""

from __future__ import annotations

import time

import numpy as np

from ocp.base.scenario import BRANCHES, Branch, Scenario
from ocp.methods.solution import Solution, UnreachableError, objective
from ocp.model.poses import poses, torques
from ocp.task.planner import Trajectory


def intuitive_d2(X: np.ndarray) -> np.ndarray:
    """d2 = sqrt(x^2 + y^2) (eq. 29): the IGUS base right under the tip."""
    return np.hypot(X[0], X[1])


def on_branch(traj: Trajectory, scenario: Scenario, branch: Branch) -> Solution:
    """Q = IGM(X, d2 = r, branch) along the trajectory; raises UnreachableError at a bad sample."""
    start = time.perf_counter()
    Q, c4 = poses(traj.X, intuitive_d2(traj.X), branch, scenario.robot.params())
    bad = np.flatnonzero(np.abs(c4) > 1)
    if bad.size:
        k = int(bad[0])
        raise UnreachableError(
            f"intuitive d2 = {Q[1, k]:.4f} m at {traj.describe(k)}: not reachable on branch "
            f"{list(branch)} (|c4| = {abs(c4[k]):.6g} > 1)")
    return Solution("intuitive", branch, Q, "ok", True, time.perf_counter() - start)


def solve(traj: Trajectory, scenario: Scenario, quiet: bool = True) -> Solution:
    """Eq. 29 on the fixed branch with the lowest objective among those reaching every sample;
    a failed Solution naming the first unreachable sample if no branch reaches them all."""
    start = time.perf_counter()
    best, reasons = None, []
    p = scenario.robot.params()
    for b in BRANCHES:
        try:
            sol = on_branch(traj, scenario, b)
        except UnreachableError as exc:
            reasons.append(str(exc))
            continue
        J = objective(traj.t, torques(sol.Q, traj.F, p))
        if best is None or J < best[0]:
            best = (J, sol)
    if best is None:
        return Solution("intuitive", BRANCHES[0], np.full((5, traj.samples), np.nan),
                        f"unreachable: {reasons[0]}", False, time.perf_counter() - start)
    sol = best[1]
    return Solution(sol.method, sol.branch, sol.Q, sol.status, True, time.perf_counter() - start)
