"""`headscan solve`: plan, solve with each method, validate, write summary, CSVs and figures."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from ocp.analysis import validation
from ocp.analysis.optimum import Optimum, bound_constraints, peak_lower_bound
from ocp.base import parallel
from ocp.base.files import Staging
from ocp.base.scenario import BRANCHES, Scenario, to_raw
from ocp.methods import intuitive, optimal, pointwise
from ocp.methods.solution import UNITS, Along, Solution, along, measures
from ocp.model.poses import criterion
from ocp.outputs import drawing, figures
from ocp.outputs.drawing import Drawers, Job
from ocp.outputs.tables import CSV_UNITS, shared_columns, write_trajectory_csv
from ocp.task.planner import Trajectory, plan

Method = Callable[[Trajectory, Scenario, bool], Solution]
#: The methods, one signature: solve(traj, scenario, quiet) -> Solution.
METHODS: dict[str, Method] = {"intuitive": intuitive.solve, "pointwise": pointwise.solve,
                              "ocp": optimal.solve}


def solve_methods(traj: Trajectory, scenario: Scenario, methods: list[str], quiet: bool = False
                  ) -> dict[str, Solution]:
    """Each method on the planned trajectory."""
    return {name: METHODS[name](traj, scenario, quiet) for name in methods}


def early_analyses(pool: ThreadPoolExecutor, searches: ThreadPoolExecutor, traj: Trajectory,
                   scenario: Scenario, methods: list[str]) -> dict[str, Future]:
    """The analyses that need no solution, started on ``pool`` so that they run while the
    methods do: the lower bound (with the OCP) and the minimum the pointwise certificate
    compares with. Their work, one C call per branch (which releases the GIL), is queued on
    ``searches``, so that its threads stay busy until the last branch of either is done."""
    early = {}
    if "ocp" in methods:
        early["lower_bound"] = pool.submit(validation.lower_bound, traj, scenario,
                                           searches.submit)
    if "pointwise" in methods:
        early["iteration_minimum"] = pool.submit(validation.iteration_minimum, traj, scenario,
                                                 searches.submit)
    return early


def comparison_table(summary: dict[str, Any], scenario: Scenario) -> str:
    """Methods side by side: objective, task error, d2 rates against the limits, wall time."""
    lim = scenario.limits
    rows = [f"{'method':<10} {'objective':>12} {'task error':>11} {'d2 speed':>10} "
            f"{'d2 accel':>10} {'limits':>7} {'wall':>9}  status",
            f"{'':<10} {'[N2 m2 s]':>12} {'[m|rad]':>11} {'[m/s]':>10} {'[m/s2]':>10} "
            f"{'':>7} {'[s]':>9}",
            f"{'(limit)':<10} {'':>12} {'':>11} {lim.d2_speed:>10.3g} {lim.d2_accel:>10.3g}"]
    for name, m in summary["methods"].items():
        if "objective" not in m:
            rows.append(f"{name:<10} {'-':>12} {'-':>11} {'-':>10} {'-':>10} {'-':>7} "
                        f"{m['wall_s']:>9.3f}  {m['status']}")
            continue
        rows.append(f"{name:<10} {m['objective']:>12.2f} {m['max_task_error']:>11.2e} "
                    f"{m['d2_max_speed']:>10.4g} {m['d2_max_accel']:>10.4g} "
                    f"{'yes' if m['within_limits'] else 'NO':>7} {m['wall_s']:>9.3f}  "
                    f"{m['status']}")
    return "\n".join(rows)


def run(scenario: Scenario, out: Path, methods: list[str], quiet: bool = False,
        make_figures: bool = True, drawers: Drawers | None = None
        ) -> tuple[dict[str, Any], list[str]]:
    """Solve, validate and write everything into ``out``, which then holds this run alone (it is
    swapped in whole); returns (summary, failures). The figures are drawn by ``drawers``
    (drawing.start, which the caller may have forked before its imports) or, with make_figures,
    by drawers started here."""
    started = time.perf_counter()
    with Staging(out) as stage:  # a bad --out is refused before any work
        summary, failures = solve_into(stage, scenario, methods, quiet,
                                       drawers or (drawing.start() if make_figures else None))
        summary["total_wall_s"] = time.perf_counter() - started
        stage.json("summary.json", summary)
        stage.commit()
    return summary, failures


def solve_into(stage: Staging, scenario: Scenario, methods: list[str], quiet: bool,
               drawers: Drawers | None) -> tuple[dict[str, Any], list[str]]:
    """Plan, solve with each method, validate, and write the outputs into the staged folder, the
    figures by ``drawers`` (None: none). The drawers, forked before any thread of this run,
    import matplotlib in processes of their own: in this one the import held the GIL while each
    of the methods' many short C calls waited for it (the OCP took 0.3-0.6 s, not 0.07 s). The
    searches run at a lower priority (parallel.background), as the drawers do, so that the
    methods keep the cores they ask for."""
    try:
        traj = plan(scenario)
        with (ThreadPoolExecutor(max_workers=2) as pool,
              ThreadPoolExecutor(max_workers=parallel.threads(),
                                 initializer=parallel.background) as searches):
            early = early_analyses(pool, searches, traj, scenario, methods)
            sols = solve_methods(traj, scenario, methods, quiet)
            analyses = {name: job.result() for name, job in early.items()}
        return report_into(stage, traj, sols, scenario, quiet, drawers, analyses)
    except BaseException:
        if drawers is not None:
            drawers.stop()  # the first error is the one to report
        raise


def report_into(stage: Staging, traj: Trajectory, sols: dict[str, Solution],
                scenario: Scenario, quiet: bool, drawers: Drawers | None, early: dict[str, Any]
                ) -> tuple[dict[str, Any], list[str]]:
    """Measure and validate the solutions and write the outputs into the staged folder, the
    figures by ``drawers`` (None: no figures); early: the results of early_analyses."""
    make_figures = drawers is not None
    summary: dict[str, Any] = {
        "scenario": scenario.source,
        "case": figures.case_label(scenario),
        # what the run was given, in full: a summary reads the same for no other inputs
        "inputs": {"overrides": [o for _, o in scenario.origins],
                   "scenario_sha256": scenario.digest(), "scenario": to_raw(scenario)},
        "samples": traj.samples,
        "dt": traj.dt,
        "duration_s": traj.duration,
        "penetrations": len(traj.points),
        "contact_fraction": float(traj.contact.mean()),
        "limits": {"d2": list(scenario.limits.d2), "d2_speed": scenario.limits.d2_speed,
                   "d2_accel": scenario.limits.d2_accel},
        "units": {"dt": "s", "limits": "m, m/s, m/s^2", **UNITS,
                  "trajectory_csv": CSV_UNITS},
        "methods": {},
    }
    failures = []
    ons = {name: along(sol, traj, scenario) for name, sol in sols.items()
           if sol.ok or np.isfinite(sol.Q).all()}
    case = figures.case_label(scenario)
    if drawers is not None:  # the figures of the solutions alone are drawn meanwhile
        drawers.draw(stage, solution_figures(traj, sols, ons, scenario, case))
    for name, sol in sols.items():
        summary["methods"][name] = measures(sol, traj, scenario, ons.get(name))
        if not sol.ok:
            failures.append(f"{name}: {sol.status}")
    late: list[Job] = []
    _analyse_into(stage, traj, sols, ons, scenario, quiet, make_figures, early, summary,
                  case, late)
    if drawers is not None:
        late += criterion_figure(traj, sols, ons, case, summary.get("lower_bound"))
        drawers.draw(stage, late)
        drawers.finish()
    return summary, failures


def _analyse_into(stage: Staging, traj: Trajectory, sols: dict[str, Solution],
                  ons: dict[str, Along], scenario: Scenario, quiet: bool, make_figures: bool,
                  early: dict[str, Any], summary: dict[str, Any], case: str, late: list[Job]
                  ) -> None:
    """The CSVs, the validation and the bounds into summary; the figures they need to late."""
    shared = shared_columns(traj.t, traj.X, traj.F)
    for name, sol in sols.items():
        if sol.ok:
            stage.write(f"trajectory_{name}.csv",
                        lambda path, s=sol, on=ons[name]: write_trajectory_csv(
                            path, shared, s.Q, on.tau, on.least_clearance))
    if "pointwise" in sols and sols["pointwise"].ok:
        summary["validation"] = validate_pointwise(traj, sols, ons["pointwise"], scenario,
                                                   late, case, make_figures, quiet,
                                                   early.get("iteration_minimum"))
    elif "pointwise" in sols:  # said, not left out: the checks need the pointwise optimum
        summary["validation"] = {"status": "not run: the pointwise method failed "
                                           f"({sols['pointwise'].status})"}
    if "ocp" in sols:
        summary["lower_bound"] = lower_bound(traj, scenario, sols, summary,
                                             early.get("lower_bound"))
        if scenario.ocp.objective == "peak" and sols["ocp"].ok:
            rated = [getattr(scenario.limits, f"tau{j}_max") is not None for j in (3, 4, 5)]
            summary["peak_lower_bound"] = {
                "peak_over_rating": peak_lower_bound(traj, scenario),
                "unit": ("of the rating" if all(rated) else "N m" if not any(rated) else
                         "(of its rating for a rated joint, in N m for the others)"),
                "meaning": "max over samples of the least max_i |tau_i| / r_i (r_i: tau_i_max, "
                           "1 N m where none) any d2 within the per-sample limits allows on any "
                           "branch, rates ignored: no trajectory within those limits is lower"}


def validate_pointwise(traj: Trajectory, sols: dict[str, Solution], on: Along,
                       scenario: Scenario, jobs: list[Job], case: str, make_figures: bool,
                       quiet: bool, everywhere: Optimum | None = None) -> dict[str, Any]:
    """The report's validation of the pointwise optimum (``on``: along it) and the certificates
    (against ``everywhere``, validation.iteration_minimum, if already computed); Figs. 9 and 12
    are appended to ``jobs``."""
    sol = sols["pointwise"]
    p = scenario.robot.params()
    pert = validation.perturbation(traj, sol, scenario)
    if not quiet:
        print(f"perturbation (eq. 28): {pert['samples_beaten']} of {pert['samples']} samples "
              f"where one of {pert['draws_per_sample']} perturbed d2 beats the optimum",
              file=sys.stderr)
    cert = validation.certificate(traj, sol, scenario, everywhere)
    dyn = validation.static_vs_dynamic(traj, sol, scenario)
    out = {"perturbation": pert, "certificate": cert, "static_vs_dynamic": dyn,
           "contact_switches": validation.switch_jumps(traj, sol)}
    if make_figures:
        crit = criterion(sol.Q, traj.F, p)
        jobs.append(("fig09_perturbation.png", partial(
            figures.fig09_perturbation, traj, crit, pert["_cost"], case, pert["samples_beaten"])))
        jobs.append(("fig12_static_vs_dynamic.png", partial(
            figures.fig12_static_vs_dynamic, traj, on.tau, dyn["_dynamic"], case, dyn)))
    return out


def lower_bound(traj: Trajectory, scenario: Scenario, sols: dict[str, Solution],
                summary: dict[str, Any], bound: tuple[float, np.ndarray] | None = None
                ) -> dict[str, Any]:
    """validation.lower_bound (``bound`` if already computed), what it bounds, and how far each
    method is above it [%]: a method whose samples leave the bound's limits (outside_limits)
    is not bound by it. A null objective with a status where some sample has no valid d2 at all
    (the bound is then infinite)."""
    J, cost = bound if bound is not None else validation.lower_bound(traj, scenario)
    if not np.isfinite(J):
        k = int(np.flatnonzero(~np.isfinite(cost))[0])
        return {"objective": None, "status": f"no valid d2 on any branch at {traj.describe(k)}",
                "_cost": cost}
    per = bound_constraints(scenario)
    limits = ["stroke", *(g.name if g.name != "reach" else "reach |c4| <= 1"
                          for g in per[BRANCHES[0]].groups)]
    above = {name: (m["objective"] / J - 1.0) * 100.0
             for name, m in summary["methods"].items() if "objective" in m}
    # Each method's samples against the bound's own set (its reach has no margin, unlike the
    # statement's that summary's "within" reads).
    outside = [name for name in above
               if not (per[sols[name].branch].first_valid(traj.X, traj.F, sols[name].d2[:, None])
                       == 0).all()]
    return {"objective": J, "percent_above": above, "outside_limits": outside,
            "meaning": f"the per-sample global minimum of the criterion over every branch "
                       f"within the per-sample limits ({', '.join(limits)}), without rates or "
                       f"smoothness: no trajectory within those limits is below it",
            "_cost": cost}


def absent(sols: dict[str, Solution], every: tuple[str, ...]) -> str:
    """' (pointwise: failed; ocp: not run)': the methods of ``every`` a figure cannot show."""
    gone = [f"{n}: {'failed' if n in sols else 'not run'}" for n in every
            if n not in sols or not sols[n].ok]
    return f" ({'; '.join(gone)})" if gone else ""


def solution_figures(traj: Trajectory, sols: dict[str, Solution], ons: dict[str, Along],
                     scenario: Scenario, case: str) -> list[Job]:
    """Figs. 10-11 (pointwise against intuitive), the three-way comparison of d2 and torques,
    the clearance and the peak torques: the figures that need the solutions alone (ons: along
    each of them)."""
    ok = {n: s for n, s in sols.items() if s.ok}
    tau = {n: ons[n].tau for n in ok}
    jobs: list[Job] = []
    pair = [n for n in ("pointwise", "intuitive") if n in ok]
    if pair:
        what = ("pointwise optimum vs intuitive" if len(pair) == 2 else
                f"{pair[0]} alone{absent(sols, ('pointwise', 'intuitive'))}")
        jobs.append(("fig10_torques_intuitive.png", partial(
            figures.fig_torques, traj, {n: tau[n] for n in pair},
            f"Fig. 10 — torques and criterion, {what}{' d2' if len(pair) == 2 else ''} "
            f"({case})")))
        jobs.append(("fig11_d2.png", partial(
            figures.fig_d2, traj, {n: ok[n].d2 for n in pair}, scenario,
            f"Fig. 11 — linear-axis position d2, {what} ({case})")))
    if "ocp" in ok:
        every = ("intuitive", "pointwise", "ocp")
        names = [n for n in every if n in ok]
        what = ("the three methods" if len(names) == 3 else
                f"{' and '.join(names)}{absent(sols, every)}")
        jobs.append(("ocp_d2.png", partial(
            figures.fig_d2, traj, {n: ok[n].d2 for n in names}, scenario,
            f"d2(t) of {what} with the limits ({case})")))
        jobs.append(("ocp_torques.png", partial(
            figures.fig_torques, traj, {n: tau[n] for n in names},
            f"Torques and criterion of {what} ({case})")))
    if ok:
        least = {n: ons[n].least_clearance for n in ok}
        jobs.append(("clearance.png", partial(
            figures.fig_clearance, traj, least, scenario.limits.head_clearance,
            f"Least clearance of joints 3-5 from the head ({case})")))
        lim = scenario.limits
        ratings = np.array([getattr(lim, f"tau{j}_max") or np.inf for j in (3, 4, 5)])
        jobs.append(("peak_torques.png", partial(
            figures.fig_peak_torques, {n: np.abs(t).max(axis=1) for n, t in tau.items()},
            ratings, f"Peak IGUS joint torques ({case}, objective {scenario.ocp.objective})")))
    return jobs


def criterion_figure(traj: Trajectory, sols: dict[str, Solution], ons: dict[str, Along],
                     case: str, bound: dict[str, Any] | None = None) -> list[Job]:
    """The criterion over time of the three methods and the lower bound, with the OCP."""
    ok = {n: s for n, s in sols.items() if s.ok}
    if "ocp" not in ok:
        return []
    names = [n for n in ("intuitive", "pointwise", "ocp") if n in ok]
    crit = {n: np.sum(ons[n].tau ** 2, axis=0) for n in names}
    if bound is not None and bound["objective"] is not None:
        crit["lower bound"] = bound["_cost"]
    return [("ocp_criterion.png", partial(
        figures.fig_criterion, traj, crit, f"Criterion over time ({case}); lower bound: "
                                           f"per-sample global minimum without rate limits"))]
