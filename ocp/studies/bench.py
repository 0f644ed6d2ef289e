"""`headscan bench`: the numbers of results/benchmark.json, measured in one run on this machine.

Wall times are medians of repeated runs; comparisons are ratios within the same run. The
compiled libraries (generated C, CasADi stage functions) are built once before timing, as an
installed toolkit would have them; that one-time build is reported separately.
"""

from __future__ import annotations

import json
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path
from statistics import median
from typing import Any

import numpy as np

from ocp.analysis.validation import lower_bound
from ocp.base.files import write_json
from ocp.base.progress import Progress
from ocp.base.scenario import Scenario, load
from ocp.methods import optimal, pointwise
from ocp.methods.solution import measures
from ocp.task.planner import plan

SCALING_SAMPLES = (1_000, 10_000, 100_000)


def timed(fn, repeats: int) -> tuple[list[float], Any]:
    """Wall times of ``repeats`` calls and the last result."""
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return times, out


def warm_up() -> dict[str, float]:
    """Build the compiled libraries (once per source version) and time that."""
    from ocp.model import clib
    from ocp.model.functions import ARGS, function

    t0 = time.perf_counter()
    clib.library()
    clib.ocp_stage_library()
    t1 = time.perf_counter()
    for name in ARGS:
        function(name)
    return {"compile_c_libraries_s": t1 - t0, "build_casadi_functions_s": time.perf_counter() - t1}


def best_gain(traj, scenario: Scenario, gains=(1e-4, 3e-4, 1e-3, 2e-3, 3e-3, 5e-3)) -> float:
    """The k0 of eq. 26 with the least wall time among those that converge (a fair baseline)."""
    from dataclasses import replace

    best = (np.inf, scenario.pointwise.k0)
    for k0 in gains:
        sc = replace(scenario, pointwise=replace(scenario.pointwise, k0=k0))
        sol = pointwise.solve(traj, sc)
        if sol.ok and sol.wall_s < best[0]:
            best = (sol.wall_s, k0)
    return best[1]


def pointwise_vs_ocp(scenario: Scenario, repeats: int) -> dict[str, Any]:
    """Same trajectory, same machine: the report's iteration against the OCP."""
    from dataclasses import replace

    traj = plan(scenario)
    k0 = best_gain(traj, scenario)
    tuned = replace(scenario, pointwise=replace(scenario.pointwise, k0=k0))
    t_pw, pw = timed(lambda: pointwise.solve(traj, scenario), repeats)
    t_pt, pt = timed(lambda: pointwise.solve(traj, tuned), repeats)
    t_ocp, ocp = timed(lambda: optimal.solve(traj, scenario), repeats)
    fixed = replace(scenario, ocp=replace(scenario.ocp, branch=ocp.branch))
    t_fix, _ = timed(lambda: optimal.solve(traj, fixed), repeats)
    m_pw, m_ocp = measures(pw, traj, scenario), measures(ocp, traj, scenario)
    lim = scenario.limits
    bound, _ = lower_bound(traj, scenario)
    out = {
        "samples": traj.samples, "dt": traj.dt, "penetrations": len(traj.points),
        "pointwise": {
            "objective": m_pw["objective"], "wall_s_median": median(t_pw), "wall_s": t_pw,
            "k0": scenario.pointwise.k0, "status": pw.status,
            "d2_max_speed": m_pw["d2_max_speed"], "d2_max_accel": m_pw["d2_max_accel"],
            "speed_over_limit_ratio": m_pw["d2_max_speed"] / lim.d2_speed,
            "accel_over_limit_ratio": m_pw["d2_max_accel"] / lim.d2_accel,
            "within_limits": m_pw["within_limits"],
            "iterations_total": pw.info["iterations"]["total"],
        },
        "pointwise_tuned_k0": {"k0": k0, "wall_s_median": median(t_pt), "wall_s": t_pt,
                               "status": pt.status},
        "ocp": {
            "objective": m_ocp["objective"], "wall_s_median": median(t_ocp), "wall_s": t_ocp,
            "status": ocp.status, "branch": list(ocp.branch),
            "within_limits": m_ocp["within_limits"],
            "d2_max_speed": m_ocp["d2_max_speed"], "d2_max_accel": m_ocp["d2_max_accel"],
            "branches": ocp.info.get("branches"),
            "fixed_branch_wall_s_median": median(t_fix),
            "phases_s": {k: ocp.info.get(k) for k in ("guess_s", "transcribe_s", "build_s",
                                                      "solve_s")},
            "ipopt_iterations": ocp.info.get("ipopt_iterations"),
        },
        "ratios": {
            "ocp_objective_over_pointwise": m_ocp["objective"] / m_pw["objective"],
            "ocp_wall_over_pointwise_wall": median(t_ocp) / median(t_pw),
            "ocp_wall_over_tuned_pointwise_wall": median(t_ocp) / median(t_pt),
        },
        "lower_bound": {
            "objective": bound,
            "percent_above": {"pointwise": 100 * (m_pw["objective"] / bound - 1),
                              "ocp": 100 * (m_ocp["objective"] / bound - 1)},
        },
    }
    out["targets"] = {
        "ocp_within_limits": bool(m_ocp["within_limits"]),
        "ocp_objective_at_most_5_percent_above_pointwise":
            out["ratios"]["ocp_objective_over_pointwise"] <= 1.05,
        "ocp_wall_at_most_1_s": median(t_ocp) <= 1.0,
        "ocp_wall_at_most_pointwise_wall": median(t_ocp) <= median(t_pw),
    }
    return out


