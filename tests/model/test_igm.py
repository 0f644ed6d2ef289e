"""The closed-form IGM (eq. 7-10): round trips, the physical task on every branch, reachability."""

from __future__ import annotations

import numpy as np
import pytest

from ocp.base.scenario import BRANCHES
from ocp.model.functions import evaluate
from ocp.model.poses import poses

N = 5000


def wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def physical_axis(X: np.ndarray) -> np.ndarray:
    """Unit probe axis of the task: alpha from z0 towards the outward radial direction."""
    r = np.hypot(X[0], X[1])
    return np.stack([np.sin(X[3]) * X[0] / r, np.sin(X[3]) * X[1] / r, np.cos(X[3])])


@pytest.fixture(scope="module")
def random_poses(scenario):
    """Random joint vectors away from the elbow singularity, their task X and origin branch."""
    rng = np.random.default_rng(42)
    Q = np.stack([
        rng.uniform(-np.pi, np.pi, N), rng.uniform(-1.0, 2.0, N), rng.uniform(-3.0, 3.0, N),
        rng.choice([-1, 1], N) * rng.uniform(0.05, 3.0, N), rng.uniform(-3.0, 3.0, N),
    ])
    p = scenario.robot.params()
    X_arm = evaluate("dgm", Q, p)
    s = X_arm[0] * np.sin(Q[0]) - X_arm[1] * np.cos(Q[0])  # signed reach along z1
    keep = np.abs(s) > 0.05
    Q, X_arm, s = Q[:, keep], X_arm[:, keep], s[keep]
    i = np.where(s > 0, 1, 2)
    j = np.where(np.sin(Q[3]) > 0, 1, 2)
    X = X_arm.copy()
    X[3] = np.where(i == 1, X_arm[3], -X_arm[3])
    return Q, X, X_arm, i, j


def test_igm_inverts_dgm_on_the_origin_branch(scenario, random_poses):
    Q, X, X_arm, i, j = random_poses
    p = scenario.robot.params()
    assert Q.shape[1] > 4000
    for b in BRANCHES:
        sel = (i == b[0]) & (j == b[1])
        assert sel.sum() > 500
        Qb, c4 = poses(X[:, sel], Q[1, sel], b, p)
        assert np.all(np.abs(c4) <= 1 + 1e-12)
        np.testing.assert_allclose(wrap(Qb - Q[:, sel]), 0, atol=1e-9)
        np.testing.assert_allclose(evaluate("dgm", Qb, p), X_arm[:, sel], atol=1e-10)


def test_every_branch_realises_the_physical_task(scenario, random_poses):
    """Tip at C and probe axis along v on all four branches: DGM(IGM(X, d2, b)) = X with
    alpha_arm = alpha on i = 1 and -alpha on i = 2."""
    _, X, _, _, _ = random_poses
    p = scenario.robot.params()
    rng = np.random.default_rng(7)
    d2 = rng.uniform(-1.0, 2.0, X.shape[1])
    v = physical_axis(X)
    counted = 0
    for b in BRANCHES:
        Qb, c4 = poses(X, d2, b, p)
        ok = np.abs(c4) <= 1
        counted += ok.sum()
        Xb = evaluate("dgm", Qb[:, ok], p)
        sign = 1.0 if b[0] == 1 else -1.0
        np.testing.assert_allclose(Xb[:3], X[:3, ok], atol=1e-10)
        np.testing.assert_allclose(wrap(Xb[3] - sign * X[3, ok]), 0, atol=1e-10)
        np.testing.assert_allclose(evaluate("probe_axis", Qb[:, ok], p), v[:, ok], atol=1e-10)
        np.testing.assert_allclose(Qb[1, ok], d2[ok], atol=0)
        assert np.all(np.sign(np.sin(Qb[3, ok])) == (1 if b[1] == 1 else -1))
    assert counted > 1000


def test_report_branch2_mirrors_the_probe(scenario, random_poses):
    """Eq. 7-10 as printed keep alpha on branch i = 2: the tip is right but the probe axis is the
    mirror image of v about the vertical, wrong wherever alpha is not 0 or pi."""
    _, X, _, _, _ = random_poses
    p = scenario.robot.params()
    literal = X.copy()
    literal[3] = -X[3]  # cancels the toolkit's flip: alpha_arm = alpha on branch 2
    d2 = np.full(X.shape[1], 0.3)
    Qb, c4 = poses(literal, d2, (2, 1), p)
    ok = (np.abs(c4) <= 1) & (np.abs(np.sin(X[3])) > 0.1)
    assert ok.sum() > 100
    np.testing.assert_allclose(evaluate("dgm", Qb[:, ok], p)[:3], X[:3, ok], atol=1e-10)
    error = np.linalg.norm(evaluate("probe_axis", Qb[:, ok], p) - physical_axis(X)[:, ok], axis=0)
    assert error.min() > 0.19


def test_unreachable_is_flagged_without_nan(scenario):
    p = scenario.robot.params()
    X = np.array([[0.5, 0.2, 5.0, 0.1], [0.5, 0.2, 1.25, 0.0]]).T  # too high; inside (L2 - L3)
    d2 = np.array([0.5, 0.55])
    for b in BRANCHES:
        Q, c4 = poses(X, d2, b, p)
        assert np.all(np.isfinite(Q))
        assert np.all(np.abs(c4) > 1)
