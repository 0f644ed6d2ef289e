"""The scenario file: defaults, the payload row of Table 2, one-line errors with exit status 2,
the documented range of every key, optional solver tables and --set of absent optional keys."""

from __future__ import annotations

import json
import re
import shutil
import tomllib

import numpy as np
import pytest
from conftest import SHORT
from hypothesis import given, settings
from hypothesis import strategies as st

from ocp import cli
from ocp.base.scenario import (
    KEYS,
    OPTIONAL_TABLES,
    REQUIRED,
    SCHEMA,
    ScenarioError,
    _fmt,
    from_dict,
    key_table,
    load,
    to_raw,
)


def test_defaults_are_the_report_data(scenario):
    assert scenario.head.a == 1.69 and scenario.head.b == 1.04 and scenario.head.d == 0.845
    assert len(scenario.penetrations.cx) == 15
    assert (scenario.robot.L1, scenario.robot.L2, scenario.robot.L3, scenario.robot.L4) == (
        1.2, 0.35, 0.27, 0.095)
    assert scenario.task.force == 20.0 and scenario.task.v_max == 0.1


def test_payload_reproduces_table2_row(payload_scenario):
    """Link 5 plus a 3 kg point mass at the tip gives the report's 'M = 3 kg' row."""
    link = payload_scenario.robot.link5_with_payload()
    assert link.mass == pytest.approx(3.2394, abs=5e-5)
    assert link.com[0] == pytest.approx(-0.0038, abs=5e-5)
    assert link.com[1:] == (0.0, 0.0)
    inertia = np.array(link.inertia)
    assert np.round(np.diag(inertia), 4).tolist() == [0.0002, 0.0012, 0.0011]


def test_scenario_is_immutable(scenario):
    with pytest.raises(AttributeError):
        scenario.robot.L1 = 2.0  # type: ignore[misc]


