"""Validation of a solution as in the report (section 5), plus certificates it did not have."""

from __future__ import annotations

from typing import Any

import numpy as np

from ocp.analysis.optimum import (
    Optimum,
    Submit,
    bound_constraints,
    global_minimum,
    reach_only,
    restrict,
)
from ocp.base.scenario import BRANCHES, Scenario
from ocp.methods.solution import Solution
from ocp.model import cgrid
from ocp.model.functions import evaluate
from ocp.model.iik import joint_rates, time_derivatives
from ocp.model.poses import branch_signs, criterion, torques
from ocp.task.planner import Trajectory

BEAT_TOL = 1e-9  # relative: a perturbation "beats" the optimum only by more than this


def perturbation(traj: Trajectory, sol: Solution, scenario: Scenario, draws: int = 100,
                 seed: int = 0, spread: float = 0.1) -> dict[str, Any]:
    """Eq. 28: d2 = d2* + spread (rand - 0.5), ``draws`` per sample on the solution's branch.

    Same footing as the iteration, which knows only reachability: draws with |c4| > 1 are
    skipped and counted. Returns counts and the perturbed criterion for the figure.
    """
    rng = np.random.default_rng(seed)
    p = scenario.robot.params()
    d2p = sol.d2[:, None] + spread * (rng.random((traj.samples, draws)) - 0.5)
    # In C, the criterion at the IGM pose without atan2 or sincos, the sample's part once for
    # its 100 draws: the default scenario's 937,200 took 0.17-0.25 s of CPU in NumPy, 0.06-0.08.
    cost, c4 = cgrid.draws(traj.X, traj.F, d2p, branch_signs(sol.branch), p)
    reach = np.abs(c4) <= 1
    cost[~reach] = np.inf
    best = criterion(sol.Q, traj.F, p)
    beaten = cost < (best * (1 - BEAT_TOL) - BEAT_TOL)[:, None]
    gain = np.where(beaten, best[:, None] - cost, 0.0)
    return {
        "seed": seed,
        "draws_per_sample": draws,
        "spread_m": spread,
        "samples": int(traj.samples),
        "unreachable_draws": int((~reach).sum()),
        "samples_beaten": int(beaten.any(axis=1).sum()),
        "largest_gain": float(gain.max()),
        "_cost": np.where(reach, cost, np.nan),
    }


def iteration_minimum(traj: Trajectory, scenario: Scenario, submit: Submit | None = None
                      ) -> Optimum:
    """Per-sample global minimum on every branch over the feasible set the iteration sees
    (reachability only, d2 within 1 m of the stroke): what certificate compares with. It needs
    no solution, so a caller may compute it while the methods run (``submit``: see
    optimum.global_minimum)."""
    lo, hi = scenario.limits.d2
    return global_minimum(reach_only(scenario, BRANCHES, (lo - 1.0, hi + 1.0)), traj.X, traj.F,
                          submit=submit)


def certificate(traj: Trajectory, sol: Solution, scenario: Scenario,
                everywhere: Optimum | None = None) -> dict[str, Any]:
    """Per-sample global minimum on the feasible set the iteration sees (iteration_minimum, or
    ``everywhere`` if given) on the solution's branch and on all branches; where the solution is
    above it the iteration found a local optimum only."""
    p = scenario.robot.params()
    mine = criterion(sol.Q, traj.F, p)
    if everywhere is None:
        everywhere = iteration_minimum(traj, scenario)
    out: dict[str, Any] = {"feasible_set": "|c4| <= 1, d2 in stroke +- 1 m; no joint ranges, "
                                           "ratings or head clearance"}
    for name, branches in (("same_branch", (sol.branch,)), ("all_branches", BRANCHES)):
        opt = restrict(everywhere, branches)
        gap = mine - opt.cost
        local = gap > 1e-6 * np.maximum(1.0, opt.cost)
        k = int(np.argmax(gap))
        out[name] = {
            "local_only_samples": int(local.sum()),
            "largest_gap": float(gap.max()),
            "largest_gap_at": traj.describe(k),
            "largest_gap_d2": {"solution": float(sol.d2[k]), "global": float(opt.d2[k])},
            "objective_global": float(np.trapezoid(opt.cost, traj.t)),
        }
    return out


