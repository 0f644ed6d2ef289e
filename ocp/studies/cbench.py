"""Benchmark of the generated C library, for ``headscan bench``.

``run(scenario)`` measures, in one process:

- nanoseconds per call of headscan_dgm, headscan_jacobian, headscan_static_torques and
  headscan_pointwise_step from a C driver (ocp/studies/c/headscan_bench.c, -O2, many calls per
  run, median of runs) over random reachable poses near the scenario's trajectory;
- the same quantities through the CasADi Functions called from Python, and the static torques
  through Pinocchio's Python API, per call, and their ratios to C;
- the report's pointwise iteration (eq. 26) over the whole default trajectory, driven from C and
  from Python (CasADi step in a Python loop): wall time, median of runs.

Everything returned is plain JSON (dicts, lists, numbers, strings); units are in the key names.
Medians are the figures; ``*_best`` (the fastest run) and ``*_runs`` show how noisy the machine
was (other processes on the same cores slow some runs down).
Nothing is written except the compiled driver, cached like the library (ocp.model.clib).
"""

from __future__ import annotations

import platform
import statistics
import subprocess
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ocp.model import clib

if TYPE_CHECKING:
    from ocp.base.scenario import Scenario

DRIVER = Path(__file__).parent / "c" / "headscan_bench.c"
CFLAGS = ("-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic")
FUNCTIONS = ("dgm", "jacobian", "static_torques", "pointwise_step")
TARGET_NS_PER_POSE = 300.0
POSES = 256


def build_driver() -> Path:
    """Compile the benchmark driver with the library's sources (cached by content and flags)."""
    return clib.compile_cached(((DRIVER.parent, DRIVER.name), *clib.SOURCES), clib.HEADERS,
                               CFLAGS, "headscan_bench", "the benchmark")


def _compiler_version() -> str:
    try:
        out = subprocess.run([clib.compiler(), "--version"], capture_output=True, text=True)
        return out.stdout.splitlines()[0] if out.stdout else "unknown"
    except OSError:
        return "unknown"


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def sample_poses(scenario: Scenario, n: int = POSES, seed: int = 0) -> dict[str, np.ndarray]:
    """Random reachable poses near the scenario's trajectory: q (n, 5) on branch [1, 1] at the
    intuitive d2 shifted by up to 5 cm, the step's target Xd (n, 4, alpha_arm) a little off
    DGM(q), the trajectory's contact force F (n, 3)."""
    from ocp.methods.intuitive import intuitive_d2
    from ocp.model.functions import evaluate
    from ocp.model.poses import poses
    from ocp.task.planner import plan

    rng = np.random.default_rng(seed)
    traj = plan(scenario)
    p = scenario.robot.params()
    k = rng.choice(traj.samples, 4 * n)
    X, F = traj.X[:, k], traj.F[:, k]
    d2 = intuitive_d2(X) + rng.uniform(-0.05, 0.05, k.size)
    Q, c4 = poses(X, d2, (1, 1), p)
    keep = np.flatnonzero(np.abs(c4) <= 1)[:n]
    if keep.size < n:
        raise RuntimeError(f"only {keep.size} of {n} benchmark poses are reachable")
    Q, F = Q[:, keep], F[:, keep]
    Xd = evaluate("dgm", Q, p) + rng.normal(0.0, 1e-4, (4, n))
    return {"q": Q.T.copy(), "Xd": Xd.T.copy(), "F": F.T.copy(), "p": p}


def _driver_input(poses: dict[str, np.ndarray], K: float, k0: float) -> str:
    rows = [str(len(poses["q"])), " ".join(f"{v:.17g}" for v in poses["p"]), f"{K:.17g} {k0:.17g}"]
    for q, Xd, F in zip(poses["q"], poses["Xd"], poses["F"], strict=True):
        rows.append(" ".join(f"{v:.17g}" for v in (*q, *Xd, *F)))
    return "\n".join(rows) + "\n"


def c_timings(poses: dict[str, np.ndarray], K: float, k0: float, repeats: int,
              min_run_ms: float) -> dict[str, Any]:
    """Run the C driver: per function {ns_per_call (median), ns_per_call_runs, calls_per_run}."""
    exe = build_driver()
    result = subprocess.run([str(exe), str(repeats), f"{min_run_ms:g}"],
                            input=_driver_input(poses, K, k0), capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"headscan_bench failed: {result.stderr.strip()}")
    out: dict[str, Any] = {}
    for line in result.stdout.splitlines():
        words = line.split()
        if len(words) > 3 and words[1] == "ns_per_call":
            runs_at = words.index("runs")
            calls_at = words.index("calls_per_run")
            runs = [float(w) for w in words[runs_at + 1:calls_at]]
            out[words[0]] = {
                "ns_per_call": float(words[2]),
                "ns_per_call_best": min(runs),
                "ns_per_call_runs": runs,
                "calls_per_run": int(words[calls_at + 1]),
            }
    return out