BAD = [
    ("robot.L2=-0.35", r"\[robot\] L2: -0.35 is outside the allowed range \[0.01, 5\] m "
                       r"\(from --set robot.L2=-0.35\)$"),
    ("robot.link3.mass=-1", r"\[robot.link3\] mass: -1 is outside the allowed range \[0, 50\] kg"),
    ("robot.payload_mass='heavy'", r"\[robot\] payload_mass: expected a number"),
    ("robot.link4.inertia=[[1,2,0],[0,1,0],[0,0,1]]", r"\[robot.link4\] inertia: not symmetric"),
    ("robot.link5.inertia=[[1,0,0],[0,-1,0],[0,0,1]]",
     r"\[robot.link5\] inertia: not positive definite"),
    ("robot.link3.com=[0.1,0.2]", r"\[robot.link3\] com: expected 3 numbers"),
    ("penetrations.cx=[0.4720, 1.8]", r"\[penetrations\] cy: has 15 entries but cx has 2"),
    ("penetrations.cx=[0.4720, 0.3540, 0.7080, 0.7080, 1.1800, 1.0620, 0.9440, 0.8260, 0.7080,"
     " 1.69, 1.2980, 1.1800, 1.0620, 0.9440, 0.8260]", r"penetration 9 .* outside the head"),
    ("limits.d2=[1.0, 0.5]", r"\[limits\] d2: min 1.0 > max 0.5"),
    ("limits.theta4=[2.0, -2.0]", r"\[limits\] theta4: min 2.0 > max -2.0"),
    ("task.probe_axis='oblique'", r"\[task\] probe_axis: expected \"normal\" or \"tangent\""),
    ("task.dt=0", r"\[task\] dt: 0 is outside the allowed range \[0.0001, 10\] s"),
    ("penetrations.full_head=1", r"\[penetrations\] full_head: expected true or false"),
    ("penetrations.sectors=2.5", r"\[penetrations\] sectors: expected an integer"),
    # Huge and tiny values that overflowed, allocated petabytes or hung before they had a range.
    ("head.a=1e300", r"\[head\] a: 1e\+300 is outside the allowed range \[0.1, 10\] m"),
    ("head.a=1e-12", r"\[head\] a: 1e-12 is outside"),
    ("task.dt=1e300", r"\[task\] dt: 1e\+300 is outside the allowed range \[0.0001, 10\] s"),
    ("task.dt=1e-12", r"\[task\] dt: 1e-12 is outside"),
    ("task.v_max=1e300", r"\[task\] v_max: 1e\+300 is outside the allowed range \[0.001, 10\]"),
    ("task.v_max=1e-12", r"\[task\] v_max: 1e-12 is outside"),
    ("ocp.knot_spacing=1e300", r"\[ocp\] knot_spacing: 1e\+300 is outside"),
    ("ocp.knot_spacing=1e-12", r"\[ocp\] knot_spacing: 1e-12 is outside"),
    ("ocp.smoothness=1e300",
     r"\[ocp\] smoothness: 1e\+300 is outside the allowed range \[0, 1e6\]"),
    ("penetrations.sectors=100000000",
     r"\[penetrations\] sectors: 100000000 is outside .*\[1, 36\]"),
    ("task.dt=inf", r"\[task\] dt: must be finite, got inf"),
    ("task.force=nan", r"\[task\] force: must be finite, got nan"),
    ("robot.L1=" + "9" * 400, r"\[robot\] L1: 9999.*\.\.\. is outside the allowed range"),
    # An integer C cannot hold is refused, not wrapped.
    ("pointwise.max_iter=2147483648",
     r"\[pointwise\] max_iter: 2147483648 is outside the allowed range \[1, 10000\] "
     r"\(from --set pointwise.max_iter=2147483648\)"),
    # A sampling that cannot hold each dwell for a few samples names dt and dwell.
    ("task.dt=3", r"\[task\] dt: 3 s cannot hold the dwell of 2 s for 3 samples: needs "
                  r"task.dwell >= 3 dt.* \(from --set task.dt=3\)$"),
    ("task.dwell=0.001", r"\[task\] dt: 0.01 s cannot hold the dwell of 0.001 s .*task.dwell.* "
                         r"\(from --set task.dwell=0.001\)$"),
    ("limits.d2=[0.5, 0.5]", r"\[limits\] d2: stroke \[0.5, 0.5\] is shorter than 0.01 m"),
    ("limits.theta1=[0, 100]", r"\[limits\] theta1: entry 1: 100 is outside"),
    ("limits.tau4_max=-1",
     r"\[limits\] tau4_max: -1 is outside the allowed range \[0.001, 10000\] N m"),
    ("ocp.transcription=3", r"\[ocp\] transcription: expected \"spline\" or \"samples\", got 3"),
    ("penetrations.cx=[]", r"\[penetrations\] cx: expected 1 to 500 numbers, got 0"),
    # a branch is two whole numbers, as an integer key is: 1.0 is refused like max_iter=2000.0
    ("ocp.branch=[1.0, 1]", r"\[ocp\] branch: expected \"auto\" or \[i, j\].*got \[1.0, 1\]"),
]


@pytest.mark.parametrize("override, message", BAD)
def test_bad_value_is_one_line_exit_2(root, tmp_path, capsys, override, message):
    """points prints nothing on stdout, solve writes no output folder."""
    out = tmp_path / "out"
    for args in (["points", "--json"], ["solve", "--out", str(out), "--quiet"]):
        code = cli.main([args[0], str(root / "environment.toml"), "--set", override, *args[1:]])
        err = capsys.readouterr()
        assert code == 2
        assert err.out == ""
        lines = err.err.strip().splitlines()
        assert len(lines) == 1, lines
        assert re.search(message, lines[0]), lines[0]
        assert "Traceback" not in err.err
        assert not out.exists() and not any(tmp_path.iterdir())


def _edited(root, tmp_path, old: str, new: str):
    text = (root / "environment.toml").read_text()
    assert old in text
    path = tmp_path / "env.toml"
    path.write_text(text.replace(old, new, 1))
    return path


def test_missing_key(root, tmp_path):
    path = _edited(root, tmp_path, "b = 1.04", "")
    with pytest.raises(ScenarioError, match=r"\[head\] b: missing"):
        load(path)


def test_unknown_key_is_reported(root, tmp_path):
    path = _edited(root, tmp_path, "v_max = 0.1", "vmax = 0.1\nv_max = 0.1")
    with pytest.raises(ScenarioError, match=r"\[task\] vmax: unknown key"):
        load(path)


