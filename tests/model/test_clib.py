"""The C library as shipped by ``headscan codegen``: a warning-free build with the system cc, the
example program against the Python model, a sanitizer run with a random-input driver, and the
trajectory and valid-interval drivers against independent Python references.

(The element-wise model functions are compared with CasADi in tests/test_generated.py.)
"""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from reference import valid_pose

from ocp import cli
from ocp.base.errors import UserError
from ocp.base.scenario import load
from ocp.methods.pointwise import casadi_step, start_pose
from ocp.methods.problem import bound_vector
from ocp.model import clib
from ocp.model.functions import function
from ocp.outputs import export
from ocp.task.head import penetrations
from ocp.task.planner import plan

STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
SANITIZE = "-O1 -g -fsanitize=address,undefined -fno-omit-frame-pointer"
SANITIZER_ENV = {"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=1",
                 "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1"}
LIBRARY = {*export.LIBRARY_NAMES, export.MARKER}
PRODUCTS = {"libheadscan.a", "libheadscan.so", "example"}
TAU_LINE = re.compile(r"^tau3 tau4 tau5 \[N m\]: (\S+) (\S+) (\S+)$", re.MULTILINE)


def codegen(*args: str) -> int:
    return cli.main(["codegen", *args])


def make(directory, *args: str, cflags: str | None = None) -> subprocess.CompletedProcess:
    cmd = ["make", "-C", str(directory), f"CC={clib.compiler()}", *args]
    if cflags is not None:
        cmd += [f"CFLAGS={cflags}", f"LDFLAGS={cflags}"]
    result = subprocess.run(cmd, capture_output=True, text=True)
    assert result.returncode == 0, f"{' '.join(cmd)} failed:\n{result.stdout}\n{result.stderr}"
    return result


def run(cmd: list[str], env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120,
                          env={**os.environ, **(env or {})})


def example_torques(stdout: str) -> np.ndarray:
    m = TAU_LINE.search(stdout)
    assert m, f"no torque line in {stdout!r}"
    return np.array([float(v) for v in m.groups()])


def python_torques(scenario) -> np.ndarray:
    """IGM at the intuitive d2 on branch [1, 1], then eq. 23, through the CasADi Functions."""
    pen = penetrations(scenario)[0]
    p = scenario.robot.params()
    d2 = np.hypot(pen.X[0], pen.X[1])
    out = np.array(function("igm")(pen.X, d2, 1, 1, p)).ravel()
    assert abs(out[5]) <= 1
    F = -scenario.task.force * pen.axis
    return np.array(function("static_torques")(out[:5], F, p)).ravel()


@pytest.fixture(scope="module")
def built(tmp_path_factory, root):
    out = tmp_path_factory.mktemp("codegen") / "lib"
    assert codegen(str(root / "environment.toml"), "--out", str(out)) == 0
    result = make(out, "-j4")
    return out, result


def test_codegen_writes_the_library_and_it_builds_warning_free(built, root):
    out, result = built
    assert {p.name for p in out.iterdir()} == LIBRARY | PRODUCTS | {
        "headscan.o", "headscan_model.o", "headscan.pic.o", "headscan_model.pic.o", "example.o"}
    assert "warning" not in (result.stdout + result.stderr).lower()
    assert all(f in result.stdout for f in STRICT)
    for home, name in export.LIBRARY_FILES:  # a copy of the committed library
        if home is not None:
            assert (out / name).read_bytes() == (home / name).read_bytes()
    # The shared library exports the public API; the static one holds both objects.
    lib = clib.load_library(out / "libheadscan.so")
    assert lib.headscan_static_torques
    members = run(["ar", "t", str(out / "libheadscan.a")]).stdout.split()
    assert members == ["headscan.o", "headscan_model.o"]


def test_make_clean_removes_every_build_product(built, tmp_path):
    out, _ = built
    copy = tmp_path / "lib"
    shutil.copytree(out, copy)
    make(copy, "clean")
    assert {p.name for p in copy.iterdir()} == LIBRARY


def test_example_prints_the_python_torques(built, scenario):
    out, _ = built
    result = run([str(out / "example")])
    assert result.returncode == 0, result.stderr
    assert len(result.stdout.splitlines()) == 1
    np.testing.assert_allclose(example_torques(result.stdout), python_torques(scenario),
                               rtol=1e-12, atol=0)


