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
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from statistics import median
from typing import Any

import numpy as np

from ocp.analysis.validation import iteration_minimum, lower_bound
from ocp.base import parallel
from ocp.base.errors import UserError
from ocp.base.files import check_out_file, write_json
from ocp.base.progress import Progress
from ocp.base.scenario import Scenario, load
from ocp.methods import optimal, pointwise
from ocp.methods.optimal import interior
from ocp.methods.solution import Solution, measures
from ocp.task.planner import plan

ROOT = Path(__file__).resolve().parents[2]
SCALING_SAMPLES = (1_000, 10_000, 100_000)
#: The head clearance and torque ratings of tests/methods/test_clearance_ocp.py, where both bind
#: on the outer penetrations: the constrained OCP's cost against the unconstrained one.
CONSTRAINED = ("limits.head_clearance=0.08", "limits.tau3_max=12.5", "limits.tau4_max=8.3",
               "limits.tau5_max=1.0")
#: Whole-process runs of each command timed by ``commands``.
COMMAND_REPEATS = 5
#: The committed answer the OCP's objective must keep (relative 1e-6): `headscan solve` on the
#: default scenario, as the results/ of the checkout hold it before this bench runs.
COMMITTED = ROOT / "results" / "noload" / "summary.json"


def timed(fn, repeats: int) -> tuple[list[float], Any]:
    """Wall times of ``repeats`` calls and the last result."""
    return alternated({"fn": fn}, repeats)["fn"]


def alternated(fns: dict[str, Callable[[], Any]], repeats: int
               ) -> dict[str, tuple[list[float], Any]]:
    """Wall times of each fn over ``repeats`` rounds that call every fn once, in turn, and its
    last result: a slow minute of this shared machine slows every fn alike, so that the ratios
    of their medians compare (timed in blocks, one after another, the constrained case's ratio
    on the same code measured 2.00 in one run and 2.44 in the next)."""
    times: dict[str, list[float]] = {k: [] for k in fns}
    last: dict[str, Any] = {}
    for _ in range(repeats):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            last[k] = fn()
            times[k].append(time.perf_counter() - t0)
    return {k: (times[k], last.get(k)) for k in fns}


def round_ratios(num: list[float], den: list[float]) -> list[float]:
    """Per round of ``alternated``, the one fn's time over the other's: how far the ratio of
    the medians, which a target judges, moves from round to round on this machine."""
    return [a / b for a, b in zip(num, den, strict=True)]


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


def required(sol: Solution, what: str) -> Solution:
    """sol, or UserError (exit 1) naming the benchmark's case where its method failed: a
    failed solve has no objective or limits to report, and is no time to compare."""
    if not sol.ok:
        raise UserError(f"bench: {sol.method} does not solve {what}, so there is nothing to "
                        f"time: {sol.status}", 1)
    return sol


def constrained_case() -> str:
    return f"the scenario with {' '.join(CONSTRAINED)}"


