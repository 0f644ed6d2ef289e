"""The peak-torque objective: a lower peak than the integral's, never below the per-sample bound,
and the epigraph's derivatives against finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SHORT
from reference import central_difference

from ocp.analysis.optimum import peak_lower_bound
from ocp.base.scenario import load
from ocp.methods import optimal
from ocp.methods.optimal.guess import initial_guess
from ocp.methods.optimal.peak import PeakSpline
from ocp.methods.problem import statement
from ocp.model.poses import torques
from ocp.task.planner import plan

PEAK = "ocp.objective='peak'"


def peak_of(sol, traj, sc) -> float:
    r = statement(traj, sc, sol.branch).ratings()[:, None]
    return float(np.abs(torques(sol.Q, traj.F, sc.robot.params()) / r).max())


def lower_peak_above_the_bound(root, overrides, reaches_bound=False):
    """The peak solution's peak (torques from its poses, every sample) is below the integral
    solution's, not below the per-sample bound, and is its epigraph's s: the NLP's objective
    less the smoothness term (by second differences of d2). Where the bound is reached (the
    rates do not bind at the worst sample), within 1e-4 of it."""
    base = load(root / "environment.toml", overrides)
    peak_sc = load(root / "environment.toml", [*overrides, PEAK])
    traj = plan(base)
    integral, peak = optimal.solve(traj, base), optimal.solve(traj, peak_sc)
    assert integral.ok and peak.ok, (integral.status, peak.status)
    measured = peak_of(peak, traj, peak_sc)
    assert measured < peak_of(integral, traj, base)
    bound = peak_lower_bound(traj, peak_sc)
    assert measured >= bound * (1 - 1e-9)
    acc = np.diff(peak.Q[1], 2) / traj.dt**2
    smoothness = peak_sc.ocp.smoothness * float(np.sum(acc**2) * traj.dt)
    assert peak.info["nlp_objective"] - smoothness == pytest.approx(measured, rel=1e-6)
    if reaches_bound:
        assert measured <= bound * (1 + 1e-4)


@pytest.mark.parametrize("overrides, reaches_bound", [([], True),
                                                      (["robot.payload_mass=3"], False)])
def test_peak_objective_lowers_the_peak_on_three_penetrations(root, overrides, reaches_bound):
    lower_peak_above_the_bound(root, [*SHORT, *overrides], reaches_bound)


@pytest.mark.slow
@pytest.mark.parametrize("overrides", [[], ["robot.payload_mass=3"]])
def test_peak_objective_lowers_the_peak_on_the_whole_inspection(root, overrides):
    lower_peak_above_the_bound(root, overrides)


def test_epigraph_jacobian_and_hessian_match_finite_differences(root):
    sc = load(root / "environment.toml", [*SHORT, PEAK, "ocp.branch=[1, 1]"])
    traj = plan(sc)
    prob = statement(traj, sc, (1, 1))
    guess = initial_guess(prob).d2
    tr = PeakSpline(prob, guess, prob.valid_intervals(guess), 0.5)
    nlp = tr.nlp
    x = tr.x0() + np.random.default_rng(0).normal(scale=1e-3, size=tr.x0().size)
    g = nlp.derivatives["jac_g"]
    _, J = g(x, [])
    gfun = lambda v: np.array(g(v, [])[0]).ravel()  # noqa: E731
    np.testing.assert_allclose(np.array(J.full()), central_difference(gfun, x, 1e-7),
                               rtol=1e-5, atol=1e-6)
    lam = np.random.default_rng(1).normal(size=nlp.lbg.size)
    H = np.array(nlp.derivatives["hess_lag"](x, [], 0.7, lam).full())
    H = np.triu(H) + np.triu(H, 1).T

    def grad_lag(v):
        _, gf = nlp.derivatives["grad_f"](v, [])
        _, Jv = g(v, [])
        return 0.7 * np.array(gf).ravel() + np.array(Jv.full()).T @ lam

    np.testing.assert_allclose(H, central_difference(grad_lag, x, 1e-6), rtol=1e-4, atol=1e-4)
