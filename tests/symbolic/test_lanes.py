"""The stage function on several samples at once (symbolic/lanes.py) against the scalar
function CasADi generated, bit for bit."""

from __future__ import annotations

import ctypes

import casadi as ca
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from ocp.model import clib
from symbolic import lanes

#: Inputs of the test function: x (2 per sample), y (1 per sample), q (2, shared).
STRIDES = (2, 1, 0)


def _test_function() -> ca.Function:
    """The statement forms CasADi writes here (loads, constants, + - * / with constant
    operands, negation, squares, comparisons, logic, selection, calls of one and two
    arguments; CasADi writes no plain copy for it), on inputs that may be NaN, infinite or
    signed zeros."""
    x, y, q = ca.SX.sym("x", 2), ca.SX.sym("y"), ca.SX.sym("q", 2)
    a = x[0] * q[0] - x[1] / (y + q[1])
    b = ca.sqrt(ca.fmax(a, 0.25)) + ca.fmin(x[0], y) - (-x[1]) ** 2 + 2.5 * y - 1.0 / a
    c = ca.if_else(x[0] <= y, a, b) + (x[1] < q[0]) + (y == q[1]) - ca.fabs(a) * 2.5
    d = ca.floor(b) + ca.sin(y) / (x[0] != x[1]) + ca.atan2(a, y)
    e = ca.logic_and(a < b, y <= q[0]) + ca.logic_or(x[0] == 0, ca.logic_not(y < 0)) - a
    # and products and quotients of the inputs as outputs, which carry a signed zero through
    f = ca.vertcat(e, -y, x[0], x[0] * q[0], 2.5 * y, x[1] / q[1])
    return ca.Function("lane_probe", [x, y, q], [ca.vertcat(c, d), a * b, f], ["x", "y", "q"],
                       ["cd", "ab", "e"])


@pytest.fixture(scope="module", params=["as generated", "reciprocals"])
def probe(request, tmp_path_factory):
    """The test function's scalar C and its samples function in one library: CasADi's C as
    it is, and rewritten by lanes.reciprocals (as the optimiser's stage function is)."""
    cg = ca.CodeGenerator("lane_probe.c", {"with_header": False})
    cg.add(_test_function())
    code = cg.dump()
    if request.param == "reciprocals":
        code = lanes.reciprocals(code)
    code += lanes.samples_function(code, "lane_probe", "lane_probe_samples", STRIDES)
    src = tmp_path_factory.mktemp("lanes") / "lane_probe.c"
    src.write_text(code)
    path = clib.compile_cached(((src.parent, src.name),), (), ("-O2", "-fPIC", "-shared",
                               "-fno-math-errno", "-ffp-contract=off"),
                               f"liblane_probe_{request.param[:3]}.so", "the lanes' probe")
    return ctypes.CDLL(str(path))


def _call(lib, n: int, x: np.ndarray, y: np.ndarray, q: np.ndarray):
    """The outputs of lane_probe_samples at n samples, and of lane_probe one sample at a time."""
    D = ctypes.POINTER(ctypes.c_double)
    sizes = (2, 1, 6)
    many = [np.empty(k * n) for k in sizes]
    one = [np.empty(k * n) for k in sizes]
    arg = (D * 3)(clib.ptr(x), clib.ptr(y), clib.ptr(q))
    lib.lane_probe_samples(ctypes.c_int(n), arg, (D * 3)(*(clib.ptr(o) for o in many)))
    for k in range(n):
        a1 = (D * 3)(clib.ptr(x[2 * k:]), clib.ptr(y[k:]), clib.ptr(q))
        r1 = (D * 3)(*(clib.ptr(o[size * k:]) for o, size in zip(one, sizes, strict=True)))
        assert lib.lane_probe(a1, r1, None, None, 0) == 0
    return many, one


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal bit for bit, signed zeros told apart; a NaN matches any NaN (which one's sign and
    payload a result carries where two NaNs meet is the compiler's choice, symbolic/lanes.py)."""
    nan = np.isnan(a) & np.isnan(b)
    return bool(np.array_equal(a.view(np.uint64)[~nan], b.view(np.uint64)[~nan])
                and np.array_equal(np.isnan(a), np.isnan(b)))


special = st.sampled_from([0.0, -0.0, 1.0, -1.0, 0.25, np.inf, -np.inf, np.nan, 1e-300, 1e300])
number = st.one_of(special, st.floats(-10, 10))


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 11), st.data())
def test_samples_are_the_scalar_function_bit_for_bit(probe, n, data):
    """Any sample count (the lanes of four, of two and a last odd sample) and any inputs, NaN,
    infinities and signed zeros included: each value the scalar function's, bit for bit."""
    x = np.array(data.draw(st.lists(number, min_size=2 * n, max_size=2 * n)))
    y = np.array(data.draw(st.lists(number, min_size=n, max_size=n)))
    q = np.array(data.draw(st.lists(number, min_size=2, max_size=2)))
    many, one = _call(probe, n, x, y, q)
    for a, b in zip(many, one, strict=True):
        assert same_bits(a, b)


