"""The generated model against independent references: the report's eq. 5, finite differences,
the static recursion, Pinocchio's RNEA, and a payload/force equivalence."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from reference import central_difference, rnea, tip_pose

from ocp.model.functions import evaluate, function
from symbolic import geometry, parameters

angles = st.floats(-np.pi, np.pi)
joint_vectors = st.tuples(angles, st.floats(-0.5, 2.0), angles, angles, angles).map(np.array)
small = st.floats(-2.0, 2.0)
vectors5 = st.tuples(*[small] * 5).map(np.array)
forces = st.tuples(*[st.floats(-50.0, 50.0)] * 3).map(np.array)


def call(name: str, *args) -> np.ndarray:
    return np.array(function(name)(*args)).squeeze()


def test_dgm_equals_report_eq5():
    th1, d2, th3, th4, th5 = parameters.joint_coordinates()
    L1, L2, L3, L4 = sp.symbols("L1 L2 L3 L4", real=True)
    s = L4 * sp.sin(th4 + th5 + th3) + L3 * sp.sin(th3 + th4) + sp.sin(th3) * L2 + d2
    report = sp.Matrix([
        sp.sin(th1) * s,
        -sp.cos(th1) * s,
        L4 * sp.cos(th4 + th5 + th3) + L3 * sp.cos(th3 + th4) + sp.cos(th3) * L2 + L1,
        th3 + th4 + th5,
    ])
    assert sp.simplify(geometry.dgm() - report) == sp.zeros(4, 1)


@settings(max_examples=200, deadline=None)
@given(joint_vectors)
def test_dgm_and_probe_axis_match_pinocchio(scenario, q):
    M = tip_pose(scenario.robot, q)
    p = scenario.robot.params()
    np.testing.assert_allclose(call("dgm", q, p)[:3], M.translation, atol=1e-12)
    np.testing.assert_allclose(call("probe_axis", q, p), M.rotation[:, 0], atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(joint_vectors)
def test_jacobian_is_the_derivative_of_the_dgm(scenario, q):
    p = scenario.robot.params()
    fd = central_difference(lambda x: call("dgm", x, p), q)
    np.testing.assert_allclose(call("jacobian", q, p), fd, atol=1e-8)


@settings(max_examples=200, deadline=None)
@given(joint_vectors, vectors5)
def test_jacobian_derivative_along_a_path(scenario, q, dq):
    """dJ/dt = d/dh J(q + h dq) at h = 0."""
    p = scenario.robot.params()
    h = 1e-6
    fd = (call("jacobian", q + h * dq, p) - call("jacobian", q - h * dq, p)) / (2 * h)
    np.testing.assert_allclose(call("jacobian_derivative", q, dq, p), fd, atol=1e-7)


@settings(max_examples=300, deadline=None)
@given(joint_vectors, forces, st.floats(0.0, 5.0))
def test_k_form_equals_recursion(scenario, q, F, M):
    p = scenario.robot.params().copy()
    p[-1] = M
    np.testing.assert_allclose(
        call("static_torques", q, F, p), call("static_torques_recursion", q, F, p),
        rtol=1e-12, atol=1e-11,
    )


@settings(max_examples=300, deadline=None)
@given(joint_vectors, forces)
def test_static_torques_match_pinocchio(payload_scenario, q, F):
    """Pinocchio gets F as an external force ON the end effector at O5 and the payload as part of
    link 5's inertia (Table 2's combined row): both independent of the toolkit's recursion."""
    robot = payload_scenario.robot
    expected = rnea(robot, q, np.zeros(5), np.zeros(5), F)[2:]
    np.testing.assert_allclose(call("static_torques", q, F, robot.params()), expected,
                               rtol=1e-9, atol=1e-9)


