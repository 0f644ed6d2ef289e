"""The C API keeps its promises (headscan.h, "The contract"): every public function, driven with
finite and non-finite arguments (NaN, inf, huge, tiny, bad branch numbers, NULL, n = 0 and n < 0,
c4_max above 1, tiny steps) from a C driver built with AddressSanitizer and UBSan, returns, reports
nothing to the sanitizers, and answers each call with a non-zero status or finite outputs.

tests/model/c/contract_driver.c restates the header's contract and checks every call itself
(ranges refused exactly, outputs untouched on failure, valid intervals reachable by the IGM); it
runs seeded random calls in C, and replays calls that hypothesis draws here, whose results this
file checks once more. The mutation tests show the harness is not vacuous: with a defect of the
past put back into headscan.c (a step that returns 0 with NaN, a trajectory that runs branch 0,
c4_max > 1 taken as is, the IGM's undefined theta3, an unbounded march) it fails.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ocp.methods.problem import bound_vector
from ocp.model import clib
from ocp.model.functions import function
from symbolic.generated import BOUND_NAMES, PARAM_NAMES

pytestmark = pytest.mark.slow

DRIVER = Path(__file__).parent / "c" / "contract_driver.c"
STRICT = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic")
SANITIZE = ("-O1", "-g", "-fsanitize=address,undefined", "-fno-omit-frame-pointer")
SANITIZER_ENV = {"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=1:halt_on_error=1",
                 "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1"}
MARKERS = ("AddressSanitizer", "LeakSanitizer", "runtime error", "UndefinedBehavior")
INT_MIN, INT_MAX = -(2**31), 2**31 - 1
TIMEOUT_S = 120
NP, NB = len(PARAM_NAMES), len(BOUND_NAMES)

#: Per function: takes n, ints, scalars, input array sizes (fixed, per sample), outputs
#: (fixed, per sample, int) -- the layout of SPECS in contract_driver.c.
SPECS = {
    "headscan_dgm": (False, 0, 0, [(5, 0), (NP, 0)], [(4, 0, False)]),
    "headscan_jacobian": (False, 0, 0, [(5, 0), (NP, 0)], [(20, 0, False)]),
    "headscan_igm": (False, 2, 1, [(4, 0), (NP, 0)], [(5, 0, False)]),
    "headscan_static_torques": (False, 0, 0, [(5, 0), (3, 0), (NP, 0)], [(3, 0, False)]),
    "headscan_criterion_gradient": (False, 0, 0, [(5, 0), (3, 0), (NP, 0)], [(5, 0, False)]),
    "headscan_inverse_dynamics": (
        False, 0, 0, [(5, 0), (5, 0), (5, 0), (3, 0), (NP, 0), (18, 0)], [(5, 0, False)]),
    "headscan_pointwise_step": (
        False, 0, 2, [(5, 0), (4, 0), (3, 0), (NP, 0)], [(5, 0, False)]),
    "headscan_pointwise_trajectory": (
        True, 2, 3, [(0, 4), (0, 3), (NP, 0), (5, 0)], [(0, 5, False), (0, 1, True)]),
    "headscan_valid_interval": (
        False, 2, 5, [(4, 0), (3, 0), (NP, 0), (NB, 0)], [(1, 0, False), (1, 0, False)]),
    "headscan_valid_intervals": (
        True, 2, 4, [(0, 4), (0, 3), (0, 1), (NP, 0), (NB, 0)],
        [(0, 1, False), (0, 1, False), (0, 1, True)]),
}


@pytest.fixture(scope="module")
def driver(tmp_path_factory) -> Path:
    """The contract driver and the library, with ASan and UBSan (cached by content)."""
    probe = tmp_path_factory.mktemp("probe") / "probe.c"
    probe.write_text("int main(void) { return 0; }\n")
    result = subprocess.run([clib.compiler(), *SANITIZE, str(probe), "-o", str(probe.parent / "p")],
                            capture_output=True, text=True)
    if result.returncode != 0:
        pytest.skip(f"{clib.compiler()} cannot link the sanitizer runtime: "
                    f"{result.stderr.strip().splitlines()[-1:]}")
    return clib.compile_cached(((DRIVER.parent, DRIVER.name), *clib.SOURCES), clib.HEADERS,
                               (*STRICT, *SANITIZE), "contract_driver", "the contract driver")


@pytest.fixture(scope="module")
def params(scenario) -> np.ndarray:
    return scenario.robot.params()


@pytest.fixture(scope="module")
def bounds0(scenario) -> np.ndarray:
    """The scenario's bound vector: the random calls vary its first 12 entries."""
    return bound_vector(scenario, reach_margin=0.0)