moderate = st.floats(-10, 10)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 5), st.data())
def test_the_probe_is_casadis_function(probe, n, data):
    """Either library's probe against CasADi's own evaluation of the function (its virtual
    machine divides): within 1e-12 relative (1e-9 absolute) where the divisors are away from
    0, so that a reciprocal used for a wrong divisor would show."""
    x = np.array(data.draw(st.lists(moderate, min_size=2 * n, max_size=2 * n)))
    y = np.array(data.draw(st.lists(moderate, min_size=n, max_size=n)))
    q = np.array(data.draw(st.lists(moderate, min_size=2, max_size=2)))
    f = _test_function()
    for k in range(n):
        assume(abs(y[k] + q[1]) > 1e-3 and abs(q[1]) > 1e-3)
        assume(abs(x[2 * k] * q[0] - x[2 * k + 1] / (y[k] + q[1])) > 1e-3)   # a
    many, _ = _call(probe, n, x, y, q)
    for k in range(n):
        want = [np.array(o.full()).ravel() for o in f(x[2 * k:2 * k + 2], y[k], q)]
        for got, w in zip(many, want, strict=True):
            np.testing.assert_allclose(got[w.size * k:w.size * (k + 1)], w, rtol=1e-12,
                                       atol=1e-9)


def _probe_c(statements: str) -> str:
    return ("/* p:(x[2])->(y[3]) */\nstatic int casadi_f0(const casadi_real** arg, "
            "casadi_real** res, casadi_int* iw, casadi_real* w, int mem) {\n"
            "  casadi_real a0, a1, a2, a3, a4;\n" + statements + "  return 0;\n}\n")


def test_a_reciprocal_serves_one_value():
    """One 1 / b per value of b: shared by divisions of b, of the same value loaded again into
    another register, and by 1 / b itself; a new one once b's register holds another value."""
    code = _probe_c("  a0=arg[0]? arg[0][0] : 0;\n  a1=arg[0]? arg[0][1] : 0;\n"
                    "  a2=(a0/a1);\n  a3=arg[0]? arg[0][1] : 0;\n  a4=(a2/a3);\n"
                    "  a3=(1./a1);\n  if (res[0]!=0) res[0][0]=a4;\n"
                    "  a1=(a1+a0);\n  a4=(a0/a1);\n  if (res[0]!=0) res[0][1]=a4;\n"
                    "  if (res[0]!=0) res[0][2]=a3;\n")
    out = lanes.reciprocals(code)
    body = lanes.function_body(out, "p")[0]
    assert body[0] == "casadi_real a0, a1, a2, a3, a4;"
    assert body[1] == "casadi_real a05, a06;"
    assert [s for s in body if "/" in s] == ["a05=(1./a1);", "a06=(1./a1);"]
    assert body[body.index("a06=(1./a1);") - 1] == "a1=(a1+a0);"
    assert "a2=(a0*a05);" in body and "a4=(a2*a05);" in body and "a3=a05;" in body
    assert "a4=(a0*a06);" in body
    # and the rewritten statements have lane forms
    lanes.samples_function(out, "p", "p_samples", (2,))


