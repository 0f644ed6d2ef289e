"""The whole-trajectory method (`ocp`): the d2 problem on each branch, the best feasible kept.

Per branch: a dynamic-programming initial guess (ocp.guess), the transcription around it
(ocp.transcription) and IPOPT (ocp.solver). "auto" tries every branch and keeps the feasible one
with the lowest objective; every branch's outcome is reported.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from . import solver
from .guess import initial_guess
from .planner import Trajectory
from .problem import problem
from .scenario import BRANCHES, Branch, Scenario
from .solution import Solution, objective, torques
from .transcription import InfeasibleError


def solve_branch(traj: Trajectory, scenario: Scenario, branch: Branch) -> Solution:
    """The OCP on one branch; a failure (infeasible, IPOPT, check) is a Solution with ok False."""
    start = time.perf_counter()
    try:
        guess = initial_guess(traj, scenario, branch)
    except InfeasibleError as exc:
        return Solution("ocp", branch, np.full((5, traj.samples), np.nan), f"infeasible: {exc}",
                        False, time.perf_counter() - start)
    t_guess = time.perf_counter() - start
    try:
        sol = solver.solve(problem(traj, scenario, branch), guess,
                           transcription=scenario.ocp.transcription,
                           knot_spacing=scenario.ocp.knot_spacing)
    except InfeasibleError as exc:
        return Solution("ocp", branch, np.full((5, traj.samples), np.nan), f"infeasible: {exc}",
                        False, time.perf_counter() - start)
    info = {**sol.info, "guess_s": t_guess}
    return Solution(sol.method, sol.branch, sol.Q, sol.status, sol.ok,
                    time.perf_counter() - start, info)


def solve(traj: Trajectory, scenario: Scenario, quiet: bool = True) -> Solution:
    """The OCP on the configured branch, or on every branch ("auto") keeping the best success."""
    start = time.perf_counter()
    branches = (scenario.ocp.branch,) if scenario.ocp.branch else BRANCHES
    p = scenario.robot.params()
    tried: dict[str, dict[str, Any]] = {}
    best: Solution | None = None
    best_J = np.inf
    for b in branches:
        sol = solve_branch(traj, scenario, b)
        entry: dict[str, Any] = {"status": sol.status, "ok": sol.ok, "wall_s": sol.wall_s}
        if sol.ok:
            J = objective(traj.t, torques(sol.Q, traj.F, p))
            entry["objective"] = J
            if J < best_J:
                best, best_J = sol, J
        tried[f"{b[0]}{b[1]}"] = entry
        if not quiet:
            print(f"ocp: branch {list(b)}: {sol.status} ({sol.wall_s:.2f} s)", flush=True,
                  file=__import__("sys").stderr)
    wall = time.perf_counter() - start
    if best is None:
        reasons = "; ".join(f"branch {k}: {v['status']}" for k, v in tried.items())
        return Solution("ocp", branches[0], np.full((5, traj.samples), np.nan),
                        f"no feasible branch ({reasons})", False, wall, {"branches": tried})
    return Solution("ocp", best.branch, best.Q, best.status, True, wall,
                    {**best.info, "branches": tried, "branch_wall_s": best.wall_s})