CHILD = """
import json, resource, sys, time
from ocp.base.scenario import load
from ocp.task.planner import plan
from ocp.methods import optimal
sc = load(sys.argv[1], sys.argv[2:])
t0 = time.perf_counter()
traj = plan(sc)
sol = optimal.solve(traj, sc)
wall = time.perf_counter() - t0
# VmHWM, not ru_maxrss: Linux keeps ru_maxrss across exec, so it would report the parent's peak.
hwm = next(int(line.split()[1]) for line in open("/proc/self/status") if line.startswith("VmHWM"))
print(json.dumps({"samples": traj.samples, "penetrations": len(traj.points), "wall_s": wall,
                  "status": sol.status, "ok": sol.ok, "peak_rss_mb": hwm / 1024}))
"""


def run_child(env: str, overrides: list[str]) -> dict[str, Any]:
    """Plan and solve the OCP in a fresh process; its own peak memory is measured there."""
    res = subprocess.run([sys.executable, "-c", CHILD, env, *overrides], capture_output=True,
                         text=True, check=False, env={**os.environ, "PYTHONPATH": str(
                             Path(__file__).resolve().parents[2])})
    if res.returncode != 0:
        return {"error": res.stderr.strip().splitlines()[-1] if res.stderr else "failed"}
    return json.loads(res.stdout.strip().splitlines()[-1])


def full_head(env: str, overrides: list[str], repeats: int) -> dict[str, Any]:
    """The whole head (full_head = true): OCP wall time and peak memory."""
    runs = [run_child(env, [*overrides, "penetrations.full_head=true"]) for _ in range(repeats)]
    ok = [r for r in runs if "wall_s" in r]
    if not ok:
        return {"error": runs[0].get("error")}
    walls = [r["wall_s"] for r in ok]
    return {
        "samples": ok[0]["samples"], "penetrations": ok[0]["penetrations"],
        "status": ok[0]["status"], "ok": all(r["ok"] for r in ok),
        "wall_s_median": median(walls), "wall_s": walls,
        "peak_rss_mb_max": max(r["peak_rss_mb"] for r in ok),
        "targets": {"wall_at_most_10_s": median(walls) <= 10.0,
                    "peak_memory_at_most_2_gb": max(r["peak_rss_mb"] for r in ok) <= 2048},
    }


def scaling(scenario: Scenario, env: str, overrides: list[str], sizes: tuple[int, ...],
            repeats: int) -> dict[str, Any]:
    """OCP wall time against the number of samples (dt varied), and the fitted exponent."""
    duration = plan(scenario).duration
    rows = []
    for n in sizes:
        dt = duration / (n - 1)
        runs = [run_child(env, [*overrides, f"task.dt={dt!r}"])
                for _ in range(repeats if n <= 10_000 else 1)]
        ok = [r for r in runs if "wall_s" in r]
        rows.append({"target_samples": n, "dt": dt,
                     "samples": ok[0]["samples"] if ok else None,
                     "wall_s_median": median(r["wall_s"] for r in ok) if ok else None,
                     "status": ok[0]["status"] if ok else runs[0].get("error"),
                     "ok": bool(ok) and all(r["ok"] for r in ok),
                     "peak_rss_mb": max(r["peak_rss_mb"] for r in ok) if ok else None})
    good = [r for r in rows if r["ok"]]
    exponent, pairwise = None, []
    if len(good) >= 2:
        x = np.log([r["samples"] for r in good])
        y = np.log([r["wall_s_median"] for r in good])
        exponent = float(np.polyfit(x, y, 1)[0])
        pairwise = [float((y[k + 1] - y[k]) / (x[k + 1] - x[k])) for k in range(len(x) - 1)]
    # The smallest size is dominated by fixed costs, which flattens the overall fit; the largest
    # step (the last pairwise exponent) is the honest asymptotic figure and is what is judged.
    judged = pairwise[-1] if pairwise else None
    return {"rows": rows, "fitted_exponent": exponent, "pairwise_exponents": pairwise,
            "largest_step_exponent": judged,
            "target_exponent_at_most_1_2": judged is not None and judged <= 1.2}


