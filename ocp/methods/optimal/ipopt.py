"""Solve a transcribed statement with IPOPT through CasADi, and judge the answer.

Anything but IPOPT's Solve_Succeeded is a failure: the status and the worst constraint are
reported, and the trajectory is not returned as an answer. A success is checked again on every
sample against the statement (ocp.methods.problem.Problem.check).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ocp.methods.optimal.nlp import NLP, Transcription
from ocp.methods.optimal.peak import PeakSpline
from ocp.methods.optimal.samples import Samples
from ocp.methods.optimal.spline import Spline
from ocp.methods.problem import Problem
from ocp.methods.solution import Solution
from ocp.model.poses import poses

TRANSCRIPTIONS: dict[str, type] = {"samples": Samples, "spline": Spline}
MAX_ROUNDS = 6     # solves of one transcription that may refine itself (an active set)

IPOPT_OPTIONS: dict[str, Any] = {
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "print_time": False,
    "ipopt.tol": 1e-8,
    "ipopt.max_iter": 500,
    "ipopt.jac_d_constant": "yes",  # the rows are linear
    "ipopt.linear_solver": "mumps",
    # No bound relaxation: projecting a relaxed x back onto its bounds after the solve moves it
    # by ~1e-8 m, which the second difference / dt^2 amplifies past the acceleration limit.
    "ipopt.bound_relax_factor": 0.0,
    # The default 1e-4 (absolute) would let |d2ddot| exceed a 0.1 m/s^2 limit by 0.1 %.
    "ipopt.constr_viol_tol": 1e-9,
    # The stage functions are compiled without CasADi derivatives; the NLP's are given by hand,
    # so CasADi must not build its own gradient for the multipliers of p and x.
    "calc_lam_p": False,
    "calc_lam_x": False,
}


@dataclass(frozen=True)
class Outcome:
    """What IPOPT returned, before judging it."""

    x: np.ndarray
    status: str
    success: bool
    iterations: int
    objective: float
    build_s: float
    solve_s: float
    worst: tuple[str, int, float]  # constraint group, row in it, violation
    evaluations_s: dict[str, float]  # CasADi's wall time per NLP function (nlp_f, ...)


def worst_constraint(nlp: NLP, x: np.ndarray, g: np.ndarray) -> tuple[str, int, float]:
    """The constraint group, row and size of the largest violation (bounds of x included)."""
    viol_g = np.maximum(nlp.lbg - g, g - nlp.ubg)
    viol_x = np.maximum(nlp.lbx - x, x - nlp.ubx)
    if viol_x.size and viol_x.max() >= (viol_g.max() if viol_g.size else -np.inf):
        k = int(np.argmax(viol_x))
        return "bounds", k, float(max(viol_x[k], 0.0))
    k = int(np.argmax(viol_g))
    for name, a, b in nlp.groups:
        if a <= k < b:
            return name, k - a, float(max(viol_g[k], 0.0))
    return "g", k, float(viol_g[k])


def run_ipopt(nlp: NLP, x0: np.ndarray, options: dict[str, Any] | None = None) -> Outcome:
    """Build the IPOPT solver for nlp and solve from x0."""
    t0 = time.perf_counter()
    opts = {**IPOPT_OPTIONS, **nlp.derivatives, **(options or {})}
    solver = ca.nlpsol("d2_ocp", "ipopt", {"x": nlp.x, "p": nlp.p, "f": nlp.f, "g": nlp.g},
                       opts)
    t1 = time.perf_counter()
    res = solver(x0=np.clip(x0, nlp.lbx, nlp.ubx), p=nlp.p_value, lbx=nlp.lbx, ubx=nlp.ubx,
                 lbg=nlp.lbg, ubg=nlp.ubg)
    t2 = time.perf_counter()
    stats = solver.stats()
    x = np.array(res["x"]).ravel()
    g = np.array(res["g"]).ravel()
    status = stats["return_status"]
    evals = {k[len("t_wall_"):]: float(v) for k, v in stats.items()
             if k.startswith("t_wall_nlp_")}
    return Outcome(x, status, bool(stats["success"]) and status == "Solve_Succeeded",
                   int(stats["iter_count"]), float(res["f"]), t1 - t0, t2 - t1,
                   worst_constraint(nlp, x, g), evals)


def solve(prob: Problem, d2_guess: np.ndarray, options: dict[str, Any] | None = None,
          transcription: str = "spline", knot_spacing: float = 0.1) -> Solution:
    """Solve one branch's statement from a valid guess; ``ok`` only for a verified success."""
    start = time.perf_counter()
    if transcription not in TRANSCRIPTIONS:
        raise ValueError(f"unknown transcription {transcription!r}")
    intervals = prob.valid_intervals(d2_guess)
    t_int = time.perf_counter() - start
    if prob.weight("peak"):
        # The epigraph on the spline; "samples" means a knot at every sample.
        spacing = prob.traj.dt if transcription == "samples" else knot_spacing
        tr: Transcription = PeakSpline(prob, d2_guess, intervals, spacing)
    else:
        tr = TRANSCRIPTIONS[transcription](prob, d2_guess, intervals, knot_spacing)
    t_nlp = time.perf_counter() - start - t_int
    x0, build, solve_s, iters = tr.x0(), 0.0, 0.0, 0
    evals: dict[str, float] = {}
    for _ in range(MAX_ROUNDS):
        out = run_ipopt(tr.nlp, x0, {**tr.options, **(options or {})})
        build, solve_s, iters = build + out.build_s, solve_s + out.solve_s, iters + out.iterations
        evals = {k: evals.get(k, 0.0) + v for k, v in out.evaluations_s.items()}
        d2 = tr.samples(out.x)
        if not out.success:
            break
        t1 = time.perf_counter()
        refined = tr.refine(d2)
        t_nlp += time.perf_counter() - t1
        if not refined:
            break
        x0 = out.x
    else:
        out = Outcome(out.x, "per-sample rows still violated after the active-set rounds", False,
                      out.iterations, out.objective, out.build_s, out.solve_s, out.worst,
                      out.evaluations_s)
    traj = prob.traj
    Q, c4 = poses(traj.X, d2, prob.branch, prob.params)
    info: dict[str, Any] = {
        "ipopt_status": out.status, "ipopt_iterations": iters, "build_s": build,
        "solve_s": solve_s, "nlp_objective": out.objective, "transcription": tr.name,
        "intervals_s": t_int, "transcribe_s": t_nlp, "evaluations_s": evals, **tr.info(),
        "max_abs_c4": float(np.abs(c4).max()),
    }
    wall = time.perf_counter() - start
    if not out.success:
        name, row, v = out.worst
        k = tr.sample_of(name, row)
        status = (f"IPOPT {out.status}; worst constraint {name} at "
                  f"{traj.describe(min(k, traj.samples - 1))}, violated by {v:.3g}")
        return Solution("ocp", prob.branch, Q, status, False, wall, info)
    failed = prob.check(d2)
    if failed:
        status = (f"IPOPT {out.status} but the check on every sample fails: "
                  + "; ".join(prob.describe(v) for v in failed))
        return Solution("ocp", prob.branch, Q, status, False, wall, info)
    return Solution("ocp", prob.branch, Q, out.status, True, wall, info)