def pointwise_vs_ocp(scenario: Scenario, repeats: int, what: str = "the scenario"
                     ) -> dict[str, Any]:
    """Same trajectory, same machine: the report's iteration against the OCP."""
    from dataclasses import replace

    traj = plan(scenario)
    k0 = best_gain(traj, scenario)
    tuned = replace(scenario, pointwise=replace(scenario.pointwise, k0=k0))
    fixed = replace(scenario, ocp=replace(
        scenario.ocp, branch=required(optimal.solve(traj, scenario), what).branch))
    reference = replace(scenario, ocp=replace(scenario.ocp, solver="ipopt"))

    def one_thread() -> Solution:
        with parallel.single_threaded():
            return optimal.solve(traj, scenario)

    def numpy_loop() -> Solution:
        with interior.numpy_loop():
            return optimal.solve(traj, scenario)

    runs = alternated({"pw": lambda: pointwise.solve(traj, scenario),
                       "pt": lambda: pointwise.solve(traj, tuned),
                       "ocp": lambda: optimal.solve(traj, scenario),
                       "fix": lambda: optimal.solve(traj, fixed), "one": one_thread,
                       "np": numpy_loop, "ref": lambda: optimal.solve(traj, reference)}, repeats)
    (t_pw, pw), (t_pt, pt), (t_ocp, ocp), (t_fix, _) = (runs[k] for k in ("pw", "pt", "ocp",
                                                                         "fix"))
    (t_one, one), (t_np, np_loop), (t_ref, ref) = (runs[k] for k in ("one", "np", "ref"))
    for sol, how in ((pw, ""), (pt, f" at k0 = {k0:g}"), (ocp, ""), (one, " on one thread"),
                     (np_loop, " with the loop in NumPy"), (ref, " with IPOPT")):
        required(sol, what + how)
    m_pw, m_ocp = measures(pw, traj, scenario), measures(ocp, traj, scenario)
    lim = scenario.limits
    bound, _ = lower_bound(traj, scenario)
    out = {
        "samples": traj.samples, "dt": traj.dt, "penetrations": len(traj.points),
        "pointwise": {
            "objective": m_pw["objective"], "wall_s_median": median(t_pw), "wall_s": t_pw,
            "k0": scenario.pointwise.k0, "status": pw.status, "branch": list(pw.branch),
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
            "one_thread": {"wall_s_median": median(t_one), "status": one.status,
                           "same_d2": bool(np.array_equal(one.d2, ocp.d2)),
                           "meaning": f"the same solve with {parallel.ENV}=1"},
            "phases_s": {k: ocp.info.get(k) for k in ("guess_s", "intervals_s", "transcribe_s",
                                                      "build_s", "solve_s")},
            "breakdown": breakdown(ocp),
            "numpy_loop": {
                "meaning": "the same solve with the interior point's loop in NumPy "
                           "(interior.numpy_loop), not in C",
                "wall_s_median": median(t_np), "status": np_loop.status,
                "nlp_iterations": np_loop.info.get("nlp_iterations"),
                "c_over_numpy": median(t_ocp) / median(t_np),
                "objective": measures(np_loop, traj, scenario)["objective"]},
            "ipopt_reference": {
                "wall_s_median": median(t_ref), "status": ref.status,
                "objective": measures(ref, traj, scenario)["objective"],
                "nlp_iterations": ref.info.get("nlp_iterations"), "breakdown": breakdown(ref)},
            "solver": ocp.info.get("solver"),
            "nlp_iterations": ocp.info.get("nlp_iterations"),
        },
        "ratios": {
            "ocp_objective_over_pointwise": m_ocp["objective"] / m_pw["objective"],
            "ocp_wall_over_pointwise_wall": median(t_ocp) / median(t_pw),
            "ocp_wall_over_pointwise_wall_rounds": round_ratios(t_ocp, t_pw),
            "ocp_wall_over_tuned_pointwise_wall": median(t_ocp) / median(t_pt),
            "ocp_one_thread_wall_over_pointwise_wall": median(t_one) / median(t_pw),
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


def breakdown(sol) -> dict[str, Any]:
    """Where one OCP solve's time goes: the DP guess of every branch, the interval search, the
    transcription, then per solver iteration the evaluations of f with its gradient and Hessian
    (the C call over all samples and the assembly), the banded Newton systems (the interior
    point) and the rest of the solver (its solve time less both) [ms]."""
    info = sol.info
    ev = dict(info.get("evaluations_s", {}))
    its = max(int(info.get("nlp_iterations") or 0), 1)
    band = ev.pop("band_systems", 0.0)
    # An infeasible branch's wall time is its guess, which proved it infeasible.
    guesses = {k: 1e3 * v.get("guess_s", v["wall_s"])
               for k, v in (info.get("branches") or {}).items()}
    return {
        "dp_guess_ms_per_branch": guesses,
        "intervals_ms": 1e3 * info.get("intervals_s", 0.0),
        "transcribe_and_build_ms": 1e3 * (info.get("transcribe_s", 0.0)
                                          + info.get("build_s", 0.0)),
        "solver": info.get("solver"),
        "iterations": its,
        "per_iteration_ms": {
            "evaluations": 1e3 * sum(ev.values()) / its,
            "newton_systems": 1e3 * band / its,
            "solver_itself": 1e3 * (info.get("solve_s", 0.0) - sum(ev.values()) - band) / its,
        },
    }


CHILD = """
import json, resource, sys, time
from ocp.base.scenario import load
from ocp.task.planner import plan
from ocp.methods import optimal
sc = load(sys.argv[1], sys.argv[2:])
t0 = time.perf_counter()
traj = plan(sc)
t1 = time.perf_counter()
sol = optimal.solve(traj, sc)
wall = time.perf_counter() - t1
# VmHWM, not ru_maxrss: Linux keeps ru_maxrss across exec, so it would report the parent's peak.
hwm = next(int(line.split()[1]) for line in open("/proc/self/status") if line.startswith("VmHWM"))
print(json.dumps({"samples": traj.samples, "penetrations": len(traj.points), "wall_s": wall,
                  "plan_s": t1 - t0,
                  "status": sol.status, "ok": sol.ok, "peak_rss_mb": hwm / 1024}))
"""


def constrained_ratio(scenario: Scenario, env: str, overrides: list[str], repeats: int
                      ) -> dict[str, Any]:
    """The OCP with CONSTRAINED (clearance and ratings given) against the OCP without, same
    trajectory, same run: wall-time medians and their ratio."""
    traj = plan(scenario)
    limited = load(env, [*overrides, *CONSTRAINED])
    runs = alternated({"free": lambda: optimal.solve(traj, scenario),
                       "limited": lambda: optimal.solve(traj, limited)}, repeats)
    (t_free, free), (t_lim, lim) = runs["free"], runs["limited"]
    required(lim, constrained_case())
    m = measures(lim, traj, limited)
    return {"limits": list(CONSTRAINED), "status": lim.status, "ok": lim.ok,
            "within_limits": m.get("within_limits"), "objective": m.get("objective"),
            "nlp_iterations": {"free": free.info.get("nlp_iterations"),
                               "constrained": lim.info.get("nlp_iterations")},
            "wall_s_median": {"free": median(t_free), "constrained": median(t_lim)},
            "ratio": median(t_lim) / median(t_free),
            "ratio_rounds": round_ratios(t_lim, t_free)}


def commands(env: str, overrides: list[str], repeats: int) -> dict[str, Any]:
    """`headscan solve` (three methods, validation, figures, files) and `headscan points` as
    whole processes, from start to exit: wall-time medians over repeated runs."""
    import tempfile

    sets = [a for o in overrides for a in ("--set", o)]
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, args in (("solve", ["solve", env, "--out", f"{tmp}/out", "--quiet", *sets]),
                           ("points", ["points", env, *sets])):
            walls, codes = [], []
            for _ in range(repeats):
                t0 = time.perf_counter()
                res = subprocess.run([sys.executable, "-m", "ocp.cli", *args],
                                     capture_output=True, text=True, check=False,
                                     env={**os.environ, "PYTHONPATH": str(ROOT)})
                walls.append(time.perf_counter() - t0)
                codes.append(res.returncode)
            # A run that failed measured nothing: the target is then not met.
            out[name] = {"command": "headscan " + " ".join(args).replace(tmp, "TMP"),
                         "wall_s_median": median(walls) if not any(codes) else None,
                         "wall_s": walls, "exit_codes": codes}
    return out


def committed_objective() -> float | None:
    """The OCP objective in the committed results/noload/summary.json, if there is one."""
    try:
        return float(json.loads(COMMITTED.read_text())["methods"]["ocp"]["objective"])
    except (OSError, KeyError, TypeError, ValueError):
        return None


def target(value: float | None, limit: float, unit: str, what: str, at_most: bool = True,
           rounds: list[float] | None = None) -> dict[str, Any]:
    """One target of the performance issue: the measured value against its limit; rounds:
    the same ratio in each round that measured it (its least and largest are kept), where it
    is a ratio of medians of alternated rounds."""
    met = value is not None and (value <= limit if at_most else value >= limit)
    out = {"what": what, "value": value, "limit": limit, "unit": unit,
           "at_most": at_most, "met": bool(met)}
    if rounds:
        out["rounds"] = {"count": len(rounds), "least": min(rounds), "largest": max(rounds)}
    return out


def targets(out: dict[str, Any], default: bool = True) -> dict[str, dict[str, Any]]:
    """The targets of the speed issue, each with its measured value and whether it is met;
    default: the bench ran the repository's environment.toml without overrides (else the
    committed objective is not its reference, and that target is not measured)."""
    base, heavy = out["pointwise_vs_ocp"], out["pointwise_vs_ocp_payload_3kg"]
    ref = committed_objective() if default else None
    J = base["ocp"]["objective"]
    change = abs(J / ref - 1) if ref and J is not None else None
    cmds = out.get("commands", {})
    return {
        "ocp_over_pointwise_default": target(
            base["ratios"]["ocp_wall_over_pointwise_wall"], 1.0, "ratio",
            "OCP (branch auto) wall over the pointwise C iteration's at the default gain",
            rounds=base["ratios"].get("ocp_wall_over_pointwise_wall_rounds")),
        "ocp_objective_unchanged": target(
            change, 1e-6, "relative",
            f"relative change of the OCP objective from the committed results/noload ({ref})"),
        "ocp_within_limits_default": target(
            float(bool(base["ocp"]["within_limits"])), 1.0, "bool", "every limit met",
            at_most=False),
        "ocp_over_pointwise_payload_3kg": target(
            heavy["ratios"]["ocp_wall_over_pointwise_wall"], 1.0, "ratio",
            "the same on the 3 kg payload",
            rounds=heavy["ratios"].get("ocp_wall_over_pointwise_wall_rounds")),
        "full_head_ocp_wall": target(
            out["full_head"].get("wall_s_median"), 1.0, "s",
            "OCP on the full head (the solve, in a fresh process, median)"),
        "constrained_over_free": target(out["constrained"]["ratio"], 1.5, "ratio",
                                        "OCP with clearance and ratings over without",
                                        rounds=out["constrained"].get("ratio_rounds")),
        "solve_command_wall": target(cmds.get("solve", {}).get("wall_s_median"), 2.5, "s",
                                     "`headscan solve` as a whole process, median"),
        "points_command_wall": target(cmds.get("points", {}).get("wall_s_median"), 1.0, "s",
                                      "`headscan points` as a whole process, median"),
        "sweep_speedup": target(out["sweep"].get("speedup"), 1.8, "ratio",
                                "32-case sweep on 2 local workers over serial", at_most=False,
                                rounds=out["sweep"].get("speedup_rounds")),
        "scaling_exponent": target(out["scaling"].get("largest_step_exponent"), 1.05, "",
                                   "OCP wall ~ samples^k on the largest step (10k -> 100k)"),
    }


def run_child(env: str, overrides: list[str]) -> dict[str, Any]:
    """Plan and solve the OCP in a fresh process (wall_s: the solve; plan_s: the planning);
    its own peak memory is measured there."""
    res = subprocess.run([sys.executable, "-c", CHILD, env, *overrides], capture_output=True,
                         text=True, check=False, env={**os.environ, "PYTHONPATH": str(ROOT)})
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
        "plan_s_median": median(r["plan_s"] for r in ok),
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
                     "plan_s_median": median(r["plan_s"] for r in ok) if ok else None,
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
    # the kernel's warning that its local TCP socket is unencrypted is not the bench's news
    NotebookClient(nb, timeout=600, kernel_name="python3",
                   extra_arguments=["--IPKernelApp.log_level=ERROR"],
                   resources={"metadata": {"path": str(path.parent)}}).execute()
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "target_at_most_120_s": wall <= 120}


#: Where `headscan bench` writes without --out: the committed file, or beside it for --quick.
FULL_OUT, QUICK_OUT = "results/benchmark.json", "benchmark-quick.json"

SWEEP_PARAMS = ("robot.L1=1.15:1.5:8", "robot.payload_mass=0,1,2,3")  # 32 cases


#: Alternated rounds of the sweep's serial, cluster and Dask-defaults runs (about 5, 3 and 3 s).
SWEEP_ROUNDS = 3


def sweep_speedup(env: str, overrides: list[str], quick: bool) -> dict[str, Any]:
    """A 32-case sweep on a LocalCluster (one worker per core) against the same sweep solved
    one after another in this process (run_sweep's serial mode: the same checks, journal, CSV
    and figure), in SWEEP_ROUNDS alternated rounds (medians); the cluster's start-up is
    included in its time. Both start as warm: matplotlib and distributed are imported first
    (the serial run had paid matplotlib's import, about 0.4 s, and the first cluster
    distributed's, 0.25 s). Each round also runs the cluster with Dask's default settings
    (sweep.QUIET's comparison; the two in turn first), and
    once the serial sweep on one thread per case, as a worker solves them: the same work as
    the cluster's, whose pace on the cluster gives the same-work ceiling."""
    import tempfile

    from ocp.outputs.figures import pyplot
    from ocp.studies.sweep import cases, parse_param, run_sweep

    params = [parse_param(p) for p in SWEEP_PARAMS]
    if quick:
        params = [parse_param("robot.L1=1.15:1.5:4"), parse_param("robot.payload_mass=0")]
    grid = cases(params)
    base = tuple(overrides)
    env_abs = str(Path(env).resolve())
    runs = {"serial": {"serial": True}, "local_cluster": {},
            "dask_defaults": {"dask_defaults": True}}
    walls: dict[str, list[float]] = defaultdict(list)
    sums: dict[str, list[float]] = defaultdict(list)
    same, reference = True, None
    pyplot()
    import distributed  # noqa: F401  (imported here, not in the first cluster's time)

    def run(name: str, out: Path, **kw: Any) -> list[dict[str, Any]]:
        nonlocal same, reference
        t0 = time.perf_counter()
        rows = run_sweep(env_abs, base, params, out, quiet=True, **kw)
        walls[name].append(time.perf_counter() - t0)
        sums[name].append(sum(r["wall_s"] for r in rows))
        reference = reference or rows
        same = same and all(a.get("objective") == b.get("objective") and
                            a["status"] == b["status"]
                            for a, b in zip(reference, rows, strict=True))
        return rows

    with tempfile.TemporaryDirectory() as tmp:
        clusters = ["local_cluster", "dask_defaults"]
        for n in range(1 if quick else SWEEP_ROUNDS):
            for name in ["serial", *(clusters if n % 2 == 0 else clusters[::-1])]:
                run(name, Path(tmp) / f"{name}{n}", **runs[name])
        with parallel.single_threaded():
            run("serial_one_thread", Path(tmp) / "one_thread", serial=True)
    ceiling = parallel_ceiling(os.cpu_count() or 1, 1 if quick else 3)
    wall = {k: median(v) for k, v in walls.items()}
    work = {k: median(v) for k, v in sums.items()}
    workers = os.cpu_count() or 1
    speedup = wall["serial"] / wall["local_cluster"]
    parent = wall["serial"] - work["serial"]
    return {"cases": len(grid), "params": list(SWEEP_PARAMS) if not quick else "quick",
            "workers": workers, "rounds": len(walls["serial"]), "serial_s": wall["serial"],
            "local_cluster_s": wall["local_cluster"], "serial_s_rounds": walls["serial"],
            "local_cluster_s_rounds": walls["local_cluster"], "speedup": speedup,
            "speedup_rounds": [a / b for a, b in zip(walls["serial"], walls["local_cluster"],
                                                     strict=True)],
            "same_results": same, "serial_one_thread_s": wall["serial_one_thread"],
            "speedup_over_one_thread_serial": wall["serial_one_thread"] / wall["local_cluster"],
            "solved": sum(1 for r in reference or [] if r["ok"]),
            "case_wall_s_sum": work,
            # The speed-up with no start-up and the workers never idle, at the pace the cases
            # keep on the cluster (each slower while the other worker runs) against the same
            # cases on one thread one after another: the ceiling for this work, where
            # machine_ceiling is the one for pure Python.
            "same_work_ceiling": workers * work["serial_one_thread"] / work["local_cluster"],
            # The serial run's own work besides its cases (checks, journal, CSV and figure),
            # which the cluster's parent does too; and the speed-up over the serial run if the
            # cluster cost nothing more: that work, then the cases at the pace they kept on it
            # split evenly (no start-up, hand-offs or tail).
            "parent_s": parent,
            "ceiling_over_serial": wall["serial"] / (parent + work["local_cluster"] / workers),
            "dask_defaults": {
                "meaning": "the same cluster sweep with Dask's default worker settings, not "
                           "sweep.QUIET, alternated with it",
                "local_cluster_s": wall["dask_defaults"],
                "local_cluster_s_rounds": walls["dask_defaults"],
                "case_wall_s_sum": work["dask_defaults"],
                "quiet_over_defaults_wall": wall["local_cluster"] / wall["dask_defaults"],
                "quiet_over_defaults_case_walls": work["local_cluster"] / work["dask_defaults"]},
            "machine_ceiling": ceiling,
            "speedup_over_ceiling": speedup / ceiling["speedup_ceiling"]}


#: A fixed CPU-bound kernel (pure Python, about a second), for parallel_ceiling.
SPIN = ("import math, time\nt = time.perf_counter()\ns = 0.0\n"
        "for i in range(4_000_000):\n    s += math.sin(i)\nprint(time.perf_counter() - t)")


def parallel_ceiling(workers: int = 2, repeats: int = 3) -> dict[str, Any]:
    """What this machine gives a perfectly parallel job: SPIN alone against ``workers`` copies
    at once (processes, no shared work). The speed-up ceiling is workers x t_alone / t_together;
    below ``workers`` where the cores share a physical core or its caches."""
    def spin_times(n: int) -> list[float]:
        procs = [subprocess.Popen([sys.executable, "-c", SPIN], stdout=subprocess.PIPE,
                                  text=True) for _ in range(n)]
        return [float(p.communicate()[0]) for p in procs]

    alone = median(t for _ in range(repeats) for t in spin_times(1))
    together = median(t for _ in range(repeats) for t in spin_times(workers))
    return {"workers": workers, "alone_s": alone, "together_s": together,
            "speedup_ceiling": workers * alone / together}


def bounds(env: str, overrides: list[str], repeats: int) -> dict[str, Any]:
    """The two per-sample global searches `headscan solve` runs beside the methods (the lower
    bound, the pointwise certificate's minimum), one after the other on one thread: wall-time
    medians on the default scenario and with the head clearance."""
    def case(sc: Scenario) -> dict[str, Any]:
        traj = plan(sc)
        t_lb, (J, _) = timed(lambda: lower_bound(traj, sc), repeats)
        t_im, _ = timed(lambda: iteration_minimum(traj, sc), repeats)
        return {"lower_bound_wall_s_median": median(t_lb),
                "iteration_minimum_wall_s_median": median(t_im), "lower_bound": J}

    return {name: case(load(env, [*overrides, *extra]))
            for name, extra in (("default", []), ("clearance", ["limits.head_clearance=0.08"]))}


def machine() -> dict[str, Any]:
    return {"python": platform.python_version(), "machine": platform.machine(),
            "cpus": os.cpu_count(), "load_avg_1min": os.getloadavg()[0],
            "date": time.strftime("%Y-%m-%dT%H:%M:%S%z")}


def run_all(env: str, overrides: list[str], quick: bool = False, quiet: bool = False
            ) -> dict[str, Any]:
    """Every benchmark section; C-library numbers come from symbolic.cbench when present."""
    scenario = load(env, overrides)
    repeats = 2 if quick else 5
    # In-process solves, alternated (alternated): cheap, so more rounds than the processes.
    rounds = 2 if quick else 7
    # Every case solved once before any timing: a user's scenario that one of them does not
    # solve is reported at once, not after minutes of benchmarks.
    traj = plan(scenario)
    for sc, what, methods in ((scenario, "the scenario", (optimal, pointwise)),
                              (load(env, [*overrides, "robot.payload_mass=3"]),
                               "the scenario with a 3 kg payload", (optimal, pointwise)),
                              (load(env, [*overrides, *CONSTRAINED]), constrained_case(),
                               (optimal,))):
        for method in methods:
            required(method.solve(traj, sc), what)
    prog = Progress("bench", 6, unit="sections", quiet=quiet, every=0)
    out: dict[str, Any] = {"machine": machine(), "warm_up": warm_up(),
                           "command": "headscan bench" + (" --quick" if quick else "")}
    prog.update(1)
    out["pointwise_vs_ocp"] = pointwise_vs_ocp(scenario, rounds)
    payload = load(env, [*overrides, "robot.payload_mass=3"])
    out["pointwise_vs_ocp_payload_3kg"] = pointwise_vs_ocp(payload, rounds,
                                                           "the scenario with a 3 kg payload")
    prog.update(2)
    out["full_head"] = full_head(env, overrides, 1 if quick else 3)
    out["constrained"] = constrained_ratio(scenario, env, overrides, rounds)
    out["bounds"] = bounds(env, overrides, repeats)
    out["commands"] = commands(env, overrides, 2 if quick else COMMAND_REPEATS)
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
    default = not overrides and Path(env).resolve() == ROOT / "environment.toml"
    out["targets"] = targets(out, default)
    return out


def main(args) -> int:
    """Run the benchmarks and write the JSON atomically."""
    load(args.env, tuple(args.set or ()))  # a bad file is exit 2 before any timing
    # a quick run's numbers are not the committed ones: they go elsewhere unless told
    out = check_out_file(Path(args.out or (QUICK_OUT if args.quick else FULL_OUT)))
    result = run_all(args.env, list(args.set or ()), quick=args.quick, quiet=args.quiet)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_json(out, result)
    r = result["pointwise_vs_ocp"]
    print(f"pointwise {r['pointwise']['wall_s_median']:.3f} s, objective "
          f"{r['pointwise']['objective']:.2f} (limits: {r['pointwise']['within_limits']}); "
          f"ocp {r['ocp']['wall_s_median']:.3f} s, objective {r['ocp']['objective']:.2f} "
          f"(limits: {r['ocp']['within_limits']}); wrote {out}")
    if args.quick:
        print("  (a --quick run: fewer repeats, rounds and sizes, so the targets below are "
              "judged on rougher numbers than a full run's)")
    for name, t in result["targets"].items():
        print(f"  {'met' if t['met'] else 'NOT met':>7}  {name}: {t['value']} "
              f"({'<=' if t['at_most'] else '>='} {t['limit']} {t['unit']})")
    return 0
