"""The whole-trajectory method (`ocp`): the statement on each branch, the best feasible kept.

Per branch: the statement (ocp.methods.problem), a dynamic-programming initial guess (guess),
the transcription and the NLP solver chosen in the scenario (solvers). "auto" ranks the branches
by their guess and keeps the feasible one with the lowest objective; every branch's outcome is
reported. A branch that is neither solved nor shown worse (not proven infeasible, not pruned,
and its estimate below the best objective or none) leaves the OCP without an answer: the best
solved branch is then filed as a last iterate, not as the optimum over the branches. The
guess is made valid between its stages (Guess.repaired) only on a branch that is solved: where
its path cannot be made valid (it crossed a gap between valid intervals between two stages),
the DP is made again with a stage at every sample, and a branch whose path still cannot be, or
whose DP could not decide (GuessError), is reported as not solved, never as infeasible (a claim
about the guess, not the problem); a pruned branch's path is not checked.
"""

from __future__ import annotations

import sys
import time
from typing import Any

import numpy as np

from ocp.base import parallel
from ocp.base.scenario import BRANCHES, Branch, Scenario
from ocp.methods.optimal import solvers
from ocp.methods.optimal.guess import Guess, initial_guess
from ocp.methods.problem import GuessError, InfeasibleError, Problem, statement
from ocp.methods.solution import Solution
from ocp.task.planner import Trajectory

#: A branch whose DP estimate exceeds the best solved objective by more than this fraction is
#: not solved. Safe as long as no estimate lies more than this above its own branch's optimum;
#: measured at most +1.8 % (guess.Guess;
#: tests/methods/test_ocp.py::test_pruning_keeps_the_best_branch).
PRUNE_MARGIN = 0.05
#: How a branch's status begins where it is shown to hold no better answer than those solved.
SHOWN_WORSE = ("infeasible", "pruned")


def _failed(branch: Branch, traj: Trajectory, status: str, start: float) -> Solution:
    return Solution("ocp", branch, np.full((5, traj.samples), np.nan), status, False,
                    time.perf_counter() - start)


def solve_branch(traj: Trajectory, scenario: Scenario, branch: Branch,
                 guess: Guess | None = None, prob: Problem | None = None) -> Solution:
    """The OCP on one branch (prob: its statement, if the caller has it); a failure
    (infeasible, IPOPT, check) is a Solution with ok False."""
    start = time.perf_counter()
    prob = prob or statement(traj, scenario, branch)

    def solved(g: Guess) -> Solution:
        # the DP path, made valid between the stages where the interval search finds it is not
        # (Guess.repaired): the search checks every sample anyway
        return solvers.solve(prob, g.path, transcription=scenario.ocp.transcription,
                             knot_spacing=scenario.ocp.knot_spacing,
                             solver=scenario.ocp.solver, repair=g.repaired)

    try:
        guess = guess or initial_guess(prob)
        t_guess = time.perf_counter() - start
        try:
            sol = solved(guess)
        except GuessError as exc:
            # the path crossed a gap between valid intervals between two stages (a fast axis:
            # d2_speed = 0.5 m/s with the clearance): the DP again at every sample
            if not exc.samples.size:
                raise
            t0 = time.perf_counter()
            guess = initial_guess(prob, every_sample=True)
            t_guess += time.perf_counter() - t0
            sol = solved(guess)
    except InfeasibleError as exc:
        return _failed(branch, traj, f"infeasible: {exc}", start)
    except GuessError as exc:
        return _failed(branch, traj, f"not solved: {exc}", start)
    info = {**sol.info, "guess_s": t_guess, "dp_estimate": guess.estimate}
    return Solution(sol.method, sol.branch, sol.Q, sol.status, sol.ok,
                    time.perf_counter() - start, info)


def branch_guesses(traj: Trajectory, scenario: Scenario, branches: tuple[Branch, ...],
                   probs: dict[Branch, Problem] | None = None
                   ) -> list[tuple[Branch, Guess | InfeasibleError | GuessError, float]]:
    """Each branch's DP guess (or why it has none) and its wall time [s], on parallel.threads()
    threads (measured 15 -> 8 ms on the default scenario's two feasible branches): the DP's work
    is C calls and NumPy, which release the GIL. probs: the branches' statements, if the caller
    has them."""
    def one(b: Branch) -> tuple[Branch, Guess | InfeasibleError | GuessError, float]:
        t0 = time.perf_counter()
        try:
            guess: Guess | InfeasibleError | GuessError = initial_guess(
                probs[b] if probs else statement(traj, scenario, b))
        except (InfeasibleError, GuessError) as exc:
            guess = exc
        return b, guess, time.perf_counter() - t0

    return parallel.map_items(one, branches)


