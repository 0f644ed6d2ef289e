"""A failing pointwise iteration is that method's failure, reported, never raised: a diverging gain
(pointwise.K above 2), a singular J J^T, a task that is not finite, a first sample no d2 reaches.
The Solution is not ok, its status names the cause, time and penetration, and Q is NaN from the
failed sample on; `headscan solve` still writes the summary and the methods that succeeded.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from conftest import SHORT

from ocp import cli
from ocp.base.files import json_text
from ocp.base.scenario import load
from ocp.methods import pointwise
from ocp.methods.solution import measures
from ocp.task.planner import plan


@pytest.fixture(scope="module")
def short_traj(short_scenario):
    return plan(short_scenario)


def diverging(root, K: float):
    return load(root / "environment.toml", [*SHORT, f"pointwise.K={K}"])


@pytest.mark.parametrize("K", [2.5, 50.0, 1000.0])
@pytest.mark.parametrize("engine", ["c", "casadi"])
def test_a_large_gain_is_reported_as_divergence(root, K, engine):
    scenario = diverging(root, K)
    traj = plan(scenario)
    sol = pointwise.iterate(traj, scenario, engine=engine)  # does not raise
    assert not sol.ok
    assert sol.status.startswith("diverged: ") and "t = 0.000 s, penetration 0" in sol.status
    assert f"K = {K:g}" in sol.status
    assert sol.info["failed_sample"] == 0 and np.isnan(sol.Q).all()
    entry = measures(sol, traj, scenario)
    assert entry["ok"] is False and entry["status"] == sol.status
    json.loads(json_text(entry))  # as summary.json writes it: strict JSON


def test_c_and_casadi_engines_fail_alike(root):
    scenario = diverging(root, 50.0)
    traj = plan(scenario)
    a, b = (pointwise.iterate(traj, scenario, engine=e) for e in ("c", "casadi"))
    assert a.info["failed_sample"] == b.info["failed_sample"] == 0
    # (the C step's Cholesky gives up on the huge iterate sooner than CasADi's solve)
    assert a.status.startswith("diverged: ") and b.status.startswith("diverged: ")


def test_gains_below_2_still_converge(root, short_traj):
    scenario = diverging(root, 1.5)
    sol = pointwise.solve(short_traj, scenario)
    assert sol.ok and sol.status == "converged"


def test_a_singular_jacobian_is_reported_at_its_sample(short_scenario, short_traj):
    """From sample 5 on the tip is on the table's axis (x = y = 0): theta1 moves nothing, J
    loses a rank, J J^T is singular."""
    X = short_traj.X.copy()
    X[:2, 5:] = 0.0
    traj = replace(short_traj, X=X)
    sol = pointwise.solve(traj, short_scenario)
    assert not sol.ok
    assert sol.status.startswith(f"J J^T singular at {traj.describe(5)}")
    assert np.isfinite(sol.Q[:, :5]).all() and np.isnan(sol.Q[:, 5:]).all()
    assert sol.info["failed_sample"] == 5


@pytest.mark.parametrize("engine", ["c", "casadi"])
def test_a_task_that_is_not_finite_is_named(short_scenario, short_traj, engine):
    X = short_traj.X.copy()
    X[2, 7] = np.nan
    sol = pointwise.iterate(replace(short_traj, X=X), short_scenario, engine=engine)
    assert not sol.ok
    assert sol.status == f"task or contact force not finite at {short_traj.describe(7)}"
    assert np.isnan(sol.Q[:, 7:]).all() and np.isfinite(sol.Q[:, :7]).all()


def test_an_unreachable_first_sample_is_a_failed_solution(short_scenario, short_traj):
    X = short_traj.X.copy()
    X[:, 0] = [0.5, 0.0, 10.0, 0.0]  # 10 m up: no d2 reaches it
    sol = pointwise.solve(replace(short_traj, X=X), short_scenario)
    assert not sol.ok and sol.status.startswith("unreachable: t = 0.000 s, penetration 0")
    assert np.isnan(sol.Q).all()


def test_solve_writes_the_other_methods_when_pointwise_diverges(root, tmp_path, capsys):
    out = tmp_path / "out"
    args = ["solve", str(root / "environment.toml"), "--out", str(out), "--quiet", "--no-figures",
            "--method", "intuitive,pointwise", "--set", "pointwise.K=50"]
    for s in SHORT:
        args += ["--set", s]
    assert cli.main(args) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pointwise: diverged" in err[0], err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["methods"]["pointwise"]["ok"] is False
    assert summary["methods"]["pointwise"]["status"].startswith("diverged: ")
    assert summary["methods"]["intuitive"]["ok"] is True
    assert (out / "trajectory_intuitive.csv").exists()
    assert not (out / "trajectory_pointwise.csv").exists()