@pytest.fixture(scope="module")
def inertia(scenario) -> np.ndarray:
    return scenario.robot.inertia_params()


def params_line(p: np.ndarray, b: np.ndarray) -> str:
    """The driver's first line: the parameters p and the bound vector b it starts from."""
    return " ".join(repr(float(v)) for v in (*p, *b)) + "\n"


def run_driver(exe: Path, args: list[str], stdin: str, timeout: float = TIMEOUT_S,
               sanitized: bool = True) -> subprocess.CompletedProcess:
    env = {**os.environ, **(SANITIZER_ENV if sanitized else {})}
    return subprocess.run([str(exe), *args], input=stdin, capture_output=True, text=True,
                          timeout=timeout, env=env)


def assert_no_report(result: subprocess.CompletedProcess) -> None:
    for marker in MARKERS:
        assert marker not in result.stderr, result.stderr[-4000:]


def assert_contract_kept(result: subprocess.CompletedProcess) -> None:
    assert_no_report(result)
    violations = [line for line in result.stdout.splitlines() if line.startswith("VIOLATION")]
    assert not violations, "\n".join(violations[:20])
    assert result.returncode == 0, f"exit {result.returncode}:\n{result.stderr[-2000:]}"


def summary(stdout: str) -> dict[str, dict[str, int]]:
    """'<function> calls N ok N failed N refused N' lines of the random mode."""
    out = {}
    for line in stdout.splitlines():
        w = line.split()
        if len(w) == 9 and w[1] == "calls":
            out[w[0]] = {w[k]: int(w[k + 1]) for k in (1, 3, 5, 7)}
    return out


# --- seeded random calls, in C ----------------------------------------------------------------


@pytest.mark.parametrize("seed", ["1", "2", "3"])
def test_random_calls_keep_the_contract_under_sanitizers(driver, params, bounds0, seed):
    result = run_driver(driver, ["random", "60000", seed], params_line(params, bounds0))
    assert_contract_kept(result)
    assert "violations 0" in result.stdout
    counts = summary(result.stdout)
    assert set(counts) == set(SPECS)  # every public function is driven
    for name, c in counts.items():
        # ... and each one is seen succeeding, failing and refusing its arguments.
        assert c["calls"] > 3000, (name, c)
        assert min(c["ok"], c["failed"], c["refused"]) > 50, (name, c)


# --- calls drawn by hypothesis, replayed in C and checked here too ----------------------------

SPECIALS = (math.nan, math.inf, -math.inf, 1e300, -1e300, sys.float_info.max,
            -sys.float_info.max, 1e-300, -1e-300, sys.float_info.min, 5e-324, 0.0, -0.0, 1e20)
BAD_INTS = (0, 3, -1, INT_MIN, INT_MAX)


@st.composite
def mostly(draw, good: st.SearchStrategy, bad: st.SearchStrategy):
    """A draw of ``good``, or of ``bad`` a quarter of the time (shrinking towards good)."""
    return draw(bad) if draw(st.booleans()) and draw(st.booleans()) else draw(good)


@st.composite
def corrupted(draw, values: list[float]) -> list[float]:
    """values, a quarter of the time with one to three entries replaced by special or arbitrary
    doubles."""
    out = list(values)
    if not out or not (draw(st.booleans()) and draw(st.booleans())):
        return out
    hits = draw(st.lists(st.tuples(st.integers(0, len(out) - 1),
                                   st.one_of(st.sampled_from(SPECIALS), st.floats())),
                         min_size=1, max_size=3))
    for k, v in hits:
        out[k] = v
    return out


