"""Per-penetration report: surface point, normal, alpha, reachable d2, intuitive and optimal d2."""

from __future__ import annotations

from typing import Any

import numpy as np

from ocp.base.scenario import BRANCHES, Scenario
from ocp.model import poses
from ocp.task import head


def contact_force(scenario: Scenario, axis: np.ndarray) -> np.ndarray:
    """F = -f_reac v (eq. 16): force ON the end effector BY the head while in contact [N]."""
    return -scenario.task.force * np.asarray(axis)


def intuitive_d2(X: np.ndarray) -> np.ndarray:
    """d2 = sqrt(x^2 + y^2) (eq. 29): the IGUS base right under the tip."""
    return np.hypot(X[0], X[1])


def penetration_report(scenario: Scenario) -> list[dict[str, Any]]:
    """One JSON-ready object per penetration, in visiting order."""
    pens = head.penetrations(scenario)
    X = np.array([p.X for p in pens]).T
    F = np.array([contact_force(scenario, p.axis) for p in pens]).T
    best = poses.global_minimum(X, F, scenario)
    p = scenario.robot.params()
    d2_int = intuitive_d2(X)
    intuitive_cost = {}
    for b in BRANCHES:
        Q, ok = poses.valid(X, d2_int, b, scenario)
        intuitive_cost[b] = np.where(ok, poses.criterion(Q, F, p), np.inf)
    out = []
    for k, pen in enumerate(pens):
        reach = [
            {"branch": list(b), "d2": [lo, hi]}
            for b in BRANCHES
            for lo, hi in poses.reachable_intervals(pen.X, b, scenario)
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
            item["reason"] = "no d2 in the stroke reaches C with the probe axis within the ranges"
        out.append(item)
    return out


def format_table(report: list[dict[str, Any]]) -> str:
    """The report as a fixed-width table for the terminal."""
    head_ = (f"{'#':>3} {'x':>7} {'y':>7} {'z':>7} {'alpha':>7}  {'reachable d2 [m] by branch':<40}"
             f" {'intuitive d2':>12} {'cost':>8}  {'optimum d2':>10} {'br':>4} {'cost':>8}")
    units = (f"{'':>3} {'[m]':>7} {'[m]':>7} {'[m]':>7} {'[deg]':>7}  {'':<40} {'[m]':>12}"
             f" {'[N2m2]':>8}  {'[m]':>10} {'':>4} {'[N2m2]':>8}")
    lines = [head_, units]
    for r in report:
        x, y, z = r["C"]
        reach = " ".join(
            f"{e['branch'][0]}{e['branch'][1]}:[{e['d2'][0]:.3f},{e['d2'][1]:.3f}]"
            for e in r["reachable"]
        ) or "UNREACHABLE"
        if len(reach) > 40:
            reach = reach[:37] + "..."
        it, op = r["intuitive"], r["optimum"]
        it_s = f"{it['d2']:>12.4f} {it['cost']:>8.2f}" if it else f"{'-':>12} {'-':>8}"
        op_s = (f"{op['d2']:>10.4f} {op['branch'][0]}{op['branch'][1]:>3} {op['cost']:>8.2f}"
                if op else f"{'-':>10} {'-':>4} {'-':>8}")
        lines.append(f"{r['index']:>3} {x:>7.4f} {y:>7.4f} {z:>7.4f} {np.degrees(r['alpha']):>7.2f}"
                     f"  {reach:<40} {it_s}  {op_s}")
    return "\n".join(lines)