def test_missing_table(root, tmp_path):
    text = (root / "environment.toml").read_text()
    path = tmp_path / "env.toml"
    path.write_text(text.split("[task]")[0])
    with pytest.raises(ScenarioError, match=r"\[task\] missing"):
        load(path)


def test_missing_file_and_bad_toml(tmp_path, capsys):
    assert cli.main(["points", str(tmp_path / "nope.toml")]) == 2
    assert "no such scenario file" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("[head\na = 1")
    assert cli.main(["points", str(bad)]) == 2
    assert "not valid TOML" in capsys.readouterr().err


def test_unknown_override_key(root, capsys):
    assert cli.main(["points", str(root / "environment.toml"), "--set", "robot.L9=1"]) == 2
    assert "unknown key robot.L9" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["points", "solve", "view", "codegen", "urdf", "bench",
                                     "sweep"])
def test_a_key_set_twice_is_one_line_before_any_work(root, tmp_path, capsys, command):
    """`--set head.a=1.69 --set head.a=1.7`: one of the two would be dropped without a word."""
    out = tmp_path / {"urdf": "o.urdf", "bench": "o.json"}.get(command, "o")
    args = [command, str(root / "environment.toml"),
            *([] if command == "points" else ["--out", str(out)]),
            *(["--param", "robot.L1=1.2,1.3"] if command == "sweep" else []),
            "--set", "head.a=1.69", "--set", " head.a = 1.7"]
    assert cli.main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["headscan: error: --set head.a: given twice (head.a=1.69,  head.a = 1.7); "
                   "give it once"], err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("sets, message", [
    (["foo", "foo"], "--set foo: expected table.key=value"),
    (["=x", "=y"], "--set =x: no key before '='"),
    (["head.a", "head.a=1.7"], "--set head.a: expected table.key=value"),
])
def test_a_malformed_set_given_twice_is_named_for_what_is_wrong(root, capsys, sets, message):
    args = ["points", str(root / "environment.toml")]
    for s in sets:
        args += ["--set", s]
    assert cli.main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


def test_copy_of_default_loads(root, tmp_path):
    shutil.copy(root / "environment.toml", tmp_path / "environment.toml")
    assert load(tmp_path / "environment.toml").robot.L1 == 1.2


def test_sectors_with_full_head_are_bounded(root):
    # Each sector alone is allowed, but 36 copies of 15 penetrations is too large a run.
    assert load(root / "environment.toml", ["penetrations.sectors=36"]).penetrations.sectors == 36
    with pytest.raises(ScenarioError, match=r"\[penetrations\] sectors: 36 sectors of 15 "
                       r"penetrations are 540, above the 500 .*--set penetrations.full_head"):
        load(root / "environment.toml", ["penetrations.sectors=36", "penetrations.full_head=true"])


def test_bad_value_in_the_file_names_no_override(root, tmp_path):
    path = _edited(root, tmp_path, "dt = 0.01 ", "dt = 3 ")
    with pytest.raises(ScenarioError) as exc:
        load(path)
    assert "[task] dt: 3 s cannot hold" in str(exc.value) and "--set" not in str(exc.value)


def _minimal(root, tmp_path):
    """The scenario with only the documented tables: no [pointwise], no [ocp]."""
    text = (root / "environment.toml").read_text().split("\n[pointwise]")[0]
    path = tmp_path / "minimal.toml"
    path.write_text(text)
    return path


def test_solver_tables_are_optional_with_todays_defaults(root, tmp_path, scenario):
    sc = load(_minimal(root, tmp_path))
    assert sc.pointwise == scenario.pointwise and sc.ocp == scenario.ocp
    assert sc == scenario
    raw = tomllib.loads((root / "environment.toml").read_text())
    for key in SCHEMA:
        if key.table in OPTIONAL_TABLES:
            assert key.default is not REQUIRED and key.default is not None, key.path
            assert raw[key.table].get(key.name, key.default) == key.default, key.path


