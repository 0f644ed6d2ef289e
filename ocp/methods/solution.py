"""A joint trajectory from any method, and the measures every method is judged by."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ocp.base.scenario import Branch, Limits, Scenario
from ocp.model.functions import evaluate
from ocp.model.iik import arm_task
from ocp.model.poses import within_ranges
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


def d2_speed(d2: np.ndarray, dt: float) -> np.ndarray:
    """Forward differences (d2[k+1] - d2[k]) / dt, (N-1,) [m/s]."""
    return np.diff(d2) / dt


def d2_accel(d2: np.ndarray, dt: float) -> np.ndarray:
    """Central second differences (d2[k+1] - 2 d2[k] + d2[k-1]) / dt^2, (N-2,) [m/s^2]."""
    return np.diff(d2, 2) / dt**2


def torques(Q: np.ndarray, F: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Static holding torques tau3..tau5 (3, N) [N m] (eq. 23)."""
    return evaluate("static_torques", Q, F, p)


def objective(t: np.ndarray, tau: np.ndarray) -> float:
    """Time integral of tau3^2 + tau4^2 + tau5^2 by the trapezoid rule [N^2 m^2 s]."""
    return float(np.trapezoid(np.sum(tau**2, axis=0), t))


def task_error(Q: np.ndarray, X: np.ndarray, branch: Branch, p: np.ndarray) -> np.ndarray:
    """|DGM(Q) - X| per sample, position [m] and alpha [rad] in one Euclidean norm."""
    return np.linalg.norm(evaluate("dgm", Q, p) - arm_task(X, branch[0]), axis=0)


SPEED_TOL = 1e-9  # relative slack when comparing measured rates with the limits


def limit_report(Q: np.ndarray, dt: float, limits: Limits) -> dict[str, Any]:
    """Largest d2 speed and acceleration, and whether stroke, rates and ranges all hold."""
    v, a = d2_speed(Q[1], dt), d2_accel(Q[1], dt)
    vmax = float(np.abs(v).max()) if v.size else 0.0
    amax = float(np.abs(a).max()) if a.size else 0.0
    in_ranges = bool(within_ranges(Q, limits, tol=1e-9).all())
    speed_ok = vmax <= limits.d2_speed * (1 + SPEED_TOL)
    accel_ok = amax <= limits.d2_accel * (1 + SPEED_TOL)
    return {
        "d2_max_speed": vmax,
        "d2_max_accel": amax,
        "d2_min": float(Q[1].min()),
        "d2_max": float(Q[1].max()),
        "within_limits": bool(in_ranges and speed_ok and accel_ok),
        "within": {"stroke_and_joint_ranges": in_ranges, "d2_speed": bool(speed_ok),
                   "d2_accel": bool(accel_ok)},
    }


def measures(sol: Solution, traj: Trajectory, scenario: Scenario) -> dict[str, Any]:
    """The summary.json entry of one method (status only if it produced no trajectory)."""
    if not np.isfinite(sol.Q).all():
        return {"status": sol.status, "ok": sol.ok, "branch": list(sol.branch),
                "wall_s": sol.wall_s, **sol.info}
    p = scenario.robot.params()
    tau = torques(sol.Q, traj.F, p)
    out: dict[str, Any] = {
        "objective": objective(traj.t, tau),
        "max_task_error": float(task_error(sol.Q, traj.X, sol.branch, p).max()),
        **limit_report(sol.Q, traj.dt, scenario.limits),
        "peak_abs_tau": [float(x) for x in np.abs(tau).max(axis=1)],
        "wall_s": sol.wall_s,
        "status": sol.status,
        "ok": sol.ok,
        "branch": list(sol.branch),
    }
    out.update(sol.info)
    return out