def _per_call_ns(call, args: list[tuple], repeats: int, min_run_s: float) -> dict[str, Any]:
    """Median over runs of the time per call of call(*a) for a in args, in ns."""
    for a in args[:8]:  # warm up
        call(*a)
    t0 = time.perf_counter()
    for a in args:
        call(*a)
    sweeps = max(1, int(min_run_s / max(time.perf_counter() - t0, 1e-9)) + 1)
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(sweeps):
            for a in args:
                call(*a)
        runs.append(1e9 * (time.perf_counter() - t0) / (sweeps * len(args)))
    return {"ns_per_call": statistics.median(runs), "ns_per_call_best": min(runs),
            "ns_per_call_runs": runs, "calls_per_run": sweeps * len(args)}


def casadi_timings(poses: dict[str, np.ndarray], K: float, k0: float, repeats: int,
                   min_run_s: float) -> dict[str, Any]:
    """The four quantities through CasADi Functions called from Python with NumPy arguments."""
    from ocp.methods.pointwise import casadi_step
    from ocp.model.functions import function

    p = poses["p"]
    q, Xd, F = poses["q"], poses["Xd"], poses["F"]
    qF = list(zip(q, F, strict=True))
    calls = {
        "dgm": (function("dgm"), [(qk, p) for qk in q]),
        "jacobian": (function("jacobian"), [(qk, p) for qk in q]),
        "static_torques": (function("static_torques"), [(qk, Fk, p) for qk, Fk in qF]),
        "pointwise_step": (casadi_step(), [(qk, Xk, Fk, p, K, k0)
                                           for (qk, Fk), Xk in zip(qF, Xd, strict=True)]),
    }
    return {name: _per_call_ns(fn, args, repeats, min_run_s) for name, (fn, args) in calls.items()}


# --- Pinocchio ------------------------------------------------------------------------------


def pinocchio_model(scenario: Scenario):
    """The manipulator in Pinocchio, loaded from the toolkit's URDF (whose agreement with the
    model tests/outputs/test_urdf.py checks); returns (model, joint-5-to-tip transform)."""
    from dataclasses import replace

    import pinocchio as pin

    from ocp.outputs.urdf import urdf_text

    # Every revolute joint ranged, so none is "continuous" (a (cos, sin) pair in Pinocchio's q).
    wide = (-10.0, 10.0)
    limits = replace(scenario.limits, theta1=wide, theta3=wide, theta4=wide, theta5=wide)
    model = pin.buildModelFromXML(urdf_text(scenario.with_changes(limits=limits)))
    return model, model.frames[model.getFrameId("probe_tip")].placement


def pinocchio_static_torques(model, jMtip):
    """tau(q, F): forward kinematics, the contact force at the tip as fext, RNEA at rest."""
    import pinocchio as pin

    data = model.createData()
    zero = np.zeros(model.nv)
    last = model.njoints - 1
    fext = [pin.Force.Zero() for _ in range(model.njoints)]
    R_tip = jMtip.rotation

    def torques(q: np.ndarray, F: np.ndarray) -> np.ndarray:
        pin.forwardKinematics(model, data, q)
        f_tip = pin.Force(R_tip.T @ data.oMi[last].rotation.T @ F, np.zeros(3))
        fext[last] = jMtip.act(f_tip)
        return pin.rnea(model, data, q, zero, zero, fext)[2:]

    return torques


def pinocchio_timings(scenario: Scenario, poses: dict[str, np.ndarray], repeats: int,
                      min_run_s: float) -> dict[str, Any]:
    """Static torques through Pinocchio's Python API, per call, and its largest difference from
    the C library's; {"status": "unavailable", ...} without Pinocchio."""
    try:
        import pinocchio as pin
    except ImportError as exc:
        return {"status": "unavailable", "reason": f"import pinocchio: {exc}"}
    model, jMtip = pinocchio_model(scenario)
    torques = pinocchio_static_torques(model, jMtip)
    args = list(zip(poses["q"], poses["F"], strict=True))
    timing = _per_call_ns(torques, args, repeats, min_run_s)
    lib = clib.library()
    diff = 0.0
    for q, F in args:
        tau = np.zeros(3)
        lib.headscan_static_torques(clib.ptr(np.ascontiguousarray(q)),
                                    clib.ptr(np.ascontiguousarray(F)),
                                    clib.ptr(np.ascontiguousarray(poses["p"])), clib.ptr(tau))
        diff = max(diff, float(np.abs(torques(q, F) - tau).max()))
    return {"status": "ok", "version": pin.__version__,
            "static_torques": {**timing, "max_abs_difference_from_c_Nm": diff}}


# --- the pointwise method over a trajectory ---------------------------------------------------


