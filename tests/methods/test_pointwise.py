"""The report's pointwise method (eq. 26) and its validations (eq. 28-29, certificates)."""

from __future__ import annotations

import numpy as np
import pytest

from ocp.analysis import validation
from ocp.methods import intuitive, pointwise
from ocp.methods.solution import measures, task_error
from ocp.model.poses import criterion
from ocp.task.planner import plan


@pytest.fixture(scope="module")
def default(scenario):
    traj = plan(scenario)
    return traj, pointwise.solve(traj, scenario)


def test_converges_with_task_error_below_1e8(default, scenario):
    traj, sol = default
    assert sol.ok and sol.status == "converged"
    err = task_error(sol.Q, traj.X, sol.branch, scenario.robot.params())
    assert err.max() < 1e-8


def test_payload_case_converges(payload_scenario):
    traj = plan(payload_scenario)
    sol = pointwise.solve(traj, payload_scenario)
    assert sol.ok
    assert task_error(sol.Q, traj.X, sol.branch, payload_scenario.robot.params()).max() < 1e-8


def test_c_and_python_driven_engines_agree(short_scenario):
    traj = plan(short_scenario)
    a = pointwise.iterate(traj, short_scenario, engine="c")
    b = pointwise.iterate(traj, short_scenario, engine="casadi")
    np.testing.assert_allclose(a.Q, b.Q, atol=1e-10)
    assert a.info["iterations"] == b.info["iterations"]


def test_each_sample_is_a_stationary_point(default, scenario):
    """At convergence the criterion's derivative along the self-motion (d2) vanishes: checked by
    central differences through the IGM, independent of the iteration's gradient."""
    from ocp.model.poses import poses

    traj, sol = default
    p = scenario.robot.params()
    k = np.arange(0, traj.samples, 37)
    h = 1e-6
    up = criterion(poses(traj.X[:, k], sol.d2[k] + h, sol.branch, p)[0], traj.F[:, k], p)
    down = criterion(poses(traj.X[:, k], sol.d2[k] - h, sol.branch, p)[0], traj.F[:, k], p)
    slope = (up - down) / (2 * h)
    assert np.abs(slope).max() < 1e-3  # N^2 m^2 per m; the criterion itself is 5..70


def test_no_perturbation_beats_the_optimum(default, scenario):
    traj, sol = default
    res = validation.perturbation(traj, sol, scenario)
    assert res["samples_beaten"] == 0
    assert res["samples"] == traj.samples and res["draws_per_sample"] == 100


def test_perturbation_detects_a_non_optimum(default, scenario):
    """The check is not vacuous: shift d2 by 2 cm and perturbations win almost everywhere."""
    traj, sol = default
    from dataclasses import replace

    from ocp.model.poses import poses

    shifted = poses(traj.X, sol.d2 + 0.02, sol.branch, scenario.robot.params())[0]
    res = validation.perturbation(traj, replace(sol, Q=shifted), scenario)
    assert res["samples_beaten"] > 0.9 * traj.samples


def test_certificate_on_its_branch(default, scenario):
    traj, sol = default
    cert = validation.certificate(traj, sol, scenario)
    assert cert["same_branch"]["local_only_samples"] == 0
    assert cert["all_branches"]["objective_global"] <= cert["same_branch"]["objective_global"]


def test_intuitive_is_worse(default, scenario):
    traj, sol = default
    it = intuitive.solve(traj, scenario)
    np.testing.assert_allclose(it.d2, np.hypot(traj.X[0], traj.X[1]))
    assert measures(it, traj, scenario)["objective"] > measures(sol, traj, scenario)["objective"]


def test_optimum_jumps_at_contact_switches(default, scenario):
    traj, sol = default
    jumps = validation.switch_jumps(traj, sol)
    assert jumps["largest_step_at_switch_m"] > 5 * jumps["largest_step_elsewhere_m"]
    m = measures(sol, traj, scenario)
    assert m["d2_max_speed"] > scenario.limits.d2_speed
    assert not m["within_limits"]


def test_static_and_dynamic_torques_agree_away_from_switches(default, scenario):
    traj, sol = default
    res = validation.static_vs_dynamic(traj, sol, scenario)
    assert res["largest_difference_away_from_switches_Nm"] < 0.05 * res["largest_static_torque_Nm"]
    assert res["largest_difference_Nm"] > res["largest_difference_away_from_switches_Nm"]


def test_start_pose_knows_reachability_alone(root):
    """Where the intuitive d2 does not reach the first sample, the iteration starts in the middle
    of the stroke's first reaching interval: the same pose whatever limits the scenario adds
    (the iteration knows none of them), and one that reaches."""
    from ocp.base.scenario import load
    from ocp.model.poses import poses

    far = ["robot.L1=1.3", "penetrations.cx=[1.416, 0.708]", "penetrations.cy=[0.0, 0.0]"]
    bare = load(root / "environment.toml", far)
    traj = plan(bare)
    branch = (1, 2)
    p = bare.robot.params()
    _, c4 = poses(traj.X[:, 0], np.array(float(np.hypot(*traj.X[:2, 0]))), branch, p)
    assert abs(c4) > 1  # the intuitive d2 does not reach: the interval decides
    q0 = pointwise.start_pose(traj, bare, branch)
    for extra in (["limits.tau4_max=5"], ["limits.head_clearance=0.08"],
                  ["limits.theta4=[-0.5, 0.5]"]):
        limited = load(root / "environment.toml", [*far, *extra])
        np.testing.assert_array_equal(pointwise.start_pose(traj, limited, branch), q0)
    _, c4 = poses(traj.X[:, 0], np.array(q0[1]), branch, p)
    assert abs(c4) <= 1