def test_solve_with_only_the_documented_tables(root, tmp_path, capsys):
    out = tmp_path / "out"
    args = ["solve", str(_minimal(root, tmp_path)), "--out", str(out), "--quiet", "--no-figures"]
    for s in SHORT:
        args += ["--set", s]
    assert cli.main(args) == 0, capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["methods"]["ocp"]["ok"] and summary["methods"]["pointwise"]["ok"]


def test_unknown_key_in_an_optional_table_is_refused(root, tmp_path):
    path = _minimal(root, tmp_path)
    text = path.read_text()
    path.write_text(text + "\n[ocp]\nsmoothnes = 2.0\n")
    with pytest.raises(ScenarioError, match=r"\[ocp\] smoothnes: unknown key"):
        load(path)
    path.write_text(text + "\n[solver]\nx = 1\n")
    with pytest.raises(ScenarioError, match=r"solver: unknown table"):
        load(path)


def test_optional_keys_can_be_set_when_absent(root, tmp_path):
    sc = load(_minimal(root, tmp_path), [
        "limits.theta1=[-3.0, 3.0]", "limits.tau3_max=40", "limits.tau4_max=20.5",
        "limits.tau5_max=5", "pointwise.K=0.5", "ocp.branch=[1, 2]"])
    assert sc.limits.theta1 == (-3.0, 3.0)
    assert (sc.limits.tau3_max, sc.limits.tau4_max, sc.limits.tau5_max) == (40.0, 20.5, 5.0)
    assert sc.pointwise.K == 0.5 and sc.pointwise.k0 == 0.001
    assert sc.ocp.branch == (1, 2) and sc.ocp.smoothness == 1.0
    with pytest.raises(ScenarioError, match=r"--set robot.link6.mass=1: unknown key"):
        load(root / "environment.toml", ["robot.link6.mass=1"])
    with pytest.raises(ScenarioError, match=r"--set =3: no key before '='"):
        load(root / "environment.toml", ["=3"])


