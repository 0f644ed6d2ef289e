"""Solve the transcribed d2 problem with IPOPT through CasADi, and judge the answer.

Anything but IPOPT's Solve_Succeeded is a failure: the status and the worst constraint are
reported, and the trajectory is not returned as an answer. A success is checked again on every
sample with the toolkit's own measures (stroke, rates, joint ranges, reachability margin).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ocp.methods.optimal.problem import D2Problem
from ocp.methods.optimal.transcription import (
    NLP,
    knot_stride,
    quasi_interpolant,
    transcribe,
    transcribe_spline,
    valid_bounds,
)
from ocp.methods.solution import Solution, limit_report
from ocp.model.poses import poses

#: Barrier strategy per transcription, measured on the default scenario: with one d2 per sample
#: the KKT solves dominate and monotone is faster (0.63 s against 0.96 s); with the spline the
#: evaluations dominate and adaptive needs fewer iterations (branch [1, 1]: 0.27 s against
#: 0.44 s; [1, 2]: 0.60 s against 0.78 s).
BARRIER = {"samples": {"ipopt.mu_strategy": "monotone"},
           "spline": {"ipopt.mu_strategy": "adaptive", "ipopt.mu_init": 1e-3}}
NEAR_EDGE = 0.05   # [m] samples whose guess is this close to an interval edge get a row at once
MAX_ROUNDS = 6     # active-set rounds of the spline transcription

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

    d2: np.ndarray
    status: str
    success: bool
    iterations: int
    objective: float
    build_s: float
    solve_s: float
    worst: tuple[str, int, float]  # constraint group, sample, violation


def worst_constraint(nlp: NLP, x: np.ndarray, g: np.ndarray) -> tuple[str, int, float]:
    """The constraint group, sample and size of the largest violation (bounds included)."""
    viol_g = np.maximum(nlp.lbg - g, g - nlp.ubg)
    viol_x = np.maximum(nlp.lbx - x, x - nlp.ubx)
    if viol_x.size and viol_x.max() >= (viol_g.max() if viol_g.size else -np.inf):
        k = int(np.argmax(viol_x))
        return "d2 bounds (stroke, reach, joint ranges)", k, float(max(viol_x[k], 0.0))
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
    return Outcome(x, status, bool(stats["success"]) and status == "Solve_Succeeded",
                   int(stats["iter_count"]), float(res["f"]), t1 - t0, t2 - t1,
                   worst_constraint(nlp, x, g))


def solve_samples(prob: D2Problem, d2_guess: np.ndarray, options: dict[str, Any] | None
                  ) -> tuple[np.ndarray, Outcome, dict[str, Any]]:
    """One d2 per sample (transcription.transcribe)."""
    t0 = time.perf_counter()
    nlp = transcribe(prob, d2_guess)
    t1 = time.perf_counter()
    out = run_ipopt(nlp, d2_guess, {**BARRIER["samples"], **(options or {})})
    return out.d2, out, {"transcription": "samples", "transcribe_s": t1 - t0,
                         "variables": int(nlp.lbx.size), "constraints": int(nlp.lbg.size)}


def solve_spline(prob: D2Problem, d2_guess: np.ndarray, knot_spacing: float,
                 options: dict[str, Any] | None) -> tuple[np.ndarray, Outcome, dict[str, Any]]:
    """d2 a cubic B-spline (transcription.transcribe_spline), valid-interval rows added where
    the samples need them until every sample is inside its interval."""
    t0 = time.perf_counter()
    traj = prob.traj
    lo, hi = valid_bounds(prob, d2_guess)
    t_int = time.perf_counter() - t0
    stride = knot_stride(traj.dt, knot_spacing)
    rows = np.flatnonzero(np.minimum(d2_guess - lo, hi - d2_guess) < NEAR_EDGE)
    c0, t_nlp, build, solve_s, iters = None, 0.0, 0.0, 0.0, 0
    rnd = 0
    for rnd in range(1, MAX_ROUNDS + 1):  # noqa: B007 - reported after the loop
        t1 = time.perf_counter()
        nlp, ev = transcribe_spline(prob, stride, rows, (lo, hi))
        if c0 is None:
            c0 = quasi_interpolant(d2_guess, stride, ev.m)
        t_nlp += time.perf_counter() - t1
        out = run_ipopt(nlp, c0, {**BARRIER["spline"], **(options or {})})
        build, solve_s, iters = build + out.build_s, solve_s + out.solve_s, iters + out.iterations
        d2 = ev.d2(out.d2)
        if not out.success:
            break
        bad = np.flatnonzero((d2 < lo) | (d2 > hi))
        if not bad.size:
            break
        near = (bad[:, None] + np.arange(-stride, stride + 1)[None, :]).ravel()
        rows = np.union1d(rows, np.clip(near, 0, traj.samples - 1))
        c0 = out.d2
    else:
        out = Outcome(out.d2, "interval rows still violated after active-set rounds", False,
                      out.iterations, out.objective, out.build_s, out.solve_s,
                      ("valid d2 interval", int(bad[0]), float(np.maximum(lo - d2, d2 - hi).max())))
    total = Outcome(out.d2, out.status, out.success, iters, out.objective, build, solve_s,
                    out.worst)
    info = {"transcription": "spline", "knot_stride_samples": stride, "active_set_rounds": rnd,
            "interval_rows": int(rows.size), "intervals_s": t_int, "transcribe_s": t_nlp,
            "variables": int(nlp.lbx.size), "constraints": int(nlp.lbg.size)}
    return d2, total, info


def solve(prob: D2Problem, d2_guess: np.ndarray, options: dict[str, Any] | None = None,
          transcription: str = "spline", knot_spacing: float = 0.1) -> Solution:
    """Solve one branch's problem from a valid guess; ``ok`` only for a verified success."""
    start = time.perf_counter()
    if transcription == "samples":
        d2, out, tinfo = solve_samples(prob, d2_guess, options)
    elif transcription == "spline":
        d2, out, tinfo = solve_spline(prob, d2_guess, knot_spacing, options)
    else:
        raise ValueError(f"unknown transcription {transcription!r}")
    Q, c4 = poses(prob.traj.X, d2, prob.branch, prob.params)
    wall = time.perf_counter() - start
    info: dict[str, Any] = {
        "ipopt_status": out.status, "ipopt_iterations": out.iterations,
        "build_s": out.build_s, "solve_s": out.solve_s, "nlp_objective": out.objective,
        **tinfo,
    }
    traj = prob.traj
    if not out.success:
        name, k, v = out.worst
        if name.endswith("(spline)"):
            k = min(k * tinfo.get("knot_stride_samples", 1), traj.samples - 1)
        status = (f"IPOPT {out.status}; worst constraint {name} at "
                  f"{traj.describe(min(k, traj.samples - 1))}, violated by {v:.3g}")
        return Solution("ocp", prob.branch, Q, status, False, wall, info)
    check = limit_report(Q, traj.dt, prob.limits)
    info["max_abs_c4"] = float(np.abs(c4).max())
    failed = [k for k, ok in check["within"].items() if not ok]
    if info["max_abs_c4"] > 1 - prob.reach_margin + 1e-9:
        failed.append("reach margin")
    if failed:
        status = f"IPOPT {out.status} but the check on every sample fails: {', '.join(failed)}"
        return Solution("ocp", prob.branch, Q, status, False, wall, info)
    return Solution("ocp", prob.branch, Q, out.status, True, wall, info)
