"""Solve a transcribed statement with the chosen NLP solver, and judge the answer.

The solvers: the banded interior point (interior) where the transcription has a banded form
(the spline transcription of the integral objective), IPOPT through CasADi (ipopt) as the
reference and for the rest. Anything but the solver's own success is a failure: the status and
the worst constraint are reported, and the trajectory is not returned as an answer. A success is
checked again on every sample against the statement (ocp.methods.problem.Problem.check).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ocp.base.scenario import KEYS, SOLVERS
from ocp.methods.optimal import interior, ipopt
from ocp.methods.optimal.nlp import Outcome, Transcription
from ocp.methods.optimal.peak import PeakSpline
from ocp.methods.optimal.samples import Samples
from ocp.methods.optimal.spline import Spline
from ocp.methods.problem import Problem, Repair
from ocp.methods.solution import Solution
from ocp.model.poses import poses

TRANSCRIPTIONS: dict[str, type] = {"samples": Samples, "spline": Spline}
MAX_ROUNDS = 6     # solves of one transcription that may refine itself (an active set)


def run(tr: Transcription, solver: str, x0: np.ndarray,
        options: dict[str, Any] | None = None) -> Outcome:
    """One solve of tr's NLP from x0 by ``solver``. options: "ipopt.*" and CasADi's for IPOPT
    (over tr.options), "interior.*" for interior.solve's keywords."""
    options = options or {}
    banded = tr.banded() if solver in ("auto", "interior") else None
    if banded is not None:
        return interior.run(banded, x0, {k.removeprefix("interior."): v
                                         for k, v in options.items()
                                         if k.startswith("interior.")})
    if solver == "interior":
        raise ValueError(f"the {tr.name} transcription has no banded form for the interior "
                         f"point; use solver 'ipopt' or 'auto'")
    return ipopt.run(tr.nlp, x0, {**tr.options, **{k: v for k, v in options.items()
                                                   if not k.startswith("interior.")}})


def solve(prob: Problem, d2_guess: np.ndarray, options: dict[str, Any] | None = None,
          transcription: str = "spline", knot_spacing: float = 0.1,
          solver: str = "auto", repair: Repair | None = None) -> Solution:
    """Solve one branch's statement from a valid guess, or from one that ``repair`` makes
    valid where the interval search finds it is not (problem.Intervals); ``ok`` only for a
    verified success."""
    start = time.perf_counter()
    if transcription not in TRANSCRIPTIONS:
        raise ValueError(f"unknown transcription {transcription!r}")
    if solver not in SOLVERS:
        raise ValueError(f"unknown solver {solver!r}")
    spacing = KEYS["ocp.knot_spacing"]
    if not spacing.lo <= knot_spacing <= spacing.hi:  # NaN too
        raise ValueError(f"knot_spacing {knot_spacing!r} s: outside [{spacing.lo:g}, "
                         f"{spacing.hi:g}] s, the range of the scenario's ocp.knot_spacing")
    shape = np.shape(d2_guess)
    if shape != (prob.traj.samples,):
        raise ValueError(f"d2_guess: expected one d2 [m] per sample, shape "
                         f"({prob.traj.samples},), got {shape}")
    intervals = prob.valid_intervals(d2_guess, repair)
    d2_guess = intervals.guess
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
        out = run(tr, solver, x0, options)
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
        out = Outcome(out.x, out.solver,
                      "per-sample rows still violated after the active-set rounds", False,
                      out.iterations, out.objective, out.build_s, out.solve_s, out.worst,
                      out.evaluations_s)
    traj = prob.traj
    Q, c4 = poses(traj.X, d2, prob.branch, prob.params)
    info: dict[str, Any] = {
        "solver": out.solver, "nlp_status": out.status, "nlp_iterations": iters,
        "build_s": build, "solve_s": solve_s, "nlp_objective": out.objective,
        "transcription": tr.name, "intervals_s": t_int, "transcribe_s": t_nlp,
        "evaluations_s": evals, **tr.info(), "max_abs_c4": float(np.abs(c4).max()),
    }
    wall = time.perf_counter() - start
    if not out.success:
        name, row, v = out.worst
        k = tr.sample_of(name, row)
        where = traj.describe(min(k, traj.samples - 1))
        status = (f"{out.solver} {out.status}; worst constraint {name} at {where}, violated by "
                  f"{v:.3g}" if v > 0 else f"{out.solver} {out.status}; no constraint is "
                  f"violated at its last iterate (the closest: {name} at {where})")
        return Solution("ocp", prob.branch, Q, status, False, wall, info)
    failed = prob.check(d2, (Q, c4))
    if failed:
        status = (f"{out.solver} {out.status} but the check on every sample fails: "
                  + "; ".join(prob.describe(v) for v in failed))
        return Solution("ocp", prob.branch, Q, status, False, wall, info)
    return Solution("ocp", prob.branch, Q, out.status, True, wall, info)