def test_example_follows_scenario_overrides(tmp_path, root, payload_scenario, capsys):
    out = tmp_path / "payload"
    assert codegen(str(root / "environment.toml"), "--set", "robot.payload_mass=3",
                   "--out", str(out)) == 0
    printed = capsys.readouterr().out.split()
    assert sorted(printed) == sorted(str(out / n) for n in LIBRARY)
    assert "--set robot.payload_mass=3" in (out / export.EXAMPLE_DATA).read_text()
    make(out, "example")
    result = run([str(out / "example")])
    assert result.returncode == 0
    got = example_torques(result.stdout)
    np.testing.assert_allclose(got, python_torques(payload_scenario), rtol=1e-12, atol=0)
    assert abs(got[1] - python_torques(load(root / "environment.toml"))[1]) > 1.0


def test_an_example_that_cannot_run_is_noted_and_it_exits_1(tmp_path, root, capsys):
    """L4 = 5 m: penetration 0 out of reach at its intuitive d2. The library is written (exit
    0) with one line that says the example will exit 1, and the example built from it does."""
    out = tmp_path / "far"
    assert codegen(str(root / "environment.toml"), "--set", "robot.L4=5", "--out",
                   str(out)) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "example.c will exit 1" in err[0] and "not reachable" in err[0]
    make(out, "example")
    result = run([str(out / "example")])
    assert result.returncode == 1 and "not reachable" in result.stderr
    assert codegen(str(root / "environment.toml"), "--out", str(tmp_path / "near")) == 0
    assert capsys.readouterr().err == ""