def lower_bound(traj: Trajectory, scenario: Scenario, submit: Submit | None = None
                ) -> tuple[float, np.ndarray]:
    """Per-sample global minimum of the criterion over the stroke, the joint ranges and every
    branch, with no rate limits and no smoothness, and its time integral: no method can be below
    it. Returns (integral [N^2 m^2 s], per-sample minimum [N^2 m^2]); ``submit``: see
    optimum.global_minimum."""
    cost = global_minimum(bound_constraints(scenario), traj.X, traj.F, submit=submit).cost
    return float(np.trapezoid(cost, traj.t)), cost


def dynamic_torques(traj: Trajectory, sol: Solution, scenario: Scenario) -> np.ndarray:
    """tau3..tau5 (3, N) from the full inverse dynamics along the solution (eq. 19-20 rates)."""
    p, inertia = scenario.robot.params(), scenario.robot.inertia_params()
    d2dot, d2ddot = time_derivatives(sol.d2, traj.dt)
    sign = 1.0 if sol.branch[0] == 1 else -1.0
    Xd, Xdd = traj.Xdot.copy(), traj.Xddot.copy()
    Xd[3] *= sign
    Xdd[3] *= sign
    Qdot, Qddot = joint_rates(sol.Q, Xd, Xdd, d2dot, d2ddot, p)
    return evaluate("inverse_dynamics", sol.Q, Qdot, Qddot, traj.F, p, inertia)[2:5]


def switch_mask(traj: Trajectory, window_s: float) -> np.ndarray:
    """True within window_s of any instant the contact force switches on or off."""
    edges = [t for on, off, _ in traj.dwells for t in (on, off)]
    near = np.zeros(traj.samples, bool)
    for t in edges:
        near |= np.abs(traj.t - t) <= window_s
    return near


def static_vs_dynamic(traj: Trajectory, sol: Solution, scenario: Scenario,
                      window_s: float = 0.05) -> dict[str, Any]:
    """Largest |tau_dynamic - tau_static| [N m], overall and away from the contact switches."""
    st = torques(sol.Q, traj.F, scenario.robot.params())
    dy = dynamic_torques(traj, sol, scenario)
    diff = np.abs(dy - st)
    near = switch_mask(traj, window_s)
    k = int(np.argmax(diff.max(axis=0)))
    away = diff[:, ~near]
    return {
        "v_max": scenario.task.v_max,
        "a_max": scenario.task.a_max,
        "largest_difference_Nm": float(diff.max()),
        "largest_difference_at": traj.describe(k),
        "largest_difference_per_joint_Nm": [float(x) for x in diff.max(axis=1)],
        "away_from_switches_window_s": window_s,
        "largest_difference_away_from_switches_Nm": float(away.max()) if away.size else 0.0,
        "largest_static_torque_Nm": float(np.abs(st).max()),
        "_dynamic": dy,
    }


def switch_jumps(traj: Trajectory, sol: Solution) -> dict[str, Any]:
    """d2 steps between consecutive samples at the contact switches, and elsewhere [m]."""
    step = np.abs(np.diff(sol.d2))
    near = switch_mask(traj, 1.5 * traj.dt)[1:]
    out = {
        "largest_step_at_switch_m": float(step[near].max()) if near.any() else 0.0,
        "largest_step_elsewhere_m": float(step[~near].max()) if (~near).any() else 0.0,
        "dt": traj.dt,
    }
    its = sol.info.get("_iterations_per_sample")
    if its is not None:
        at = switch_mask(traj, 1.5 * traj.dt)
        out["iterations_at_switches_max"] = int(np.max(its[at])) if at.any() else 0
        # None where every sample is at a switch (a coarse dt): no median of nothing
        out["iterations_elsewhere_median"] = float(np.median(its[~at])) if (~at).any() else None
    return out


