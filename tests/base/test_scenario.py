"""The scenario file: defaults, the payload row of Table 2, one-line errors with exit status 2."""

from __future__ import annotations

import re
import shutil

import numpy as np
import pytest

from ocp import cli
from ocp.base.scenario import ScenarioError, load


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
    ("robot.L2=-0.35", r"\[robot\] L2: must be positive"),
    ("robot.link3.mass=-1", r"\[robot.link3\] mass: must not be negative"),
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
    ("task.dt=0", r"\[task\] dt: must be positive"),
    ("penetrations.full_head=1", r"\[penetrations\] full_head: expected true or false"),
    ("penetrations.sectors=2.5", r"\[penetrations\] sectors: expected an integer"),
]


@pytest.mark.parametrize("override, message", BAD)
def test_bad_value_is_one_line_exit_2(root, tmp_path, capsys, override, message):
    out = tmp_path / "out"
    code = cli.main(["points", str(root / "environment.toml"), "--set", override, "--json"])
    err = capsys.readouterr()
    assert code == 2
    assert err.out == ""
    lines = err.err.strip().splitlines()
    assert len(lines) == 1, lines
    assert re.search(message, lines[0]), lines[0]
    assert "Traceback" not in err.err
    assert not out.exists()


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


def test_copy_of_default_loads(root, tmp_path):
    shutil.copy(root / "environment.toml", tmp_path / "environment.toml")
    assert load(tmp_path / "environment.toml").robot.L1 == 1.2