@pytest.fixture(scope="module")
def sanitized(tmp_path_factory, root):
    """The library built with ASan and UBSan, and the random driver linked against it."""
    probe_dir = tmp_path_factory.mktemp("probe")
    (probe_dir / "probe.c").write_text("int main(void) { return 0; }\n")
    probe = subprocess.run([clib.compiler(), *SANITIZE.split(), str(probe_dir / "probe.c"),
                            "-o", str(probe_dir / "probe")], capture_output=True, text=True)
    if probe.returncode != 0:
        pytest.skip(f"{clib.compiler()} cannot link the sanitizer runtime: "
                    f"{probe.stderr.strip().splitlines()[-1:]}")
    out = tmp_path_factory.mktemp("sanitize") / "lib"
    assert codegen(str(root / "environment.toml"), "--out", str(out)) == 0
    make(out, "-j4", cflags=SANITIZE)
    driver = out / "random_driver"
    cmd = [clib.compiler(), *STRICT, *SANITIZE.split(), f"-I{out}",
           str(root / "tests" / "model" / "c" / "random_driver.c"), str(out / "libheadscan.a"),
           "-lm", "-o", str(driver)]
    result = subprocess.run(cmd, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    return out, driver


def assert_clean_run(result: subprocess.CompletedProcess) -> None:
    report = result.stderr
    for marker in ("AddressSanitizer", "LeakSanitizer", "runtime error", "UndefinedBehavior"):
        assert marker not in report, report[-4000:]
    assert result.returncode == 0, f"exit {result.returncode}:\n{result.stdout}\n{report[-4000:]}"


@pytest.mark.slow
def test_example_is_clean_under_sanitizers(sanitized, scenario):
    out, _ = sanitized
    result = run([str(out / "example")], SANITIZER_ENV)
    assert_clean_run(result)
    np.testing.assert_allclose(example_torques(result.stdout), python_torques(scenario),
                               rtol=1e-12, atol=0)


@pytest.mark.slow
@pytest.mark.parametrize("seed", ["1", "2"])
def test_random_driver_is_clean_under_sanitizers(sanitized, seed):
    _, driver = sanitized
    result = run([str(driver), "3000", seed], SANITIZER_ENV)
    assert_clean_run(result)
    assert "failures 0" in result.stdout


@pytest.mark.slow
def test_the_interior_points_loop_is_clean_under_sanitizers(sanitized, root, tmp_path):
    """headscan_ocp_ipm_solve and the band kernels it calls on random banded QPs (convex or
    not, whole solves and cut short), every array at its exact size on the heap."""
    c_dir = root / "ocp" / "model" / "c"
    driver = tmp_path / "ipm_driver"
    cmd = [clib.compiler(), *SANITIZE.split(), f"-I{c_dir}",
           str(root / "tests" / "model" / "c" / "ipm_driver.c"),
           str(c_dir / "headscan_ocp_ipm.c"), str(c_dir / "headscan_ocp_band.c"), "-lm",
           "-o", str(driver)]
    build = subprocess.run(cmd, capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    result = run([str(driver), "400", "7"], SANITIZER_ENV)
    assert_clean_run(result)
    statuses = [int(v) for v in result.stdout.split("statuses")[1].split()[:6]]
    assert statuses[0] > 50 and "refused 0" in result.stdout   # converged: most convex ones


@pytest.mark.slow
def test_sanitizer_run_would_catch_an_overflow(sanitized, tmp_path):
    """The harness is not vacuous: an out-of-bounds read in a caller is reported and fails."""
    out, _ = sanitized
    src = tmp_path / "bad.c"
    src.write_text('#include "headscan.h"\n#include <stdlib.h>\n'
                   "int main(void) { double *q = malloc(4 * sizeof *q), p[HEADSCAN_NPARAM] = {0},"
                   " X[4]; q[0] = q[1] = q[2] = q[3] = 0; headscan_dgm(q, p, X);"
                   " free(q); return 0; }\n")
    exe = tmp_path / "bad"
    subprocess.run([clib.compiler(), *SANITIZE.split(), f"-I{out}", str(src),
                    str(out / "libheadscan.a"), "-lm", "-o", str(exe)], check=True)
    result = run([str(exe)], SANITIZER_ENV)
    assert result.returncode != 0 and "heap-buffer-overflow" in result.stderr


# --- headscan_pointwise_trajectory and headscan_valid_intervals against Python -------------


def python_trajectory(X, i, F, p, q0, K, k0, tol, max_iter):
    """headscan.h's contract written out: the CasADi step from a Python loop."""
    step = casadi_step()
    n = X.shape[0]
    Q, its, failed = np.zeros((n, 5)), np.zeros(n, int), 0
    q = np.array(q0, float)
    for s in range(n):
        Xd = X[s].copy()
        if i == 2:
            Xd[3] = -Xd[3]
        it, converged = 0, False
        while not converged and it < max_iter:
            qn = np.array(step(q, Xd, F[s], p, K, k0)).ravel()
            converged, q, it = math.hypot(*(qn - q)) < tol, qn, it + 1  # |dq| < tol
        if not converged:
            it, failed = max_iter + 1, failed + 1
        Q[s], its[s] = q, it
    return failed, Q, its


def synthetic_trajectory(rng, p, i, n):
    """A smooth joint path, its physical task on branch i, random forces, the start pose."""
    q0 = rng.uniform(-2, 2, 5)
    q0[1] = rng.uniform(0.2, 1.2)
    q0[3] = rng.choice([-1, 1]) * rng.uniform(0.4, 2.2)
    Q = q0[:, None] + np.outer(rng.uniform(-0.01, 0.01, 5), np.arange(n))
    X = np.array(function("dgm").map(n)(Q, p)).T
    if i == 2:
        X[:, 3] = -X[:, 3]
    F = rng.uniform(-25, 25, (n, 3))
    return X, F, q0 + rng.normal(0, 1e-3, 5)


def test_pointwise_trajectory_equals_a_python_loop_on_the_default_task(scenario):
    traj = plan(scenario, penetrations(scenario)[:2])
    st = scenario.pointwise
    p = scenario.robot.params()
    sl = slice(180, 420)  # the move between the first two dwells, and the start of the next
    X, F = traj.X.T[sl].copy(), traj.F.T[sl].copy()
    q0 = start_pose(traj, scenario, st.branch)
    got = clib.pointwise_trajectory(X, 1, F, p, q0, st.K, st.k0, st.tolerance, st.max_iter)
    want = python_trajectory(X, 1, F, p, q0, st.K, st.k0, st.tolerance, st.max_iter)
    assert got[0] == want[0] == 0
    np.testing.assert_allclose(got[1], want[1], rtol=0, atol=1e-10)
    np.testing.assert_array_equal(got[2], want[2])
    assert got[2].max() > 5  # the samples really iterate


@pytest.mark.parametrize("i", [1, 2])
def test_pointwise_trajectory_equals_a_python_loop_on_random_paths(scenario, i):
    rng = np.random.default_rng(10 + i)
    p0 = scenario.robot.params()
    not_converged = 0
    for case in range(6):
        p = p0 * rng.uniform(0.9, 1.1, p0.size)
        X, F, q0 = synthetic_trajectory(rng, p, i, 15)
        max_iter = 4 if case % 2 else 200
        got = clib.pointwise_trajectory(X, i, F, p, q0, 1.0, 1e-3, 1e-9, max_iter)
        want = python_trajectory(X, i, F, p, q0, 1.0, 1e-3, 1e-9, max_iter)
        assert got[0] == want[0]
        np.testing.assert_allclose(got[1], want[1], rtol=0, atol=1e-10)
        np.testing.assert_array_equal(got[2], want[2])
        not_converged += got[0]
    assert not_converged > 0  # the count of samples at max_iter + 1 is exercised


def test_pointwise_trajectory_reports_a_failed_sample(scenario):
    """A NaN task at sample 5: -(5 + 1), the rows before it as usual, row 5 the last (finite)
    iterate with the number of the step that failed, the rows after it not written."""
    rng = np.random.default_rng(7)
    p = scenario.robot.params()
    X, F, q0 = synthetic_trajectory(rng, p, 1, 8)
    X[5, 2] = np.nan
    rc, Q, its = clib.pointwise_trajectory(X, 1, F, p, q0, 1.0, 1e-3, 1e-9, 200)
    assert rc == -6
    _, Q_ref, its_ref = python_trajectory(X[:5], 1, F[:5], p, q0, 1.0, 1e-3, 1e-9, 200)
    np.testing.assert_allclose(Q[:5], Q_ref, rtol=0, atol=1e-10)
    np.testing.assert_array_equal(its[:5], its_ref)
    np.testing.assert_array_equal(Q[5], Q[4])  # the step from sample 4's answer failed at once
    assert its[5] == 1
    assert np.isnan(Q[6:]).all() and (its[6:] == 0).all()


def test_pointwise_trajectory_reports_a_diverging_gain(scenario):
    """K = 50 overshoots (the task error grows by 1 - K per step): the iterate leaves the range
    of doubles and the step failing is reported at sample 0, not answered."""
    rng = np.random.default_rng(8)
    p = scenario.robot.params()
    X, F, q0 = synthetic_trajectory(rng, p, 1, 4)
    rc, Q, its = clib.pointwise_trajectory(X, 1, F, p, q0, 50.0, 1e-3, 1e-9, 2000)
    assert rc == -1
    assert np.isfinite(Q[0]).all() and np.abs(Q[0]).max() > 1e6 and 1 < its[0] < 2000
    assert np.isnan(Q[1:]).all()


def raw_trajectory(n, X, i, F, p, q0, K=1.0, k0=1e-3, tol=1e-9, max_iter=50):
    """headscan_pointwise_trajectory without the wrapper's checks: (status, Q, iterations)."""
    Q, its = np.full((max(n, 0), 5), 7.0), np.full(max(n, 0), 7, dtype=np.intc)
    X, F = np.ascontiguousarray(X), np.ascontiguousarray(F)
    rc = clib.library().headscan_pointwise_trajectory(
        n, clib.ptr(X), i, clib.ptr(F), clib.ptr(p), clib.ptr(q0), K, k0, tol, max_iter,
        clib.ptr(Q), its.ctypes.data_as(clib._I))
    return rc, Q, its


@pytest.mark.parametrize("bad", [
    {"i": 0}, {"i": 3}, {"i": -1}, {"i": -(2**31)}, {"n": -1}, {"K": np.nan}, {"k0": np.inf},
    {"tol": 0.0}, {"tol": -1e-9}, {"tol": np.nan}, {"max_iter": 0}, {"max_iter": 2**31 - 1},
    {"p_nan": 7}, {"q0_inf": 2},
])
def test_pointwise_trajectory_refuses_bad_arguments_with_its_own_code(scenario, bad):
    """Bad arguments are HEADSCAN_TRAJECTORY_BAD_ARGUMENT (INT_MIN), below every -(k + 1) of a
    failed sample, with nothing written; a branch other than 1 or 2 is never run as 1."""
    rng = np.random.default_rng(9)
    p = scenario.robot.params().copy()
    X, F, q0 = synthetic_trajectory(rng, p, 1, 3)
    if "p_nan" in bad:
        p[bad.pop("p_nan")] = np.nan  # c3z: not used by the step, still refused
    if "q0_inf" in bad:
        q0[bad.pop("q0_inf")] = np.inf
    kwargs = {"n": 3, "i": 1, **bad}
    n, i = kwargs.pop("n"), kwargs.pop("i")
    rc, Q, its = raw_trajectory(n, X, i, F, p, q0, **kwargs)
    assert rc == clib.TRAJECTORY_BAD_ARGUMENT
    assert (Q == 7.0).all() and (its == 7).all()


def test_pointwise_trajectory_wrapper_refuses_what_c_cannot_hold(scenario):
    rng = np.random.default_rng(9)
    p = scenario.robot.params()
    X, F, q0 = synthetic_trajectory(rng, p, 1, 3)
    for max_iter in (0, 2**31 - 1, 2**31, 2**40):
        with pytest.raises(ValueError, match="max_iter"):
            clib.pointwise_trajectory(X, 1, F, p, q0, 1.0, 1e-3, 1e-9, max_iter)
    with pytest.raises(ValueError, match="refused its arguments"):
        clib.pointwise_trajectory(X, 0, F, p, q0, 1.0, 1e-3, 1e-9, 50)
    # n = 0 with NULL arrays is fine: nothing to do.
    rc = clib.library().headscan_pointwise_trajectory(0, None, 1, None, clib.ptr(p),
                                                      clib.ptr(q0), 1.0, 1e-3, 1e-9, 10, None,
                                                      None)
    assert rc == 0


def test_inverse_dynamics_in_the_header_equals_casadi(scenario):
    """headscan_inverse_dynamics (q, dq, ddq, F, p, I in the order of INERTIA_NAMES)."""
    rng = np.random.default_rng(12)
    lib = clib.library()
    p0, inertia = scenario.robot.params(), scenario.robot.inertia_params()
    assert inertia.size == clib.NINERTIA
    ref = function("inverse_dynamics")
    for _ in range(300):
        q, dq, ddq = rng.uniform(-2, 2, 5), rng.uniform(-1, 1, 5), rng.uniform(-3, 3, 5)
        F = rng.uniform(-30, 30, 3)
        p = p0 * rng.uniform(0.8, 1.2, p0.size)
        inert = inertia * rng.uniform(0.5, 1.5, inertia.size)
        tau = np.zeros(5)
        args = [clib.ptr(np.ascontiguousarray(a)) for a in (q, dq, ddq, F, p, inert)]
        assert lib.headscan_inverse_dynamics(*args, clib.ptr(tau)) == 0
        want = np.array(ref(q, dq, ddq, F, p, inert)).ravel()
        np.testing.assert_allclose(tau, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
    # At rest it is the statics on joints 3-5; a NaN velocity gives status 1.
    zero, tau, tau_s = np.zeros(5), np.zeros(5), np.zeros(3)
    args = [clib.ptr(a) for a in (q, zero, zero, F, p0, inertia)]
    assert lib.headscan_inverse_dynamics(*args, clib.ptr(tau)) == 0
    assert lib.headscan_static_torques(clib.ptr(q), clib.ptr(F), clib.ptr(p0),
                                       clib.ptr(tau_s)) == 0
    np.testing.assert_allclose(tau[2:], tau_s, rtol=1e-12, atol=1e-12)
    dq = np.array([0.0, np.nan, 0.0, 0.0, 0.0])
    args = [clib.ptr(a) for a in (q, dq, zero, F, p0, inertia)]
    assert lib.headscan_inverse_dynamics(*args, clib.ptr(tau)) == 1
    assert lib.headscan_inverse_dynamics(*args[:5], None, clib.ptr(tau)) == clib.BAD_ARGUMENT


def reference_interval(X, d2, branch, scenario, limits, c4_max, grid):
    """Brute force over a d2 grid: (ok, the run of valid grid points around d2 as (below, first,
    last, above) with None past the stroke)."""
    pts = np.union1d(grid, [d2])
    _, ok = valid_pose(X[:, None], pts, branch, scenario.robot.params(), limits, c4_max)
    k = int(np.searchsorted(pts, d2))
    if not ok[k]:
        return False, None
    a = k
    while a > 0 and ok[a - 1]:
        a -= 1
    b = k
    while b + 1 < pts.size and ok[b + 1]:
        b += 1
    below = pts[a - 1] if a > 0 else None
    above = pts[b + 1] if b + 1 < pts.size else None
    return True, (below, pts[a], pts[b], above)


@pytest.mark.slow
@pytest.mark.parametrize("branch", [(1, 1), (1, 2), (2, 1)])
@pytest.mark.parametrize("c4_max", [1.0, 0.98])
def test_valid_intervals_equal_a_brute_force_grid(scenario, branch, c4_max):
    rng = np.random.default_rng(sum(branch) * 10 + int(c4_max * 100))
    traj = plan(scenario)
    k = rng.choice(traj.samples, 40, replace=False)
    X = traj.X[:, k].T.copy()
    stroke = (-1.5, 1.5)  # wider than the scenario's, so that branch i = 2 has valid poses too
    limits = replace(scenario.limits, d2=stroke)
    d2 = rng.uniform(*stroke, k.size)
    d2[:2] = stroke  # right on the stroke's ends
    d2[5] = stroke[1] + 0.1  # outside
    b = bound_vector(scenario, reach_margin=1.0 - c4_max)
    F = traj.F[:, k].T.copy()
    tol = 1e-9
    lo, hi, ok = clib.valid_intervals(X, F, d2, branch, scenario.robot.params(), b, stroke,
                                      step=0.01, tol=tol)
    grid = np.linspace(*stroke, 3001)
    n_ok = 0
    for s in range(k.size):
        ref_ok, run_ = reference_interval(X[s], d2[s], branch, scenario, limits, c4_max, grid)
        assert ok[s] == ref_ok, s
        if not ok[s]:
            assert np.isnan(lo[s]) and np.isnan(hi[s])
            continue
        n_ok += 1
        below, first, last, above = run_
        # lo lies between the last invalid and the first valid grid point (and so for hi).
        assert (below is None and lo[s] == stroke[0]) or below < lo[s] <= first
        assert (above is None and hi[s] == stroke[1]) or last <= hi[s] < above
        # ... and is the edge to tol: valid there, invalid just beyond.
        edges = np.array([lo[s], hi[s]])
        p = scenario.robot.params()
        assert valid_pose(X[s][:, None], edges, branch, p, limits, c4_max)[1].all()
        beyond = np.array([lo[s] - 2 * tol, hi[s] + 2 * tol])
        inside = np.array([lo[s] > stroke[0], hi[s] < stroke[1]])
        bad = ~valid_pose(X[s][:, None], beyond, branch, p, limits, c4_max)[1]
        assert bad[inside].all()
    assert n_ok >= 10


def interval_case(scenario, n=12, seed=21):
    rng = np.random.default_rng(seed)
    traj = plan(scenario)
    k = rng.choice(traj.samples, n, replace=False)
    X, F = traj.X[:, k].T.copy(), traj.F[:, k].T.copy()
    d2 = np.hypot(X[:, 0], X[:, 1])  # the intuitive d2: valid on branch [1, 1]
    return X, F, d2, bound_vector(scenario, reach_margin=0.0)


def test_valid_intervals_take_c4_max_above_1_as_1(scenario):
    """The IGM has no pose beyond |c4| = 1: a larger c4_max widens nothing."""
    X, F, d2, b = interval_case(scenario)
    p, stroke = scenario.robot.params(), (-1.5, 1.5)
    want = clib.valid_intervals(X, F, d2, (1, 1), p, b, stroke)
    assert want[2].sum() >= 6
    for c4_max in (1.0 + 1e-9, 1.5, 1e300, np.inf):
        got = clib.valid_intervals(X, F, d2, (1, 1), p, np.r_[c4_max, b[1:]], stroke)
        for a, w in zip(got, want, strict=True):
            np.testing.assert_array_equal(a, w)
    # ... and every edge is reachable.
    lo, hi, ok = want
    for edge in (lo[ok], hi[ok]):
        c4 = np.array([np.array(function("igm")(x, e, 1, 1, p)).ravel()[5]
                       for x, e in zip(X[ok], edge, strict=True)])
        assert (np.abs(c4) <= 1 + 1e-12).all()


def test_valid_intervals_leave_an_invalid_dwell_samples_interval_untouched(scenario):
    """A sample that repeats an invalid one (a dwell) is invalid too, and its lo and hi keep
    the caller's values, as for any invalid sample: the copy of the sample before is made only
    where that one held."""
    X, F, d2, b = interval_case(scenario, n=3)
    X, F = np.repeat(X[:1], 3, axis=0), np.repeat(F[:1], 3, axis=0)
    d2 = np.array([5.0, 5.0, d2[0]])   # outside the stroke twice, then the valid d2
    lo, hi = np.array([101.0, 102.0, 103.0]), np.array([201.0, 202.0, 203.0])
    ok = np.full(3, -7, dtype=np.intc)
    rc = clib.library().headscan_valid_intervals(
        3, clib.ptr(np.ascontiguousarray(X)), clib.ptr(np.ascontiguousarray(F)), clib.ptr(d2),
        1, 1, clib.ptr(scenario.robot.params()), clib.ptr(np.ascontiguousarray(b, float)), 0.0,
        1.5, 0.01, 1e-9, clib.ptr(lo), clib.ptr(hi), ok.ctypes.data_as(clib._I))
    assert rc == 2 and ok.tolist() == [0, 0, 1]
    assert lo[:2].tolist() == [101.0, 102.0] and hi[:2].tolist() == [201.0, 202.0]
    assert lo[2] <= d2[2] <= hi[2]


@pytest.mark.parametrize("K, tol", [(0.0, 1e-170), (0.0, 5e-324), (1e160, np.inf)])
def test_pointwise_trajectory_compares_the_step_with_tol_at_the_extremes(scenario, K, tol):
    """|dq| < tol where tol^2 underflows (a zero step: converged) or |dq|^2 overflows (tol =
    +inf: one step per sample), in C and in the CasADi loop alike."""
    from ocp.base.progress import Progress
    from ocp.methods.pointwise import _run_casadi

    rng = np.random.default_rng(3)
    p = scenario.robot.params()
    n = 4 if K == 0.0 else 1   # from K = 1e160's first iterate (about 1e158) no step is finite
    X, F, q0 = synthetic_trajectory(rng, p, 1, n)
    rc, _, its = clib.pointwise_trajectory(X, 1, F, p, q0, K, 0.0, tol, 50)
    assert rc == 0 and its.tolist() == [1] * n
    failed, _, its_py, k = _run_casadi(X, F, p, q0, K, 0.0, tol, 50, Progress("x", n, quiet=True))
    assert (failed, k) == (0, None) and its_py.tolist() == [1] * n


def test_valid_intervals_with_a_tiny_step_return(scenario):
    """A step below stroke / HEADSCAN_MAX_MARCH is lengthened: tiny steps return at once."""
    import time

    X, F, d2, b = interval_case(scenario, n=3)
    p, stroke = scenario.robot.params(), (-1.5, 1.5)
    want = clib.valid_intervals(X, F, d2, (1, 1), p, b, stroke, step=1e-4)
    assert want[2].all()
    for step in (1e-12, 1e-300, 5e-324):
        start = time.perf_counter()
        got = clib.valid_intervals(X, F, d2, (1, 1), p, b, stroke, step=step)
        assert time.perf_counter() - start < 5.0
        np.testing.assert_array_equal(got[2], want[2])
        for a, w in zip(got[:2], want[:2], strict=True):  # the same edges, to tol = 1e-9
            np.testing.assert_allclose(a, w, rtol=0, atol=2e-9)


@pytest.mark.parametrize("change", [
    {"stroke": (np.nan, 1.5)}, {"stroke": (0.0, np.inf)}, {"stroke": (1.5, 0.0)},
    {"step": 0.0}, {"step": np.inf}, {"step": np.nan}, {"tol": -1.0}, {"tol": np.inf},
    {"branch": (0, 1)}, {"branch": (1, 3)}, {"b": (0, np.nan)}, {"b": (0, -0.1)},
    {"b": (1, -np.inf)}, {"b": (2, np.nan)}, {"b": (4, -10.0)}, {"b": (9, -1.0)},
    {"p": (3, np.inf)},
])
def test_valid_intervals_refuse_bad_arguments(scenario, change):
    X, F, d2, b = interval_case(scenario, n=2)
    args = {"branch": (1, 1), "p": scenario.robot.params().copy(), "b": b.copy(),
            "stroke": (0.0, 1.5), "step": 0.01, "tol": 1e-9}
    for key, value in change.items():
        if key in ("b", "p"):
            args[key][value[0]] = value[1]
        else:
            args[key] = value
    with pytest.raises(ValueError, match="refused its arguments"):
        clib.valid_intervals(X, F, d2, args["branch"], args["p"], args["b"], args["stroke"],
                             step=args["step"], tol=args["tol"])


# --- headscan codegen: errors --------------------------------------------------------------


def test_codegen_onto_a_file_exits_2_with_one_line(tmp_path, root, capsys):
    target = tmp_path / "taken"
    target.write_text("keep me")
    assert codegen(str(root / "environment.toml"), "--out", str(target)) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert len(captured.err.strip().splitlines()) == 1
    assert "not a directory" in captured.err and str(target) in captured.err
    assert target.read_text() == "keep me"
    assert [p.name for p in tmp_path.iterdir()] == ["taken"]


def test_codegen_failure_leaves_nothing_half_written(tmp_path, root, capsys, monkeypatch):
    real_copy, calls = shutil.copyfile, []

    def failing_copy(src, dst, *a, **kw):
        calls.append(src)
        if len(calls) == 3:
            raise OSError(28, "No space left on device", str(dst))
        return real_copy(src, dst, *a, **kw)

    monkeypatch.setattr(export.shutil, "copyfile", failing_copy)
    fresh = tmp_path / "fresh"
    assert codegen(str(root / "environment.toml"), "--out", str(fresh)) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"--out {fresh}" in err[0] and "No space left" in err[0], err
    assert list(tmp_path.iterdir()) == []  # neither the directory nor a temporary one

    existing = tmp_path / "existing"   # a folder codegen wrote before, one file changed since
    monkeypatch.setattr(export.shutil, "copyfile", real_copy)
    assert codegen(str(root / "environment.toml"), "--out", str(existing)) == 0
    (existing / "headscan.c").write_text("old")
    monkeypatch.setattr(export.shutil, "copyfile", failing_copy)
    calls.clear()
    assert codegen(str(root / "environment.toml"), "--out", str(existing)) == 1
    assert [p.name for p in tmp_path.iterdir()] == ["existing"]
    assert {p.name for p in existing.iterdir()} == LIBRARY
    assert (existing / "headscan.c").read_text() == "old"

    monkeypatch.setattr(export.shutil, "copyfile", real_copy)
    assert codegen(str(root / "environment.toml"), "--out", str(existing)) == 0
    assert {p.name for p in existing.iterdir()} == LIBRARY
    assert (existing / "headscan.c").read_text() != "old"
    assert [p.name for p in tmp_path.iterdir()] == ["existing"]


@pytest.mark.parametrize("name", ["Makefile", "README.md", "headscan.c"])
def test_codegen_keeps_a_users_files_of_the_librarys_names(tmp_path, root, capsys, name):
    """A folder codegen did not write, holding a file of one of the library's names (a
    project's own Makefile): refused in one line, the folder as it was."""
    project = tmp_path / "project"
    project.mkdir()
    (project / name).write_text("mine")
    (project / "main.c").write_text("int main(void) { return 0; }")
    assert codegen(str(root / "environment.toml"), "--out", str(project)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and name in err[0] and "not written by headscan codegen" in err[0]
    assert sorted(p.name for p in project.iterdir()) == sorted([name, "main.c"])
    assert (project / name).read_text() == "mine"
    assert [p.name for p in tmp_path.iterdir()] == ["project"]


def test_codegen_with_a_bad_scenario_exits_2(tmp_path, capsys):
    assert codegen(str(tmp_path / "missing.toml"), "--out", str(tmp_path / "lib")) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


# --- the benchmark driver (timings are not tested, only that it builds and reports) ---------


@pytest.mark.slow
def test_benchmark_driver_builds_and_reports_every_function(scenario):
    from ocp.studies import cbench

    poses = cbench.sample_poses(scenario, 16)
    st = scenario.pointwise
    out = cbench.c_timings(poses, st.K, st.k0, repeats=3, min_run_ms=0.2)
    names = [f"headscan_{n}" for n in cbench.FUNCTIONS]
    assert set(out) == {*names, "all_four"}
    for v in out.values():
        assert v["ns_per_call"] > 0 and len(v["ns_per_call_runs"]) == 3
        assert v["ns_per_call"] == sorted(v["ns_per_call_runs"])[1]


@pytest.mark.parametrize("where", ["a file", "under a file", "/dev/null"])
def test_a_cache_that_cannot_be_a_folder_is_one_line(tmp_path, monkeypatch, where):
    """$HEADSCAN_CACHE naming a file (or a path under one): one line, exit 2, nothing made."""
    afile = tmp_path / "afile"
    afile.write_text("mine")
    root = {"a file": afile, "under a file": afile / "sub", "/dev/null": Path("/dev/null")}[where]
    monkeypatch.setenv(clib.CACHE_ENV, str(root))
    with pytest.raises(UserError) as err:
        clib.compile_cached(clib.SOURCES, clib.HEADERS, ("-O0", "-shared"), "libprobe.so")
    assert err.value.code == 2 and "\n" not in str(err.value)
    assert f"${clib.CACHE_ENV} {root}: cannot hold the compiled libraries" in str(err.value)
    assert afile.read_text() == "mine" and sorted(p.name for p in tmp_path.iterdir()) == ["afile"]