@st.composite
def call(draw, p0: np.ndarray, inertia: np.ndarray, b0: np.ndarray
         ) -> tuple[str, int, int, list, list, list]:
    """(function, nullmask, n, ints, scalars, input arrays) of one call: typical values, and in
    a "wild" call some of them out of range, non-finite, huge or tiny."""
    name = draw(st.sampled_from(sorted(SPECS)))
    batch, nints, nscal, inputs, outputs = SPECS[name]
    wild = draw(st.booleans())

    def some(good: st.SearchStrategy, bad: st.SearchStrategy):
        return draw(mostly(good, bad)) if wild else draw(good)

    def spoilt(values: list[float]) -> list[float]:
        return draw(corrupted(values)) if wild else list(values)

    def branch() -> int:
        return some(st.sampled_from([1, 2]),
                    st.one_of(st.sampled_from(BAD_INTS), st.integers(INT_MIN, INT_MAX)))

    def scalar(lo: float, hi: float) -> float:
        return some(st.floats(lo, hi), st.one_of(st.sampled_from(SPECIALS), st.floats()))

    n = some(st.integers(0, 4), st.sampled_from([-1, INT_MIN])) if batch else 0
    m = max(n, 0)
    mask = some(st.just(0), st.integers(0, len(inputs) + len(outputs) - 1).map(lambda k: 1 << k))
    p = list(p0 * draw(st.floats(0.8, 1.2)))
    if draw(st.booleans()) and draw(st.booleans()):
        p[2] = p[1]  # L2 = L3
    p = spoilt(p)
    q = [draw(st.floats(-3, 3)) for _ in range(5)]
    q[1] = draw(st.floats(-0.2, 1.7))
    i = branch()
    pose_d2 = [q[1]]

    def task() -> list[float]:
        """The DGM's task at a random pose (physical alpha on branch i; its d2 in pose_d2), or a
        random point."""
        if not (draw(st.booleans()) and draw(st.booleans())) and all(map(math.isfinite, p)):
            qq = [v + draw(st.floats(-0.3, 0.3)) for v in q]
            X = [float(v) for v in np.array(function("dgm")(qq, p)).ravel()]
            if i == 2:
                X[3] = -X[3]
            pose_d2[0] = qq[1]
            return X
        return [draw(st.floats(-1.5, 1.5)), draw(st.floats(-1.5, 1.5)), draw(st.floats(0.5, 2.5)),
                draw(st.floats(-3.2, 3.2))]

    def force() -> list[float]:
        return spoilt([draw(st.floats(-40, 40)) for _ in range(3)])

    def bounds() -> list[float]:
        b = [draw(st.floats(0.8, 2.0)), -2 * math.pi, 2 * math.pi,
             -math.inf, math.inf, -math.inf, math.inf, -math.inf, math.inf,
             math.inf, math.inf, math.inf, *b0[12:]]  # the scenario's further bounds
        return spoilt(b)

    stroke = some(st.just([0.0, 1.5]), st.tuples(st.sampled_from(SPECIALS), st.floats(-2, 2),
                                                  st.floats(-2, 2)).map(lambda t: list(t[:2])))
    step = some(st.floats(1e-3, 0.05),
                st.sampled_from([1e-300, 5e-324, 1e-12, 0.0, -0.01, math.nan, math.inf]))
    tol = some(st.floats(1e-12, 1e-6), st.sampled_from([0.0, -1.0, math.nan, math.inf, 1e-300]))
    if name in ("headscan_dgm", "headscan_jacobian"):
        ints_, scal, arrays = [], [], [spoilt(q), p]
    elif name == "headscan_igm":
        X = task()
        d2 = draw(st.sampled_from([pose_d2[0]] * 3 + [scalar(-0.5, 2.0)]))
        if draw(st.booleans()) and draw(st.booleans()):
            # The wrist centre exactly on joint 3 (alpha = 0, y = 0) with L2 = L3.
            p[2] = p[1]
            X = [draw(st.floats(0.05, 1.5)), 0.0, p[0] + p[3], 0.0]
            d2 = X[0]
        ints_, scal, arrays = [i, branch()], [d2], [X, p]
    elif name in ("headscan_static_torques", "headscan_criterion_gradient"):
        ints_, scal, arrays = [], [], [spoilt(q), force(), p]
    elif name == "headscan_inverse_dynamics":
        dq = spoilt([draw(st.floats(-2, 2)) for _ in range(5)])
        ddq = spoilt([draw(st.floats(-5, 5)) for _ in range(5)])
        ints_, scal = [], []
        arrays = [spoilt(q), dq, ddq, force(), p, spoilt(list(inertia))]
    elif name == "headscan_pointwise_step":
        Xd = [float(v) + draw(st.floats(-0.01, 0.01))
              for v in np.array(function("dgm")(q, p0)).ravel()]
        ints_, scal = [], [scalar(0, 3), scalar(0, 0.01)]
        arrays = [spoilt(q), spoilt(Xd), force(), p]
    elif name == "headscan_pointwise_trajectory":
        # (no large valid max_iter: at tol below the resolution every step is run)
        max_iter = some(st.sampled_from([1, 3, 20]),
                        st.one_of(st.sampled_from(BAD_INTS[:4]), st.integers(INT_MIN, 0)))
        ints_, scal = [i, max_iter], [scalar(0, 1.5), scalar(0, 2e-3), tol]
        X = [v for _ in range(m) for v in task()]
        F = [v for _ in range(m) for v in force()]
        arrays = [spoilt(X), F, p, spoilt(q)]
    elif name == "headscan_valid_interval":
        X = task()
        ints_ = [i, branch()]
        scal = [draw(st.sampled_from([pose_d2[0]] * 3 + [scalar(-0.5, 2.0)])), *stroke, step, tol]
        arrays = [X, force(), p, bounds()]
    else:  # headscan_valid_intervals
        ints_ = [i, branch()]
        scal = [*stroke, step, tol]
        X, d2 = [], []
        for _ in range(m):
            X += task()
            d2.append(draw(st.sampled_from([pose_d2[0]] * 3 + [draw(st.floats(-0.2, 1.7))])))
        F = [v for _ in range(m) for v in force()]
        arrays = [spoilt(X), F, spoilt(d2), p, bounds()]
    assert len(ints_) == nints and len(scal) == nscal
    for (fixed, per_n), a in zip(inputs, arrays, strict=True):
        assert len(a) == fixed + per_n * m, name
    return name, mask, n, ints_, scal, arrays