def notebook_time() -> dict[str, Any]:
    """Wall time of notebooks/explore.ipynb top to bottom, headless (target: under 2 min)."""
    root = Path(__file__).resolve().parents[2]
    path = root / "notebooks" / "explore.ipynb"
    if not path.exists():
        return {"error": "no notebook"}
    try:
        import nbformat
        from nbclient import NotebookClient
    except ImportError:
        return {"error": "nbclient not installed"}
    nb = nbformat.read(path, as_version=4)
    t0 = time.perf_counter()
    NotebookClient(nb, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": str(path.parent)}}).execute()
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "target_at_most_120_s": wall <= 120}


SWEEP_PARAMS = ("robot.L1=1.15:1.5:8", "robot.payload_mass=0,1,2,3")  # 32 cases


def sweep_speedup(env: str, overrides: list[str], quick: bool) -> dict[str, Any]:
    """A 32-case sweep on a LocalCluster (one worker per core) against the same cases solved
    one after another in this process; the cluster's start-up is included in its time."""
    import tempfile

    from ocp.studies.sweep import cases, parse_param, run_sweep, solve_case

    params = [parse_param(p) for p in SWEEP_PARAMS]
    grid = cases(params)
    if quick:
        params = [parse_param("robot.L1=1.15:1.5:4"), parse_param("robot.payload_mass=0")]
        grid = cases(params)
    base = tuple(overrides)
    env_abs = str(Path(env).resolve())
    t0 = time.perf_counter()
    serial = [solve_case(env_abs, base, c) for c in grid]
    t_serial = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        rows = run_sweep(env_abs, base, params, Path(tmp) / "sweep", quiet=True)
        t_cluster = time.perf_counter() - t0
    same = all(a.get("objective") == b.get("objective") and a["status"] == b["status"]
               for a, b in zip(serial, rows, strict=True))
    return {"cases": len(grid), "params": list(SWEEP_PARAMS) if not quick else "quick",
            "workers": os.cpu_count(), "serial_s": t_serial, "local_cluster_s": t_cluster,
            "speedup": t_serial / t_cluster, "same_results": same,
            "solved": sum(1 for r in rows if r["ok"])}


def machine() -> dict[str, Any]:
    return {"python": platform.python_version(), "machine": platform.machine(),
            "cpus": os.cpu_count(), "load_avg_1min": os.getloadavg()[0],
            "date": time.strftime("%Y-%m-%dT%H:%M:%S%z")}


def run_all(env: str, overrides: list[str], quick: bool = False, quiet: bool = False
            ) -> dict[str, Any]:
    """Every benchmark section; C-library numbers come from symbolic.cbench when present."""
    scenario = load(env, overrides)
    repeats = 2 if quick else 5
    prog = Progress("bench", 6, unit="sections", quiet=quiet, every=0)
    out: dict[str, Any] = {"machine": machine(), "warm_up": warm_up(),
                           "command": "headscan bench" + (" --quick" if quick else "")}
    prog.update(1)
    out["pointwise_vs_ocp"] = pointwise_vs_ocp(scenario, repeats)
    payload = load(env, [*overrides, "robot.payload_mass=3"])
    out["pointwise_vs_ocp_payload_3kg"] = pointwise_vs_ocp(payload, max(1, repeats // 2))
    prog.update(2)
    out["full_head"] = full_head(env, overrides, 1 if quick else 3)
    prog.update(3)
    sizes = SCALING_SAMPLES[:2] if quick else SCALING_SAMPLES
    out["scaling"] = scaling(scenario, env, overrides, sizes, 1 if quick else 3)
    prog.update(4)
    try:
        from ocp.studies import cbench
    except ImportError:
        out["c_library"] = {"error": "symbolic.cbench not available"}
    else:
        out["c_library"] = cbench.run(scenario, repeats=3 if quick else 7, quick=quick)
    prog.update(5)
    out["sweep"] = sweep_speedup(env, overrides, quick)
    prog.update(6)
    out["peak_rss_mb_bench_process"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    out["notebook"] = notebook_time()
    return out


def main(args) -> int:
    """Run the benchmarks and write the JSON atomically."""
    load(args.env, tuple(args.set or ()))  # a bad file is exit 2 before any timing
    result = run_all(args.env, list(args.set or ()), quick=args.quick, quiet=args.quiet)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_json(out, result)
    r = result["pointwise_vs_ocp"]
    print(f"pointwise {r['pointwise']['wall_s_median']:.3f} s, objective "
          f"{r['pointwise']['objective']:.2f} (limits: {r['pointwise']['within_limits']}); "
          f"ocp {r['ocp']['wall_s_median']:.3f} s, objective {r['ocp']['objective']:.2f} "
          f"(limits: {r['ocp']['within_limits']}); wrote {out}")
    return 0