def test_a_statement_of_other_operands_is_another_value():
    """The same statement text after one of its operands changed is another value: a divisor
    recomputed so gets its own reciprocal; and a division by a register nothing assigned is
    refused."""
    code = _probe_c("  a0=arg[0]? arg[0][0] : 0;\n  a1=arg[0]? arg[0][1] : 0;\n"
                    "  a2=(a0*a1);\n  a3=(a0/a2);\n  if (res[0]!=0) res[0][0]=a3;\n"
                    "  a0=(a0+a1);\n  a2=(a0*a1);\n  a3=(a1/a2);\n"
                    "  if (res[0]!=0) res[0][1]=a3;\n  if (res[0]!=0) res[0][2]=a2;\n")
    body = lanes.function_body(lanes.reciprocals(code), "p")[0]
    assert [s for s in body if "/" in s] == ["a05=(1./a2);", "a06=(1./a2);"]
    with pytest.raises(lanes.LaneError, match="a division by a4 before"):
        lanes.reciprocals(_probe_c("  a0=arg[0]? arg[0][0] : 0;\n  a1=(a0/a4);\n"
                                   "  if (res[0]!=0) res[0][0]=a1;\n"))


def test_a_statement_without_a_lane_form_is_refused():
    """An unknown call or form is a LaneError naming it, never a guess."""
    code = ("/* probe:(x)->(y) */\nstatic int casadi_f0(const casadi_real** arg, "
            "casadi_real** res, casadi_int* iw, casadi_real* w, int mem) {\n"
            "  casadi_real a0, a1;\n  a0=arg[0]? arg[0][0] : 0;\n  a1=erf(a0);\n"
            "  if (res[0]!=0) res[0][0]=a1;\n  return 0;\n}\n")
    with pytest.raises(lanes.LaneError, match="erf"):
        lanes.samples_function(code, "probe", "probe_samples", (1,))
    with pytest.raises(lanes.LaneError, match="not in the generated source"):
        lanes.samples_function(code, "other", "other_samples", (1,))
    outside = code.replace("a1=erf(a0);", "a1=arg[0]? arg[0][1] : 0;")
    with pytest.raises(lanes.LaneError, match="a load outside the inputs"):
        lanes.samples_function(outside, "probe", "probe_samples", (1,))
    with pytest.raises(lanes.LaneError, match="strides"):
        lanes.samples_function(outside, "probe", "probe_samples", (2,))


@settings(max_examples=10, deadline=None)
@given(st.integers(1, 13), st.sampled_from([(1, 1), (1, 2), (2, 1), (2, 2)]),
       st.integers(0, 2**31))
def test_the_stage_on_samples_is_the_generated_stage(short_scenario, n, branch, seed):
    """headscan_ocp_at_samples against the generated headscan_ocp_at through CasADi, at
    reachable and unreachable d2 and NaN: c, dc and ddc bit for bit."""
    from ocp.methods.optimal.spline import SplineEvaluator
    from ocp.methods.problem import statement
    from ocp.task.planner import plan

    rng = np.random.default_rng(seed)
    traj = plan(short_scenario)
    ev = SplineEvaluator(statement(traj, short_scenario, branch), 10)
    k = np.sort(rng.choice(ev.n, n, replace=False))
    d2 = rng.uniform(-1.0, 3.0, n)
    d2[rng.random(n) < 0.2] = np.nan
    got = clib.stage_samples(d2, ev.X[k], ev.F[k], ev.p, ev.si, ev.sj, ev.pre[k])
    at = ca.external("headscan_ocp_at", str(clib.ocp_stage_library())).map(n)
    want = at(d2[None, :], ev.X[k].T, ev.F[k].T, ev.p, ev.si, ev.sj, ev.pre[k].T)
    for a, b in zip(got, want, strict=True):
        assert same_bits(a, np.array(b.full()).ravel())