def call_line(c: tuple) -> str:
    name, mask, n, ints_, scal, arrays = c
    words = [name, str(mask), str(n), *map(str, ints_), *(repr(float(v)) for v in scal),
             *(repr(float(v)) for a in arrays for v in a)]
    return " ".join(words)


def check_result(c: tuple, line: str) -> None:
    """The contract, as far as it can be seen from outside: the status is a documented one,
    status 0 (or ok) means finite outputs, a bad branch is refused."""
    name, _, n, ints_, _, _ = c
    w = line.split()
    assert w[0] == "RESULT" and w[1] == name, line
    status, violations = int(w[2]), int(w[3])
    values = [float(v) for v in w[4:]]
    assert violations == 0, line
    _, _, _, _, outputs = SPECS[name]
    m = max(n, 0)
    sizes = [fixed + per_n * m for fixed, per_n, _ in outputs]
    assert len(values) == sum(sizes), line
    outs, at = [], 0
    for size in sizes:
        outs.append(np.array(values[at:at + size]))
        at += size
    bad_code = clib.TRAJECTORY_BAD_ARGUMENT if name.endswith("trajectory") else clib.BAD_ARGUMENT
    if name in ("headscan_igm", "headscan_pointwise_trajectory", "headscan_valid_interval",
                "headscan_valid_intervals") and ints_[0] not in (1, 2):
        assert status == bad_code, f"branch {ints_[0]} not refused: {line}"
    if status == bad_code:
        return
    if name == "headscan_pointwise_trajectory":
        assert -n <= status <= n, line
        rows = n if status >= 0 else -status
        assert np.isfinite(outs[0][:5 * rows]).all(), line
    elif name == "headscan_valid_intervals":
        ok = outs[2].astype(int)
        assert status == int((ok == 0).sum()), line
        assert np.isfinite(outs[0][ok == 1]).all() and np.isfinite(outs[1][ok == 1]).all()
    else:
        assert status in (0, 1), line
        if status == 0:
            assert all(np.isfinite(o).all() for o in outs), line


@pytest.fixture(scope="module")
def replay(driver, params, bounds0):
    def run(calls: list[tuple]) -> list[str]:
        stdin = params_line(params, bounds0) + "".join(call_line(c) + "\n" for c in calls)
        result = run_driver(driver, ["replay"], stdin)
        assert_contract_kept(result)
        lines = [ln for ln in result.stdout.splitlines() if ln.startswith("RESULT")]
        assert len(lines) == len(calls)  # every call returned
        return lines
    return run


@st.composite
def call_lists(draw, p0, inertia, b0):
    return draw(st.lists(call(p0, inertia, b0), min_size=1, max_size=25))


