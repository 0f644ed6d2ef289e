"""Per-penetration report: surface point, normal, alpha, reachable d2, intuitive and optimal d2."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from ocp.analysis.optimum import bound_constraints, branch_minimum_numpy, cost, global_minimum
from ocp.base.scenario import BRANCHES, Branch, Scenario
from ocp.methods.intuitive import intuitive_d2
from ocp.methods.problem import SampleConstraints, reach_constraints
from ocp.task import head
from ocp.task.head import contact_force


def penetration_report(scenario: Scenario) -> list[dict[str, Any]]:
    """One JSON-ready object per penetration, in visiting order."""
    pens = head.penetrations(scenario)
    X = np.array([p.X for p in pens]).T
    F = np.array([contact_force(scenario.task.force, p.axis) for p in pens]).T
    limits = bound_constraints(scenario)
    # A few samples: the NumPy search, which the C one (for trajectories) is tested against.
    best = global_minimum(limits, X, F, branch_minimum_numpy)
    d2_int = intuitive_d2(X)
    intuitive_cost = {b: cost(limits[b], X, F, d2_int) for b in BRANCHES}
    out = []
    for k, pen in enumerate(pens):
        reach = [
            {"branch": list(b), "d2": [lo, hi]}
            for b in BRANCHES
            for lo, hi in limits[b].intervals(pen.X, F[:, k])
        ]
        costs = {b: float(intuitive_cost[b][k]) for b in BRANCHES}
        b_int = min(costs, key=costs.get)
        item: dict[str, Any] = {
            "index": pen.index,
            "C": pen.C.tolist(),
            "normal": pen.normal.tolist(),
            "axis": pen.axis.tolist(),
            "alpha": pen.alpha,
            "reachable": reach,
            "status": "ok" if reach else "unreachable",
            "intuitive": (
                {"d2": float(d2_int[k]), "branch": list(b_int), "cost": costs[b_int]}
                if np.isfinite(costs[b_int]) else None
            ),
            "optimum": (
                {"d2": float(best.d2[k]), "branch": best.branch[k].tolist(),
                 "cost": float(best.cost[k])}
                if np.isfinite(best.cost[k]) else None
            ),
        }
        if not reach:
            item["reason"] = unreachable_reason(scenario, limits, pen.X, F[:, k])
        out.append(item)
    return out


def unreachable_reason(scenario: Scenario, limits: dict[Branch, SampleConstraints],
                       X: np.ndarray, F: np.ndarray) -> str:
    """Why no d2 of any branch is valid at the task X with force F (limits: bound_constraints):
    the reach alone, or the limits that exclude every d2 that reaches, each alone or together."""
    if not any(reach_constraints(scenario, b).intervals(X, F) for b in BRANCHES):
        return "no d2 in the stroke reaches C with the probe axis (|c4| <= 1) on any branch"
    others = [g for g in limits[BRANCHES[0]].groups if g.name != "reach"]
    alone = [g.name for g in others
             if not any(replace(sc, groups=(*(h for h in sc.groups if h.name == "reach"), g))
                        .intervals(X, F) for sc in limits.values())]
    named = ", ".join(alone) if alone else " and ".join(g.name for g in others) + " together"
    return f"C is reachable in the stroke, but no such d2 keeps within the {named}"


def format_table(report: list[dict[str, Any]]) -> str:
    """The report as a fixed-width table for the terminal: every interval shown (the column as
    wide as its longest row), and a note under it for each kind of '-'."""
    reaches = [" ".join(f"{e['branch'][0]}{e['branch'][1]}:[{e['d2'][0]:.3f},{e['d2'][1]:.3f}]"
                        for e in r["reachable"]) or "UNREACHABLE" for r in report]
    w = max([26, *map(len, reaches)])
    head_ = (f"{'#':>3} {'x':>7} {'y':>7} {'z':>7} {'alpha':>7}  "
             f"{'reachable d2 [m] by branch':<{w}} {'intuitive d2':>12} {'cost':>8}  "
             f"{'optimum d2':>10} {'br':>4} {'cost':>8}")
    units = (f"{'':>3} {'[m]':>7} {'[m]':>7} {'[m]':>7} {'[deg]':>7}  {'':<{w}} {'[m]':>12}"
             f" {'[N2m2]':>8}  {'[m]':>10} {'':>4} {'[N2m2]':>8}")
    lines = [head_, units]
    for r, reach in zip(report, reaches, strict=True):
        x, y, z = r["C"]
        it, op = r["intuitive"], r["optimum"]
        it_s = f"{it['d2']:>12.4f} {it['cost']:>8.2f}" if it else f"{'-':>12} {'-':>8}"
        op_s = (f"{op['d2']:>10.4f} {op['branch'][0]}{op['branch'][1]:>3} {op['cost']:>8.2f}"
                if op else f"{'-':>10} {'-':>4} {'-':>8}")
        lines.append(f"{r['index']:>3} {x:>7.4f} {y:>7.4f} {z:>7.4f} {np.degrees(r['alpha']):>7.2f}"
                     f"  {reach:<{w}} {it_s}  {op_s}")
    if any(r["intuitive"] is None and r["optimum"] is not None for r in report):
        lines.append("intuitive '-': the intuitive choice (eq. 29) is outside every reachable "
                     "interval there")
    if any(r["optimum"] is None for r in report):
        lines.append("'-' on both: no d2 reaches the penetration (see its reason in --json)")
    return "\n".join(lines)
