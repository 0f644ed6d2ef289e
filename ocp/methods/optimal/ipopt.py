"""IPOPT through CasADi on a transcription's CasADi NLP: the reference solver (``ocp.solver =
"ipopt"``), and the one for the NLPs without a banded form (the samples transcription, the peak
objective's epigraph)."""

from __future__ import annotations

import time
from typing import Any

import casadi as ca
import numpy as np

from ocp.methods.optimal.nlp import NLP, Outcome, group_row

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


def worst_constraint(nlp: NLP, x: np.ndarray, g: np.ndarray) -> tuple[str, int, float]:
    """The constraint group, row and size of the largest violation (bounds of x included)."""
    viol_g = np.maximum(nlp.lbg - g, g - nlp.ubg)
    viol_x = np.maximum(nlp.lbx - x, x - nlp.ubx)
    if viol_x.size and viol_x.max() >= (viol_g.max() if viol_g.size else -np.inf):
        k = int(np.argmax(viol_x))
        return "bounds", k, float(max(viol_x[k], 0.0))
    k = int(np.argmax(viol_g))
    name, row = group_row(nlp.groups, k, "g")
    return name, row, float(max(viol_g[k], 0.0) if name != "g" else viol_g[k])


def run(nlp: NLP, x0: np.ndarray, options: dict[str, Any] | None = None) -> Outcome:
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
    return Outcome(x, "ipopt", status, bool(stats["success"]) and status == "Solve_Succeeded",
                   int(stats["iter_count"]), float(res["f"]), t1 - t0, t2 - t1,
                   worst_constraint(nlp, x, g), evals)
