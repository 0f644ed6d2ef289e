"""Joint rates of a trajectory with a chosen d2(t): eq. 19-20 against finite differences of Q(t)."""

from __future__ import annotations

import numpy as np
import pytest

from ocp.base.scenario import load
from ocp.model.iik import arm_task, joint_rates, pseudo_inverse_rates
from ocp.model.poses import poses
from ocp.task.planner import plan


@pytest.fixture(scope="module")
def fine(root):
    sc = load(root / "environment.toml", [
        "penetrations.cx=[0.4720, 0.7080]", "penetrations.cy=[0.0, 0.0]", "task.dt=0.0005"])
    traj = plan(sc)
    t = traj.t
    # A smooth, arbitrary d2(t) with known derivatives.
    d2 = 0.45 + 0.05 * np.sin(0.7 * t) + 0.004 * t
    d2dot = 0.035 * np.cos(0.7 * t) + 0.004
    d2ddot = -0.0245 * np.sin(0.7 * t)
    Q, c4 = poses(traj.X, d2, (1, 1), sc.robot.params())
    assert np.all(np.abs(c4) < 1)
    return sc, traj, Q, d2dot, d2ddot


def test_augmented_system_matches_finite_differences(fine):
    sc, traj, Q, d2dot, d2ddot = fine
    p, dt = sc.robot.params(), traj.dt
    Qdot, Qddot = joint_rates(Q, arm_task(traj.Xdot, 1), arm_task(traj.Xddot, 1), d2dot, d2ddot,
                              p)
    # Xddot jumps where the profile switches phase; compare where it is continuous.
    smooth = np.all(np.abs(traj.Xddot[:, 2:] - traj.Xddot[:, :-2]) < 1e-12, axis=0)
    assert smooth.mean() > 0.99
    fd1 = (Q[:, 2:] - Q[:, :-2]) / (2 * dt)
    np.testing.assert_allclose(Qdot[:, 1:-1][:, smooth], fd1[:, smooth], atol=1e-6)
    fd2 = (Q[:, 2:] - 2 * Q[:, 1:-1] + Q[:, :-2]) / dt**2
    np.testing.assert_allclose(Qddot[:, 1:-1][:, smooth], fd2[:, smooth], atol=1e-4)
    np.testing.assert_allclose(Qdot[1], d2dot, atol=1e-12)


def test_without_the_djdt_term_accelerations_are_wrong(fine):
    """The report's eq. 27 (pseudo-inverse, no dJ/dt Qdot): rates that do not follow d2(t)."""
    sc, traj, Q, d2dot, _ = fine
    Qdot, _ = pseudo_inverse_rates(Q, arm_task(traj.Xdot, 1), arm_task(traj.Xddot, 1),
                                       sc.robot.params())
    moving = np.linalg.norm(traj.Xdot, axis=0) > 0.05
    assert np.abs(Qdot[1, moving] - d2dot[moving]).max() > 0.01
    fd1 = (Q[:, 2:] - Q[:, :-2]) / (2 * traj.dt)
    assert np.abs(Qdot[:, 1:-1] - fd1).max() > 0.01