def pointwise_timings(scenario: Scenario, repeats: int, quick: bool, python_repeats: int = 1
                      ) -> dict[str, Any]:
    """ocp.methods.pointwise.iterate over the default trajectory (quick: its first three
    penetrations) with engine "c" (repeats runs) and "casadi" (python_repeats runs; about 30 s
    each on the whole trajectory): wall time [s], median of runs, and their agreement."""
    from ocp.methods.pointwise import iterate
    from ocp.task.head import penetrations
    from ocp.task.planner import plan

    if quick:
        traj, which = plan(scenario, penetrations(scenario)[:3]), "first 3 penetrations"
    else:
        traj, which = plan(scenario), "whole default trajectory"
    runs: dict[str, list[float]] = {"c": [], "casadi": []}
    sols = {}
    for engine, n in (("c", repeats), ("casadi", max(1, python_repeats))):
        for _ in range(n):
            t0 = time.perf_counter()
            sols[engine] = iterate(traj, scenario, engine=engine)
            runs[engine].append(time.perf_counter() - t0)
    c, py = (statistics.median(runs[e]) for e in ("c", "casadi"))
    steps = sols["c"].info["iterations"]["total"]
    return {
        "trajectory": which,
        "samples": traj.samples,
        "steps_total": steps,
        "status_c": sols["c"].status,
        "status_casadi": sols["casadi"].status,
        "same_iterations": sols["c"].info["iterations"] == sols["casadi"].info["iterations"],
        "max_abs_difference_Q": float(np.abs(sols["c"].Q - sols["casadi"].Q).max()),
        "c_driven_wall_s": c,
        "c_driven_wall_s_best": min(runs["c"]),
        "c_driven_wall_s_runs": runs["c"],
        "c_driven_ns_per_step": 1e9 * c / steps,
        "python_driven_wall_s": py,
        "python_driven_wall_s_best": min(runs["casadi"]),
        "python_driven_wall_s_runs": runs["casadi"],
        "python_driven_ns_per_step": 1e9 * py / steps,
        "python_over_c": py / c,
    }


def run(scenario: Scenario, repeats: int = 7, quick: bool = False, *, python_repeats: int = 1
        ) -> dict[str, Any]:
    """The whole C-library benchmark as a JSON-able dict (see the module docstring).

    repeats: runs per C and per-call figure; python_repeats: runs of the Python-driven pointwise
    iteration (about 30 s each over the whole default trajectory, 3 s with quick)."""
    if repeats < 1:
        raise ValueError(f"repeats must be at least 1, got {repeats}")
    st = scenario.pointwise
    poses = sample_poses(scenario, 64 if quick else POSES)
    c_run_ms, py_run_s = (5.0, 0.05) if quick else (20.0, 0.3)
    c = c_timings(poses, st.K, st.k0, repeats, c_run_ms)
    c_per_fn = {name: c[f"headscan_{name}"] for name in FUNCTIONS}
    four = sum(v["ns_per_call"] for v in c_per_fn.values())
    ca_per_fn = casadi_timings(poses, st.K, st.k0, repeats, py_run_s)
    pin_res = pinocchio_timings(scenario, poses, repeats, py_run_s)
    ratios: dict[str, Any] = {
        "casadi_over_c": {n: ca_per_fn[n]["ns_per_call"] / c_per_fn[n]["ns_per_call"]
                          for n in FUNCTIONS},
    }
    if pin_res["status"] == "ok":
        ratios["pinocchio_over_c"] = {
            "static_torques": pin_res["static_torques"]["ns_per_call"]
            / c_per_fn["static_torques"]["ns_per_call"]}
    else:
        ratios["pinocchio_over_c"] = "unavailable"
    return {
        "machine": {"cpu": _cpu(), "python": platform.python_version(),
                    "compiler": _compiler_version(), "cflags": " ".join(CFLAGS)},
        "poses": {"count": len(poses["q"]), "repeats": repeats, "quick": quick,
                  "what": "random reachable poses on branch [1, 1] near the default trajectory "
                          "(intuitive d2 +- 5 cm), the trajectory's contact forces"},
        "c": {
            **c_per_fn,
            "all_four_sum_ns_per_pose": four,
            "all_four_one_loop_ns_per_pose": c["all_four"]["ns_per_call"],
            "target_ns_per_pose": TARGET_NS_PER_POSE,
            "within_target": bool(four < TARGET_NS_PER_POSE),
        },
        "casadi_python": {**ca_per_fn,
                          "what": "CasADi Function called from Python with NumPy arrays, per "
                                  "call (Python call overhead included); pointwise_step is "
                                  "ocp.methods.pointwise.casadi_step"},
        "pinocchio_python": pin_res,
        "ratios": ratios,
        "pointwise_trajectory": pointwise_timings(scenario, repeats, quick, python_repeats),
    }