@settings(max_examples=300, deadline=None)
@given(joint_vectors, vectors5, vectors5, forces)
def test_inverse_dynamics_matches_pinocchio(payload_scenario, q, v, a, F):
    robot = payload_scenario.robot
    expected = rnea(robot, q, v, a, F)
    got = call("inverse_dynamics", q, v, a, F, robot.params(), robot.inertia_params())
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(joint_vectors, forces)
def test_inverse_dynamics_at_rest_is_statics(scenario, q, F):
    p, inertia = scenario.robot.params(), scenario.robot.inertia_params()
    tau = call("inverse_dynamics", q, np.zeros(5), np.zeros(5), F, p, inertia)
    np.testing.assert_allclose(tau[2:], call("static_torques", q, F, p), rtol=1e-12, atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(joint_vectors, st.floats(0.1, 5.0))
def test_force_sign_convention(scenario, q, M):
    """A head pushing DOWN on the tip with M g0 loads the joints exactly like a payload M: the
    force is ON the end effector. With the report's f_{n+1} = +F it would lift the arm instead."""
    p = scenario.robot.params().copy()
    weight = np.array([0.0, 0.0, -9.81 * M])
    pushed = call("static_torques", q, weight, p)
    p[-1] = M
    loaded = call("static_torques", q, np.zeros(3), p)
    np.testing.assert_allclose(pushed, loaded, rtol=1e-12, atol=1e-12)


def test_numpy_and_casadi_paths_agree(scenario):
    rng = np.random.default_rng(0)
    Q = rng.uniform(-2, 2, (5, 64))
    F = rng.uniform(-20, 20, (3, 64))
    p = scenario.robot.params()
    batch = evaluate("static_torques", Q, F, p)
    for k in range(64):
        np.testing.assert_allclose(batch[:, k], call("static_torques", Q[:, k], F[:, k], p),
                                   rtol=1e-14, atol=1e-14)


def test_static_torques_detect_a_broken_model(scenario):
    """The references are sharp: a 1 % error in L3 or the report's force sign is caught."""
    rng = np.random.default_rng(1)
    q, F = rng.uniform(-2, 2, 5), np.array([3.0, -4.0, 12.0])
    expected = rnea(scenario.robot, q, np.zeros(5), np.zeros(5), F)[2:]
    p = scenario.robot.params().copy()
    assert not np.allclose(call("static_torques", q, -F, p), expected, rtol=1e-9, atol=1e-9)
    p[2] *= 1.01
    assert not np.allclose(call("static_torques", q, F, p), expected, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("name", ["dgm", "jacobian", "static_torques", "inverse_dynamics"])
def test_functions_are_finite(scenario, name):
    f = function(name)
    rng = np.random.default_rng(2)
    args = [rng.uniform(-1, 1, f.size1_in(k)) for k in range(f.n_in())]
    args[f.index_in("p")] = scenario.robot.params()
    assert np.all(np.isfinite(np.array(f(*args))))


@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), si=st.sampled_from([-1.0, 1.0]),
       sj=st.sampled_from([-1.0, 1.0]))
def test_pose_criterion_is_the_recursions_at_the_igm_pose(scenario, seed, si, sj):
    """pose_criterion (the grid searches' cost: the IGM's s3, c3, s4, c4 normalised, no atan2)
    against the sum of squares of the recursion's torques (eq. 21-22, a derivation of its own)
    at the IGM's pose, and its c4 against igm's, reachable or not (clamped: s4 = 0)."""
    rng = np.random.default_rng(seed)
    p = scenario.robot.params().copy()
    p[:4] *= rng.uniform(0.5, 1.5, 4)
    p[-1] = rng.uniform(0, 5)
    X = np.array([rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), rng.uniform(0.5, 2.5),
                  rng.uniform(-4, 4)])
    F, d2 = rng.uniform(-30, 30, 3) * rng.integers(0, 2), rng.uniform(-0.5, 2.0)
    q = call("igm", X, d2, si, sj, p)
    tau = call("static_torques_recursion", q[:5], F, p)
    got = call("pose_criterion", X, F, d2, si, sj, p)
    np.testing.assert_allclose(got[0], np.sum(tau**2), rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(got[1], q[5], rtol=1e-14, atol=1e-15)
