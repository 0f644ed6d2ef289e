"""`headscan urdf`: the URDF, loaded by Pinocchio, is the toolkit's model (kinematics, gravity,
full inverse dynamics) and carries the scenario's limits."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import replace
from functools import cache

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ocp import cli
from ocp.base.scenario import Scenario
from ocp.model.functions import evaluate
from ocp.outputs.urdf import PLACEHOLDER_EFFORT, PLACEHOLDER_SPEED, urdf_text

angles = st.floats(-np.pi, np.pi)
joint_vectors = st.tuples(angles, st.floats(-0.5, 2.0), angles, angles, angles).map(np.array)
vectors5 = st.tuples(*[st.floats(-2.0, 2.0)] * 5).map(np.array)
CASES = ["scenario", "payload_scenario"]


@cache
def _model(text: str) -> tuple[pin.Model, pin.Data]:
    model = pin.buildModelFromXML(text)
    return model, model.createData()


def model_of(sc: Scenario) -> tuple[pin.Model, pin.Data]:
    return _model(urdf_text(sc))


def pin_q(model: pin.Model, q: np.ndarray) -> np.ndarray:
    """Pinocchio's configuration for the toolkit's q: a continuous joint is (cos, sin)."""
    out = []
    for joint, value in zip(model.joints[1:], q, strict=True):
        out += [np.cos(value), np.sin(value)] if joint.nq == 2 else [value]
    return np.array(out)


def toolkit_rnea(sc: Scenario, q, v, a) -> np.ndarray:
    return evaluate("inverse_dynamics", q, v, a, np.zeros(3), sc.robot.params(),
                    sc.robot.inertia_params())


def test_the_payload_case_is_loaded(payload_scenario):
    model, _ = model_of(payload_scenario)
    r = payload_scenario.robot
    assert pin.computeTotalMass(model) == pytest.approx(
        r.link3.mass + r.link4.mass + r.link5.mass + 3.0, abs=1e-12)


@pytest.mark.parametrize("case", CASES)
@settings(max_examples=300, deadline=None)
@given(q=joint_vectors)
def test_forward_kinematics_equals_the_dgm(request, case, q):
    sc = request.getfixturevalue(case)
    model, data = model_of(sc)
    p = sc.robot.params()
    pin.framesForwardKinematics(model, data, pin_q(model, q))
    tip = data.oMf[model.getFrameId("probe_tip")]
    dgm = evaluate("dgm", q, p)
    np.testing.assert_allclose(tip.translation, dgm[:3], rtol=0, atol=1e-12)
    np.testing.assert_allclose(tip.rotation[:, 0], evaluate("probe_axis", q, p), rtol=0,
                               atol=1e-12)
    # Every joint turns about the model's z_{i-1}; joints 3..5 sit at O2..O4.
    axes = evaluate("frame_axes", q, p).reshape(3, 6)
    origins = evaluate("frame_origins", q, p).reshape(3, 6)
    for i in range(1, 6):
        np.testing.assert_allclose(data.oMi[i].rotation[:, 2], axes[:, i - 1], rtol=0,
                                   atol=1e-12)
    for i in (1, 3, 4, 5):
        np.testing.assert_allclose(data.oMi[i].translation, origins[:, i - 1], rtol=0,
                                   atol=1e-12)


@pytest.mark.parametrize("case", CASES)
@settings(max_examples=300, deadline=None)
@given(q=joint_vectors)
def test_gravity_torques_equal_the_toolkit(request, case, q):
    sc = request.getfixturevalue(case)
    model, data = model_of(sc)
    got = pin.computeGeneralizedGravity(model, data, pin_q(model, q))
    expected = toolkit_rnea(sc, q, np.zeros(5), np.zeros(5))
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("case", CASES)
@settings(max_examples=300, deadline=None)
@given(q=joint_vectors, v=vectors5, a=vectors5)
def test_inverse_dynamics_equals_the_toolkit(request, case, q, v, a):
    sc = request.getfixturevalue(case)
    model, data = model_of(sc)
    got = pin.rnea(model, data, pin_q(model, q), v, a)
    np.testing.assert_allclose(got, toolkit_rnea(sc, q, v, a), rtol=1e-9, atol=1e-9)


def joints(text: str) -> dict[str, ET.Element]:
    return {j.get("name"): j for j in ET.fromstring(text).iter("joint")}


def limit(joint: ET.Element, key: str) -> float:
    return float(joint.find("limit").get(key))


def test_limits_are_the_scenarios(scenario):
    lim = scenario.limits
    text = urdf_text(scenario)
    js = joints(text)
    assert scenario.limits.theta1 is None
    assert js["joint1"].get("type") == "continuous"
    assert js["joint1"].find("limit").get("lower") is None
    assert js["joint2"].get("type") == "prismatic"
    assert (limit(js["joint2"], "lower"), limit(js["joint2"], "upper")) == lim.d2
    assert limit(js["joint2"], "velocity") == lim.d2_speed
    for i, rng in ((3, lim.theta3), (4, lim.theta4), (5, lim.theta5)):
        j = js[f"joint{i}"]
        assert j.get("type") == "revolute"
        assert (limit(j, "lower"), limit(j, "upper")) == rng
        assert limit(j, "velocity") == PLACEHOLDER_SPEED
    for i in range(1, 6):
        assert limit(js[f"joint{i}"], "effort") == PLACEHOLDER_EFFORT
    assert js["probe_tip_joint"].get("type") == "fixed"
    # Pinocchio reads the same numbers (q index 0-1 is theta1's cos/sin).
    model, _ = model_of(scenario)
    np.testing.assert_array_equal(model.lowerPositionLimit[2:],
                                  [lim.d2[0], lim.theta3[0], lim.theta4[0], lim.theta5[0]])
    np.testing.assert_array_equal(model.upperPositionLimit[2:],
                                  [lim.d2[1], lim.theta3[1], lim.theta4[1], lim.theta5[1]])
    assert model.velocityLimit[1] == lim.d2_speed


def test_given_ranges_and_ratings_are_written(scenario):
    lim = replace(scenario.limits, theta1=(-3.0, 3.0), theta4=None, tau3_max=40.0,
                  tau4_max=20.0, tau5_max=5.0)
    sc = scenario.with_changes(limits=lim)
    text = urdf_text(sc)
    js = joints(text)
    assert js["joint1"].get("type") == "revolute"
    assert (limit(js["joint1"], "lower"), limit(js["joint1"], "upper")) == (-3.0, 3.0)
    assert js["joint4"].get("type") == "continuous"
    assert [limit(js[f"joint{i}"], "effort") for i in (3, 4, 5)] == [40.0, 20.0, 5.0]
    model, data = _model(text)
    assert model.nq == 6  # theta4 is now the (cos, sin) pair
    np.testing.assert_array_equal(model.effortLimit[2:], [40.0, 20.0, 5.0])
    # The kinematics do not depend on the limits.
    q = np.array([0.3, 0.7, 0.2, -1.1, 0.4])
    pin.framesForwardKinematics(model, data, pin_q(model, q))
    np.testing.assert_allclose(data.oMf[model.getFrameId("probe_tip")].translation,
                               evaluate("dgm", q, sc.robot.params())[:3], atol=1e-12)


def test_cli_writes_the_payload_case(tmp_path, root, payload_scenario, capsys):
    out = tmp_path / "robot.urdf"
    rc = cli.main(["urdf", str(root / "environment.toml"), "--set", "robot.payload_mass=3",
                   "--out", str(out)])
    assert rc == 0
    text = out.read_text()
    assert text == urdf_text(payload_scenario)
    assert pin.computeTotalMass(pin.buildModelFromUrdf(str(out))) == pytest.approx(
        pin.computeTotalMass(model_of(payload_scenario)[0]), abs=1e-12)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["robot.urdf"]  # no temporary left


def test_cli_bad_path_is_one_line_exit_2(tmp_path, root, capsys):
    rc = cli.main(["urdf", str(root / "environment.toml"), "--out",
                   str(tmp_path / "missing" / "robot.urdf")])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and "does not exist" in err
    assert not (tmp_path / "missing").exists()


@settings(max_examples=50, deadline=None)
@given(q=joint_vectors, v=vectors5, a=vectors5)
def test_a_massless_link5_without_payload_is_a_finite_model(scenario, q, v, a):
    """Link 5 of mass 0 and no payload (both allowed): the URDF holds no NaN (its CoM had been
    0 / 0), and Pinocchio's inverse dynamics of it is the toolkit's."""
    sc = scenario.with_changes(robot=replace(scenario.robot, payload_mass=0.0,
                                             link5=replace(scenario.robot.link5, mass=0.0)))
    text = urdf_text(sc)
    assert "nan" not in text.lower()
    model, data = model_of(sc)
    got = pin.rnea(model, data, pin_q(model, q), v, a)
    np.testing.assert_allclose(got, toolkit_rnea(sc, q, v, a), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("folder", ["a--b", "x-->y", "ends-"])
def test_a_scenario_path_that_would_end_a_comment_keeps_the_file_well_formed(tmp_path, root,
                                                                            folder):
    """The scenario's path is in the file's first comment, where XML allows no "--": a strict
    parser reads the file, and the path is still recognisable there."""
    import shutil
    import xml.etree.ElementTree as ET

    env = tmp_path / folder / "env.toml"
    env.parent.mkdir()
    shutil.copy(root / "environment.toml", env)
    out = tmp_path / "robot.urdf"
    assert cli.main(["urdf", str(env), "--out", str(out)]) == 0
    assert ET.parse(out).getroot().tag == "robot"
    assert folder.replace("--", "- -") in out.read_text()
    assert pin.buildModelFromUrdf(str(out)).nv == 5
