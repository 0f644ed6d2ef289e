"""Broken scenario files, generated: every one is answered by exit 0 with sane output, or by exit 2
(or 1 for a solve that fails) with exactly one line on stderr, never a traceback, a hang or, on
exit 2, a file written.

Each example is environment.toml with one to three mutations: a key or a whole table deleted, a
number (or a list entry) replaced by a wrong type, a non-finite, huge, tiny or negative value or
scaled by a power of ten, bytes that are not UTF-8 inserted, or the file cut at a random byte.
"""

from __future__ import annotations

import contextlib
import io
import json
import re
import tempfile
import time
import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from ocp import cli

ROOT = Path(__file__).resolve().parents[2]
TEXT = (ROOT / "environment.toml").read_text()
LINES = TEXT.splitlines(keepends=True)
KEY_LINES = [i for i, line in enumerate(LINES) if re.match(r"\w+\s*=", line)]
TABLE_LINES = [i for i, line in enumerate(LINES) if line.startswith("[")]
NUMBER = re.compile(r"(?<![\w.])-?\d+(\.\d*)?(e-?\d+)?(?![\w.])")
SPECIAL = ("inf", "-inf", "nan", "1e300", "-1e300", "1e-300", "1e-12", "0", "0.0", "-1", "-0.5",
           "2147483648", "9223372036854775808", "1" + "0" * 40, '"text"', "true", "[]",
           "[1.0, 2.0]", "[[1, 2], [3, 4]]", "{ a = 1 }", "1979-05-27", '"auto"', "[1, 1]")
BAD_BYTES = (b"\xff", b"\xc3", b"\xed\xa0\x80", b"\x80abc", b"\xf0\x28\x8c\x28", b"\x00")
LIMIT_S = 5.0  # a few seconds per example, also the hypothesis deadline


def toml_float(x: float) -> str:
    """x as a TOML float literal (Python's repr, with TOML's spelling of the non-finite)."""
    return {"inf": "inf", "-inf": "-inf", "nan": "nan"}.get(repr(x), repr(x))


def value_text(draw, old: str) -> str:
    """A replacement for the number ``old``: nudged (often still valid), special, scaled by a
    power of ten, negated, or any float or integer."""
    kind = draw(st.sampled_from(("nudge", "nudge", "nudge", "special", "scale", "negate",
                                 "float", "int")))
    if kind == "nudge":
        return toml_float(float(old) * draw(st.floats(0.5, 2.0)))
    if kind == "special":
        return draw(st.sampled_from(SPECIAL))
    if kind == "scale":
        return toml_float(float(old) * 10.0 ** draw(st.integers(-15, 15)))
    if kind == "negate":
        return old[1:] if old.startswith("-") else "-" + old
    if kind == "float":
        return toml_float(draw(st.floats(allow_nan=True, allow_infinity=True)))
    return str(draw(st.integers(-(2**70), 2**70)))


@st.composite
def broken_files(draw) -> bytes:
    """environment.toml with one to three mutations, as bytes."""
    lines = list(LINES)
    cut: tuple[str, int, bytes] | None = None
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(("delete_key", "delete_table", "number", "number", "number",
                                     "bytes", "truncate")))
        if kind == "delete_key":
            lines[draw(st.sampled_from(KEY_LINES))] = ""
        elif kind == "delete_table":
            k = draw(st.integers(0, len(TABLE_LINES) - 1))
            end = TABLE_LINES[k + 1] if k + 1 < len(TABLE_LINES) else len(lines)
            lines[TABLE_LINES[k]:end] = [""] * (end - TABLE_LINES[k])
        elif kind == "number":
            i = draw(st.sampled_from(KEY_LINES))
            value, sep, comment = lines[i].partition("#")
            found = list(NUMBER.finditer(value))
            if not found:
                continue
            m = draw(st.sampled_from(found))
            new = value_text(draw, m.group())
            lines[i] = value[:m.start()] + new + value[m.end():] + sep + comment
        else:
            cut = (kind, draw(st.integers(0, len(TEXT) - 1)), draw(st.sampled_from(BAD_BYTES)))
    data = "".join(lines).encode()
    if cut is not None:
        kind, pos, bad = cut
        pos = min(pos, len(data))
        data = data[:pos] if kind == "truncate" else data[:pos] + bad + data[pos:]
    return data


def run(argv: list[str]) -> tuple[int, str, str, list[str], float]:
    """ocp.cli.main(argv): exit status, stdout, stderr, warnings raised, wall time [s]. Any
    exception other than SystemExit escapes and fails the test."""
    out, err = io.StringIO(), io.StringIO()
    start = time.perf_counter()
    with (contextlib.redirect_stdout(out), contextlib.redirect_stderr(err),
          warnings.catch_warnings(record=True) as caught):
        warnings.simplefilter("always")
        try:
            code = cli.main(argv)
        except SystemExit as exc:
            code = exc.code
    return code, out.getvalue(), err.getvalue(), [str(w.message) for w in caught], \
        time.perf_counter() - start


def check_refusal(code: int, out: str, err: str, caught: list[str]) -> None:
    """Exit 2 (or 1): exactly one line on stderr, 'headscan: error: ...', nothing else."""
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("headscan: error: "), err
    assert "Traceback" not in err
    if code == 2:
        assert out == "" and not caught, (out, caught)


FUZZ = settings(max_examples=150, deadline=LIMIT_S * 1000,
                suppress_health_check=[HealthCheck.too_slow])


@pytest.fixture(scope="module", autouse=True)
def warm():
    """Compile and import once, so the first example is not timed with the set-up."""
    assert run(["points", str(ROOT / "environment.toml"), "--json"])[0] == 0


@FUZZ
@given(broken_files())
def test_points_on_a_broken_scenario(data):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "env.toml"
        path.write_bytes(data)
        code, out, err, caught, wall = run(["points", str(path), "--json"])
        assert wall < LIMIT_S
        assert sorted(p.name for p in Path(tmp).iterdir()) == ["env.toml"]
    assert code in (0, 2), (code, err)
    event(f"exit {code}")
    if code == 0:
        report = json.loads(out)
        assert report and all(r["status"] in ("ok", "unreachable") for r in report)
    else:
        check_refusal(code, out, err, caught)


@FUZZ
@given(broken_files())
def test_solve_on_a_broken_scenario(data):
    """The intuitive method (fast) runs the whole path: load, plan, solve, the output folder."""
    with tempfile.TemporaryDirectory() as tmp:
        path, dest = Path(tmp) / "env.toml", Path(tmp) / "out"
        path.write_bytes(data)
        code, out, err, caught, wall = run(["solve", str(path), "--out", str(dest), "--quiet",
                                            "--method", "intuitive", "--no-figures"])
        assert wall < LIMIT_S
        assert code in (0, 1, 2), (code, err)
        event(f"exit {code}")
        if code == 2:
            assert sorted(p.name for p in Path(tmp).iterdir()) == ["env.toml"], err
        else:
            summary = json.loads((dest / "summary.json").read_text())
            assert summary["samples"] >= 2 and "intuitive" in summary["methods"]
    if code != 0:
        check_refusal(code, out, err, caught)