def test_hypothesis_calls_keep_the_contract_under_sanitizers(replay, params, inertia, bounds0):
    seen = {name: {"zero": 0, "non-zero": 0} for name in SPECS}

    @settings(max_examples=100, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(call_lists(params, inertia, bounds0))
    def check(calls):
        for c, line in zip(calls, replay(calls), strict=True):
            check_result(c, line)
            seen[c[0]]["zero" if int(line.split()[2]) == 0 else "non-zero"] += 1

    check()
    # Not vacuous: every function was called, and calls were answered and refused or failed.
    assert all(sum(kinds.values()) > 0 for kinds in seen.values()), seen
    assert sum(k["zero"] for k in seen.values()) > 50, seen
    assert sum(k["non-zero"] for k in seen.values()) > 50, seen


def test_replay_reads_what_python_writes(replay, params):
    """The replay format is the driver's: a reachable IGM call comes back with its pose."""
    q = np.array([0.3, 0.6, -0.4, 1.1, 0.2])
    X = [float(v) for v in np.array(function("dgm")(q, params)).ravel()]
    c = ("headscan_igm", 0, 0, [1, 1 if np.sin(q[3]) > 0 else 2], [q[1]], [X, list(params)])
    (line,) = replay([c])
    status, values = int(line.split()[2]), [float(v) for v in line.split()[4:]]
    assert status == 0
    d = np.remainder(np.array(values) - q + np.pi, 2 * np.pi) - np.pi
    np.testing.assert_allclose(d, 0, atol=1e-9)


# --- the harness is not vacuous: defects of the past, put back, are caught -------------------

HANDWRITTEN = clib.HANDWRITTEN / "headscan.c"
MUTANTS = {
    "pointwise_step returns 0 with a NaN q_next": (
        "    if (!(isfinite(qn[0]) && isfinite(qn[1]) && isfinite(qn[2]) && isfinite(qn[3]) &&\n"
        "          isfinite(qn[4])))\n        return 1;\n", "",
        "VIOLATION headscan_pointwise_step: status 0 with q not finite"),
    "pointwise_trajectory runs branch 0 as branch 1": (
        "if (n < 0 || (i != 1 && i != 2) ||", "if (n < 0 ||",
        "VIOLATION headscan_pointwise_trajectory: argument out of range not refused"),
    "valid_interval takes c4_max > 1 as it is": (
        "    if (bounds[0] > 1.0) bounds[0] = 1.0;", "    (void)0;",
        "VIOLATION headscan_valid_interval: valid interval holds d2 that the IGM does not reach"),
    "igm returns 0 with theta3 undefined": (
        "    if (!all_finite(out, 5)) return 1;\n", "",
        "VIOLATION headscan_igm: status 0 with q not finite"),
}


def mutant_driver(tmp_path: Path, old: str, new: str) -> Path:
    src = HANDWRITTEN.read_text()
    assert src.count(old) == 1, f"the mutation no longer applies to headscan.c: {old!r}"
    (tmp_path / "headscan.c").write_text(src.replace(old, new))
    sources = ((DRIVER.parent, DRIVER.name), (tmp_path, "headscan.c"),
               (clib.GENERATED, "headscan_model.c"))
    return clib.compile_cached(sources, clib.HEADERS, ("-O1", "-std=c99"), "contract_mutant",
                               "a mutant of the library")


@pytest.mark.parametrize("mutant", sorted(MUTANTS))
def test_the_driver_catches_a_defect_of_the_past(tmp_path, params, bounds0, mutant):
    old, new, report = MUTANTS[mutant]
    exe = mutant_driver(tmp_path, old, new)
    result = run_driver(exe, ["regress"], params_line(params, bounds0), sanitized=False)
    assert result.returncode == 1 and report in result.stdout, result.stdout[-2000:]


def test_an_unbounded_march_is_caught_by_the_timeout(tmp_path, params, bounds0):
    """A march of `step` without the HEADSCAN_MAX_MARCH bound never returns at step = 1e-300."""
    src_old = ("    if (step < shortest) step = shortest;\n",
               "if (k > HEADSCAN_MAX_MARCH || dir * (next - limit) >= 0.0)")
    src = HANDWRITTEN.read_text()
    for old in src_old:
        assert src.count(old) == 1, old
    mutated = tmp_path / "m"
    mutated.mkdir()
    text = src.replace(src_old[0], "    (void)shortest;\n").replace(
        src_old[1], "if (dir * (next - limit) >= 0.0)")
    (mutated / "headscan.c").write_text(text)
    sources = ((DRIVER.parent, DRIVER.name), (mutated, "headscan.c"),
               (clib.GENERATED, "headscan_model.c"))
    exe = clib.compile_cached(sources, clib.HEADERS, ("-O1", "-std=c99"), "contract_mutant",
                              "a mutant of the library")
    with pytest.raises(subprocess.TimeoutExpired):
        run_driver(exe, ["regress"], params_line(params, bounds0), timeout=5, sanitized=False)
    # The library as it is answers the same cases at once.
    exe = clib.compile_cached(((DRIVER.parent, DRIVER.name), *clib.SOURCES), clib.HEADERS,
                              ("-O1", "-std=c99"), "contract_plain", "the contract driver")
    result = run_driver(exe, ["regress"], params_line(params, bounds0), timeout=5, sanitized=False)
    assert result.returncode == 0 and "violations 0" in result.stdout, result.stdout