def solve(traj: Trajectory, scenario: Scenario, quiet: bool = True) -> Solution:
    """The OCP on the configured branch, or ("auto") on every branch that can win."""
    return solve_branches(traj, scenario, quiet, PRUNE_MARGIN)


def solve_branches(traj: Trajectory, scenario: Scenario, quiet: bool, prune_margin: float
                   ) -> Solution:
    """Branches ranked by their DP estimate and solved best first; one whose estimate exceeds
    the best objective so far by more than prune_margin is reported as pruned, not solved."""
    start = time.perf_counter()
    branches = (scenario.ocp.branch,) if scenario.ocp.branch else BRANCHES
    # one statement per branch for its guess, its solve and its objective
    probs = {b: statement(traj, scenario, b) for b in branches}
    tried: dict[str, dict[str, Any]] = {}
    guesses: dict[Branch, Guess] = {}
    guess_s: dict[Branch, float] = {}
    for b, guess, wall in branch_guesses(traj, scenario, branches, probs):
        if isinstance(guess, InfeasibleError | GuessError):
            what = "infeasible" if isinstance(guess, InfeasibleError) else "not solved"
            tried[f"{b[0]}{b[1]}"] = {"status": f"{what}: {guess}", "ok": False,
                                      "wall_s": wall}
        else:
            guesses[b], guess_s[b] = guess, wall
    best: Solution | None = None
    best_J = np.inf
    for b in sorted(guesses, key=lambda b: guesses[b].estimate):
        key, g = f"{b[0]}{b[1]}", guesses[b]
        if g.estimate > (1 + prune_margin) * best_J:
            tried[key] = {"status": f"pruned: DP estimate {g.estimate:.1f} exceeds the best "
                                    f"objective {best_J:.1f} by more than {prune_margin:.0%}",
                          "ok": False, "wall_s": guess_s[b], "guess_s": guess_s[b],
                          "dp_estimate": g.estimate}
            continue
        sol = solve_branch(traj, scenario, b, g, probs[b])
        entry: dict[str, Any] = {"status": sol.status, "ok": sol.ok,
                                 "wall_s": guess_s[b] + sol.wall_s, "guess_s": guess_s[b],
                                 "dp_estimate": g.estimate}
        if sol.ok:
            J = probs[b].value(sol.d2, sol.Q)
            entry["objective"] = J
            if J < best_J:
                best, best_J = sol, J
        tried[key] = entry
        if not quiet:
            print(f"ocp: branch {list(b)}: {sol.status} ({sol.wall_s:.2f} s)", flush=True,
                  file=sys.stderr)
    tried = {f"{b[0]}{b[1]}": tried[f"{b[0]}{b[1]}"] for b in branches}
    wall = time.perf_counter() - start
    if best is None:
        reasons = "; ".join(f"branch {k}: {v['status']}" for k, v in tried.items())
        # Infeasible is a claim about the problem; a solver's failure on a branch is not one.
        proven = all(v["status"].startswith(SHOWN_WORSE) for v in tried.values())
        head = "no feasible branch" if proven else "no branch solved"
        return Solution("ocp", branches[0], np.full((5, traj.samples), np.nan),
                        f"{head} ({reasons})", False, wall, {"branches": tried})
    info = {**best.info, "guess_s": guess_s[best.branch], "branches": tried,
            "branch_wall_s": guess_s[best.branch] + best.wall_s}
    open_ = unsettled(tried, best_J)
    if open_:
        # the best solved branch is not shown best: its trajectory is kept as the last
        # iterate (measures), never as the OCP's answer
        k, v = open_[0]
        why = (f"its DP estimate {v['dp_estimate']:.4g} is below" if "dp_estimate" in v else
               "it has no estimate to compare with")
        return Solution("ocp", best.branch, best.Q,
                        f"no optimum over the branches: branch [{k[0]}, {k[1]}] is not solved "
                        f"({v['status']}) and {why} the objective {best_J:.4g} of branch "
                        f"{list(best.branch)}, the best solved", False, wall, info)
    return Solution("ocp", best.branch, best.Q, best.status, True, wall, info)


def unsettled(tried: dict[str, dict[str, Any]], best_J: float) -> list[tuple[str, dict]]:
    """The branches that neither were solved nor are shown worse than best_J: not proven
    infeasible, not pruned, and a DP estimate below best_J or none (their guess failed)."""
    return [(k, v) for k, v in tried.items()
            if not v["ok"] and not v["status"].startswith(SHOWN_WORSE)
            and v.get("dp_estimate", -np.inf) < best_J]