def test_not_utf8_is_one_line(root, tmp_path, capsys):
    path = tmp_path / "latin1.toml"
    path.write_bytes((root / "environment.toml").read_bytes().replace(b"# Source", b"# S\xf6urce"))
    assert cli.main(["points", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(r"not UTF-8 text \(byte \d+ is 0xf6\)", err[0]), err


def test_unreadable_and_oversized_files_are_one_line(tmp_path, capsys):
    assert cli.main(["points", str(tmp_path)]) == 2
    assert "is a directory" in capsys.readouterr().err
    big = tmp_path / "big.toml"
    big.write_bytes(b"# " + b"x" * (2 << 20) + b"\n")
    assert cli.main(["points", str(big)]) == 2
    assert "not a scenario file" in capsys.readouterr().err
    deep = tmp_path / "deep.toml"
    deep.write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    assert cli.main(["points", str(deep)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nested too deeply" in err[0]


def test_every_key_documents_its_range_in_environment_toml(root):
    """The comment beside each key in the file states the schema's valid values."""
    text = (root / "environment.toml").read_text()
    table = ""
    seen = set()
    for line in text.splitlines():
        if m := re.match(r"\[([\w.]+)\]", line):
            table = m.group(1)
        elif (m := re.match(r"(\w+)\s*=", line)) and "#" in line:
            key = KEYS[f"{table}.{m.group(1)}"]
            seen.add(key.path)
            assert f"valid: {key.allowed()}" in line, line
    for key in SCHEMA:  # the links', the lists' and the optional keys' in a comment block
        numeric = key.kind in ("number", "integer", "numbers", "interval", "vector", "matrix")
        assert key.path in seen or (key.span() if numeric else key.allowed()) in text, key.path


def test_key_table_lists_every_key():
    md = key_table().split("\n\n")[0].splitlines()
    assert md[0].startswith("| key | valid values | default |")
    assert len(md) == 2 + len(SCHEMA)
    assert all(len(re.split(r"(?<!\\)\|", row)) == 6 for row in md)  # 4 cells, | escaped
    assert "| `task.dt` | [0.0001, 10] s | required |" in key_table()


def test_digest_depends_on_values_only(root, tmp_path, scenario):
    assert load(_minimal(root, tmp_path)).digest() == scenario.digest()
    assert load(root / "environment.toml", ["task.dt=0.01"]).digest() == scenario.digest()
    assert load(root / "environment.toml", ["task.dt=0.02"]).digest() != scenario.digest()


def _changed(s, path: str, v):
    """s.with_changes with the key at path (table.key, table.link.key) set to v."""
    from dataclasses import replace

    *tables, name = path.split(".")
    objs = [s]
    for t in tables:
        objs.append(getattr(objs[-1], t))
    new = replace(objs[-1], **{name: v})
    for obj, t in zip(reversed(objs[1:-1]), reversed(tables[1:]), strict=True):
        new = replace(obj, **{t: new})
    return s.with_changes(**{tables[0]: new})


NUMBER_KEYS = [k for k in SCHEMA if k.kind == "number"]


@settings(max_examples=120, deadline=None)
@given(st.sampled_from(NUMBER_KEYS), st.floats(-3.0, 3.0))
def test_with_changes_checks_what_the_file_checks(scenario, root, key, t):
    """A number key set through Scenario.with_changes (as a notebook does) is refused or
    accepted as the same value given with --set is, inside its range, at its bounds and
    beyond them, and gives the same scenario."""
    v = key.lo + t * (key.hi - key.lo)   # t in [0, 1]: inside; beyond it: outside the range
    try:
        want = load(root / "environment.toml", [f"{key.path}={v!r}"])
    except ScenarioError:
        with pytest.raises(ScenarioError, match=re.escape(key.name)):
            _changed(scenario, key.path, v)
        return
    assert _changed(scenario, key.path, v) == want


def test_to_raw_reads_back_as_the_same_scenario(root):
    """to_raw of a scenario, read again, is that scenario: optional keys set and not, a branch
    given and "auto", the full head."""
    for sets in ([], ["limits.head_clearance=0.08", "limits.tau3_max=12.5",
                      "limits.theta1=[-3.0, 3.0]", "ocp.branch=[1, 2]"],
                 ["penetrations.full_head=true", "task.probe_axis='tangent'"]):
        s = load(root / "environment.toml", sets)
        assert from_dict(to_raw(s), s.source, dict(s.origins)) == s


def test_with_changes_takes_numpy_values(scenario):
    """NumPy arrays and scalars, as a notebook computes them, are the same values as lists and
    floats (they had raised a bare ValueError, or been refused as not numbers)."""
    from dataclasses import replace

    pen = scenario.penetrations
    arrays = scenario.with_changes(penetrations=replace(pen, cx=np.array(pen.cx),
                                                        cy=np.array(pen.cy)),
                                   robot=replace(scenario.robot,
                                                 payload_mass=np.float32(1.5)))
    plain = scenario.with_changes(robot=replace(scenario.robot, payload_mass=1.5))
    assert arrays == plain
    with pytest.raises(ScenarioError, match="payload_mass"):
        scenario.with_changes(robot=replace(scenario.robot, payload_mass=np.float64(-1.0)))


@pytest.mark.parametrize("key", ["theta1", "theta3", "theta4", "theta5"])
def test_a_joint_range_at_its_printed_bounds_is_accepted(root, key):
    """The key table's bounds, as printed, are valid values: a user copies them."""
    k = KEYS[f"limits.{key}"]
    lo, hi = float(_fmt(k.lo)), float(_fmt(k.hi))
    sc = load(root / "environment.toml", [f"limits.{key}=[{lo!r}, {hi!r}]"])
    assert getattr(sc.limits, key) == (lo, hi)


def test_the_shortest_stroke_is_accepted_as_written(root):
    """[0.4, 0.41] is 0.01 m long, though 0.41 - 0.4 is just below 0.01 in doubles."""
    assert load(root / "environment.toml", ["limits.d2=[0.4, 0.41]"]).limits.d2 == (0.4, 0.41)
    with pytest.raises(ScenarioError, match=r"shorter than 0\.01 m"):
        load(root / "environment.toml", ["limits.d2=[0.4, 0.4099]"])


def test_the_python_api_names_a_wrong_argument_type(root):
    with pytest.raises(TypeError, match=r"pass \['robot.payload_mass=3'\]"):
        load(root / "environment.toml", "robot.payload_mass=3")
    for wrong in ({}, None):
        with pytest.raises(TypeError, match="from_dict"):
            load(wrong)
