"""A joint trajectory from any method, and the measures every method is judged by."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ocp.base.scenario import Branch, Scenario
from ocp.methods.problem import Problem, statement
from ocp.model.functions import evaluate
from ocp.model.iik import arm_task
from ocp.model.poses import clearances, torques
from ocp.task.planner import Trajectory


class UnreachableError(RuntimeError):
    """A sample of the task that a method cannot reach; the message names time and penetration."""


@dataclass(frozen=True)
class Solution:
    """Q (5, N) of one method on one branch. ``ok`` is False for anything that is not an answer
    (a solver failure, an iteration that did not converge); ``status`` says which."""

    method: str
    branch: Branch
    Q: np.ndarray
    status: str
    ok: bool
    wall_s: float
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def d2(self) -> np.ndarray:
        return self.Q[1]


def objective(t: np.ndarray, tau: np.ndarray) -> float:
    """Time integral of tau3^2 + tau4^2 + tau5^2 by the trapezoid rule [N^2 m^2 s]."""
    return float(np.trapezoid(np.sum(tau**2, axis=0), t))


def task_error(Q: np.ndarray, X: np.ndarray, branch: Branch, p: np.ndarray) -> np.ndarray:
    """|DGM(Q) - X| per sample, position [m] and alpha [rad] in one Euclidean norm."""
    return np.linalg.norm(evaluate("dgm", Q, p) - arm_task(X, branch[0]), axis=0)


def limit_report(prob: Problem, d2: np.ndarray) -> dict[str, Any]:
    """Largest d2 speed and acceleration, d2's range, and whether each constraint group of the
    statement holds on every sample."""
    failed = {v.group for v in prob.check(d2)}
    rates = {f"{r.name}_max": np.abs(r.measure(d2, prob.traj.dt)) for r in prob.rates}
    within = {"stroke": "stroke" not in failed,
              **{r.name: r.name not in failed for r in prob.rates},
              **{g.name: g.name not in failed for g in prob.per_sample.groups}}
    return {
        "d2_max_speed": float(rates["d2_speed_max"].max(initial=0.0)),
        "d2_max_accel": float(rates["d2_accel_max"].max(initial=0.0)),
        "d2_min": float(d2.min()),
        "d2_max": float(d2.max()),
        "within_limits": not failed,
        "within": within,
    }


@dataclass(frozen=True)
class Along:
    """What the measures, tables and figures read along a solution, computed once."""

    tau: np.ndarray        # (3, N) static torques tau3..tau5 [N m] (eq. 23)
    clearance: np.ndarray  # (3, N) clearances of joints 3-5 from the head [m], positive inside

    @property
    def least_clearance(self) -> np.ndarray:
        """(N,) the least of the three [m]."""
        return self.clearance.min(axis=0)


def along(sol: Solution, traj: Trajectory, scenario: Scenario) -> Along:
    """The torques and clearances along sol."""
    p = scenario.robot.params()
    return Along(torques(sol.Q, traj.F, p), clearances(sol.Q, p, scenario.head))


def clearance_report(sol: Solution, traj: Trajectory, scenario: Scenario,
                     c: np.ndarray | None = None) -> dict[str, Any]:
    """The least clearance of joints 3-5 from the head, where and which joint, and whether a
    joint left the head; c: the clearances (3, N) if already computed (Along.clearance)."""
    if c is None:
        c = clearances(sol.Q, scenario.robot.params(), scenario.head)
    k = int(np.argmin(c.min(axis=0)))
    return {"min_clearance_m": float(c[:, k].min()),
            "min_clearance_joint": int(3 + c[:, k].argmin()),
            "min_clearance_at": traj.describe(k), "outside_head": bool(c.min() < 0)}


#: The unit of each measure of a method's summary.json entry (measures), where its name has none.
UNITS = {
    "objective": "N^2 m^2 s (the integral of tau3^2 + tau4^2 + tau5^2 over the inspection)",
    "max_task_error": "m and rad in one Euclidean norm (tip position and alpha)",
    "d2_min": "m", "d2_max": "m", "d2_max_speed": "m/s", "d2_max_accel": "m/s^2",
    "peak_over_rating": "1 (max_i |tau_i| / tau_i_max; for a joint without a rating, |tau_i| "
                        "/ (1 N m))",
    "nlp_objective": "the OCP's objective with the smoothness term (N^2 m^2 s)",
    "dp_estimate": "N^2 m^2 s (the objective of a branch's DP guess, on its grid)",
    "largest_gain": "N^2 m^2 (the criterion at one sample, eq. 24: how far a draw beat it)",
    "largest_gap": "N^2 m^2 (the criterion at one sample above its global minimum)",
    "largest_gap_d2": "m", "objective_global": "N^2 m^2 s",
    "v_max": "m/s (the end effector's)", "a_max": "m/s^2 (the end effector's)",
    "contact_fraction": "1 (the share of the samples in contact)",
    "percent_above": "% (above the lower bound)",
    "max_abs_c4": "1 (|cos theta4|, 1 where the arm is stretched)",
    "K": "1 (eq. 26's task-error gain)",
    "k0": "eq. 26's gradient gain: the joint step per unit of the criterion's gradient",
    "tolerance": "m and rad (the stopping rule |dQ| < tolerance)",
    "iterations": "count (per sample)", "iterations_elsewhere_median": "count (per sample)",
}


def measures(sol: Solution, traj: Trajectory, scenario: Scenario, on: Along | None = None
             ) -> dict[str, Any]:
    """The summary.json entry of one method; on: along(sol, ...) if already computed. A
    method that failed has its status only, and where it left a trajectory (the pointwise
    iteration that did not converge; a failed OCP returns none) that trajectory's measures
    under "last_iterate", for a diagnosis, never as its answer."""
    head = {"status": sol.status, "ok": sol.ok, "branch": list(sol.branch),
            "wall_s": sol.wall_s}
    if not np.isfinite(sol.Q).all():
        return {**head, **sol.info}
    if not sol.ok:
        ok = replace(sol, ok=True)  # measured as if it were an answer, and filed apart
        last = {k: v for k, v in measures(ok, traj, scenario, on).items()
                if k not in head and k not in sol.info}
        return {**head, **sol.info, "last_iterate": last}
    p = scenario.robot.params()
    on = on if on is not None else along(sol, traj, scenario)
    tau = on.tau
    prob = statement(traj, scenario, sol.branch)
    peak = np.abs(tau).max(axis=1)
    out: dict[str, Any] = {
        "objective": objective(traj.t, tau),
        "max_task_error": float(task_error(sol.Q, traj.X, sol.branch, p).max()),
        **limit_report(prob, sol.d2),
        "peak_torque_Nm": [float(x) for x in peak],
        # The peak objective's value: max_i |tau_i| / tau_i_max (1 N m where no rating).
        "peak_over_rating": float((peak / prob.ratings()).max()),
        **clearance_report(sol, traj, scenario, on.clearance),
        "wall_s": sol.wall_s,
        "status": sol.status,
        "ok": sol.ok,
        "branch": list(sol.branch),
    }
    out.update(sol.info)
    return out
