"""The whole-trajectory OCP: feasibility on every sample, optimality against independent bounds,
failures reported as failures."""

from __future__ import annotations

import json
import re
from dataclasses import replace

import numpy as np
import pytest
from conftest import SHORT

from ocp import cli
from ocp.analysis.optimum import bound_constraints, global_minimum
from ocp.base.scenario import load
from ocp.methods import optimal, pointwise
from ocp.methods.optimal import branches
from ocp.methods.optimal import solvers as solver
from ocp.methods.optimal.guess import initial_guess
from ocp.methods.problem import statement
from ocp.methods.solution import measures, objective
from ocp.model.poses import criterion, poses, torques
from ocp.task.planner import plan


@pytest.fixture(scope="module")
def short(short_scenario):
    traj = plan(short_scenario)
    return traj, optimal.solve(traj, short_scenario)


def test_feasible_on_every_sample(short, short_scenario):
    """Checked here from the samples, independent of the solver's own check."""
    traj, sol = short
    lim = short_scenario.limits
    assert sol.ok, sol.status
    d2 = sol.Q[1]
    assert lim.d2[0] <= d2.min() and d2.max() <= lim.d2[1]
    assert np.abs(np.diff(d2)).max() / traj.dt <= lim.d2_speed
    assert np.abs(np.diff(d2, 2)).max() / traj.dt**2 <= lim.d2_accel
    for j, (a, b) in lim.joint_ranges().items():
        assert a <= sol.Q[j - 1].min() and sol.Q[j - 1].max() <= b
    Q, c4 = poses(traj.X, d2, sol.branch, short_scenario.robot.params())
    assert np.abs(c4).max() <= 1 - short_scenario.ocp.reach_margin
    np.testing.assert_allclose(Q, sol.Q, atol=0)


def test_between_lower_bound_and_pointwise(short, short_scenario):
    """Above the per-sample lower bound, and within 1e-4 of the report's pointwise optimum,
    which keeps no rate limit (2.1e-5 above it here: the rates and the smoothness)."""
    traj, sol = short
    p = short_scenario.robot.params()
    J = objective(traj.t, torques(sol.Q, traj.F, p))
    opt = global_minimum(bound_constraints(short_scenario), traj.X, traj.F)
    bound = np.trapezoid(opt.cost, traj.t)
    pw = pointwise.solve(traj, short_scenario)
    J_pw = objective(traj.t, torques(pw.Q, traj.F, p))
    assert bound <= J <= (1 + 1e-4) * J_pw


LOOSE = [*SHORT, "limits.d2_speed=100.0", "limits.d2_accel=1e6", "ocp.smoothness=0.0",
         "ocp.branch=[1, 1]"]


def test_loose_limits_recover_the_pointwise_optimum(root):
    """With the rate limits out of the way and no smoothness, the per-sample transcription is the
    per-sample problem: it must find the optimum found independently by the report's iteration."""
    sc = load(root / "environment.toml", [*LOOSE, "ocp.transcription='samples'"])
    traj = plan(sc)
    sol = optimal.solve(traj, sc)
    pw = pointwise.solve(traj, sc)
    assert sol.ok, sol.status
    p = sc.robot.params()
    np.testing.assert_allclose(criterion(sol.Q, traj.F, p), criterion(pw.Q, traj.F, p),
                               rtol=1e-6, atol=1e-6)


def test_loose_limits_spline_is_close_to_the_pointwise_optimum(root):
    """A spline with 0.1 s knots cannot jump within a sample as the pointwise optimum does at
    contact switches; its objective must still be within 0.1 % of it."""
    sc = load(root / "environment.toml", LOOSE)
    traj = plan(sc)
    sol = optimal.solve(traj, sc)
    pw = pointwise.solve(traj, sc)
    assert sol.ok, sol.status
    p = sc.robot.params()
    J, J_pw = (objective(traj.t, torques(s.Q, traj.F, p)) for s in (sol, pw))
    assert J_pw <= J * (1 + 1e-9)
    assert J <= 1.001 * J_pw


def test_transcriptions_agree(root):
    """The spline (0.1 s knots) and the samples transcription (one d2 per sample, IPOPT) of
    the same problem reach objectives within 1e-6 (8.8e-9 apart here)."""
    sc = load(root / "environment.toml", [*SHORT, "ocp.branch=[1, 1]",
                                          "ocp.transcription='spline'"])
    traj = plan(sc)
    sol = optimal.solve(traj, sc)
    assert sol.ok, sol.status
    ref = load(root / "environment.toml", [*SHORT, "ocp.branch=[1, 1]",
                                           "ocp.transcription='samples'"])
    J_ref = objective(traj.t, torques(optimal.solve(traj, ref).Q, traj.F, ref.robot.params()))
    J = objective(traj.t, torques(sol.Q, traj.F, sc.robot.params()))
    assert J == pytest.approx(J_ref, rel=1e-6)


def test_auto_reports_every_branch(short):
    _, sol = short
    assert set(sol.info["branches"]) == {"11", "12", "21", "22"}
    best = min((v["objective"], k) for k, v in sol.info["branches"].items() if v["ok"])
    assert best[1] == f"{sol.branch[0]}{sol.branch[1]}"


@pytest.mark.parametrize("overrides", [[], ["robot.payload_mass=3"]])
def test_pruning_keeps_the_best_branch(root, overrides):
    """Solving every branch (no pruning) picks the same branch and objective as auto. Pruning is
    safe if no branch's DP estimate lies more than the margin above its own optimum (being below
    is the safe side); checked here with half the margin."""
    sc = load(root / "environment.toml", [*SHORT, *overrides])
    traj = plan(sc)
    pruned = optimal.solve(traj, sc)
    full = branches.solve_branches(traj, sc, True, np.inf)
    assert pruned.ok and full.ok
    assert pruned.branch == full.branch
    np.testing.assert_array_equal(pruned.Q, full.Q)
    for v in full.info["branches"].values():
        if v["ok"]:
            assert v["dp_estimate"] <= (1 + branches.PRUNE_MARGIN / 2) * v["objective"]


@pytest.mark.parametrize("failing, margin, answered", [((1, 1), branches.PRUNE_MARGIN, False),
                                                      ((1, 2), np.inf, True)])
def test_a_branch_that_fails_below_the_best_objective_leaves_no_answer(
        root, monkeypatch, failing, margin, answered):
    """A solver failing on a branch whose DP estimate is below the best objective found means
    the best solved branch is not shown the optimum over the branches: no answer, the reason
    named, that branch's trajectory kept as the last iterate. A branch failing above it (here
    [1, 2], solved because nothing is pruned) changes nothing."""
    sc = load(root / "environment.toml", SHORT)
    traj = plan(sc)
    real = branches.solve_branch

    def solve_branch(traj, scenario, b, *a, **k):
        if b == failing:
            return branches._failed(b, traj, "interior line search failed", 0.0)
        return real(traj, scenario, b, *a, **k)

    monkeypatch.setattr(branches, "solve_branch", solve_branch)
    sol = branches.solve_branches(traj, sc, True, margin)
    entries = sol.info["branches"]
    assert entries[f"{failing[0]}{failing[1]}"]["status"] == "interior line search failed"
    assert sol.ok is answered
    if answered:
        assert sol.branch == (1, 1)
    else:
        assert sol.branch == (1, 2) and np.isfinite(sol.Q).all()
        est = entries["11"]["dp_estimate"]
        assert est < entries["12"]["objective"]
        assert sol.status.startswith("no optimum over the branches: branch [1, 1] is not "
                                     "solved (interior line search failed) and its DP "
                                     f"estimate {est:.4g} is below the objective")
        m = measures(sol, traj, sc)
        assert "objective" not in m and m["last_iterate"]["objective"] > 0


@pytest.mark.slow
@pytest.mark.parametrize("overrides", [[], ["robot.payload_mass=3"], ["robot.L1=1.15"],
                                       ["robot.L1=1.5"]])
def test_estimates_stay_within_half_the_prune_margin(root, overrides):
    """On the whole default inspection, with no branch pruned: each solved branch's DP
    estimate within half the prune margin of its optimum, on either side."""
    sc = load(root / "environment.toml", overrides)
    full = branches.solve_branches(plan(sc), sc, True, np.inf)
    solved = [v for v in full.info["branches"].values() if v["ok"]]
    assert solved
    for v in solved:
        assert abs(v["dp_estimate"] / v["objective"] - 1) <= branches.PRUNE_MARGIN / 2


@pytest.mark.parametrize(("name", "options", "status"), [
    ("ipopt", {"ipopt.max_iter": 2}, "Maximum_Iterations_Exceeded"),
    ("interior", {"interior.max_iter": 2}, "maximum iterations"),
])
def test_solver_failure_is_not_an_answer(short_scenario, name, options, status):
    traj = plan(short_scenario)
    prob = statement(traj, short_scenario, (1, 1))
    sol = solver.solve(prob, initial_guess(prob).d2, options, solver=name)
    assert not sol.ok
    # the worst constraint named with its violation, or, where the last iterate violates none,
    # said so (as after two steps from a valid guess here) with the closest one
    assert status in sol.status
    assert re.search(r"; (worst constraint \w+ at t = [0-9.]+ s, .*, violated by \S+|no "
                     r"constraint is violated at its last iterate \(the closest: \w+ at t = "
                     r"[0-9.]+ s, )", sol.status), sol.status
    assert sol.info["solver"] == name


def test_stroke_too_short_fails_with_exit_1(root, tmp_path, capsys):
    out = tmp_path / "out"
    args = ["solve", str(root / "environment.toml"), "--out", str(out), "--quiet",
            "--no-figures", "--method", "ocp", "--set", "limits.d2=[0.0, 0.3]"]
    assert cli.main(args) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "ocp: no feasible branch" in err[0] and "penetration 2" in err[0]
    assert "on a 0.5 mm grid" in err[0]   # the claim's resolution: the DP's second grid
    s = json.loads((out / "summary.json").read_text())
    assert s["methods"]["ocp"]["ok"] is False
    assert not (out / "trajectory_ocp.csv").exists()


def test_speed_limit_too_low_is_infeasible(root):
    """Penetrations 0 and 9 share no valid d2: the axis must travel, and at 0.1 mm/s cannot."""
    sc = load(root / "environment.toml", ["penetrations.cx=[0.472, 1.416]",
                                          "penetrations.cy=[0.0, 0.0]", "limits.d2_speed=1e-4"])
    sol = optimal.solve(plan(sc), sc)
    assert not sol.ok
    assert "within d2_speed = 0.0001 m/s" in sol.status


SLOW_AXIS = [*SHORT, "limits.d2_speed=0.02"]


@pytest.mark.parametrize("transcription", ["spline", "samples"])
def test_rate_limits_bind_and_hold(root, transcription):
    """With a slow axis both rate limits are active: the largest speed and acceleration on the
    samples sit at their limits (within 0.1 %) and never above them."""
    sc = load(root / "environment.toml", [*SLOW_AXIS, f"ocp.transcription='{transcription}'"])
    traj = plan(sc)
    sol = optimal.solve(traj, sc)
    assert sol.ok, sol.status
    lim = sc.limits
    v = np.abs(np.diff(sol.d2)).max() / traj.dt
    a = np.abs(np.diff(sol.d2, 2)).max() / traj.dt**2
    assert 0.999 * lim.d2_speed <= v <= lim.d2_speed
    assert 0.999 * lim.d2_accel <= a <= lim.d2_accel


def test_loosened_rate_rows_are_caught_by_the_check(root, monkeypatch):
    """Rate rows ten times too loose in the NLP give a trajectory past the limits, which the
    check on every sample refuses: the limits are enforced, not only reported."""
    from ocp.methods.optimal import nlp

    monkeypatch.setattr(nlp, "RATE_TIGHTENING", -9.0)
    sc = load(root / "environment.toml", SLOW_AXIS)
    sol = optimal.solve(plan(sc), sc)
    assert not sol.ok
    assert "check on every sample fails" in sol.status and "d2_speed" in sol.status


def test_the_answer_does_not_depend_on_the_thread_count(scenario, monkeypatch):
    """The default scenario's samples split into ocp.base.parallel's chunks: one thread and two
    give the same d2 bit for bit, and the same iterations."""
    from ocp.base import parallel

    traj = plan(scenario)
    runs = {}
    for threads in ("1", "2"):
        monkeypatch.setenv(parallel.ENV, threads)
        runs[threads] = optimal.solve(traj, scenario)
    one, two = runs["1"], runs["2"]
    assert one.ok and two.ok and one.branch == two.branch
    assert traj.samples >= parallel.MIN_SAMPLES  # the chunks were used
    np.testing.assert_array_equal(one.d2, two.d2)
    assert one.info["nlp_iterations"] == two.info["nlp_iterations"]


def test_a_solver_failure_is_not_called_infeasible(short, short_scenario, monkeypatch):
    """Where a solver fails on every branch it is asked to solve, the OCP reports that no
    branch was solved, each branch with its reason: "no feasible branch" is a claim about the
    problem, which only the branches proven infeasible make."""
    traj, _ = short
    real = solver.solve

    def failing(*args, **kwargs):
        sol = real(*args, **kwargs)
        return replace(sol, ok=False, status="interior maximum iterations")

    monkeypatch.setattr(solver, "solve", failing)
    sol = optimal.solve(traj, short_scenario)
    assert not sol.ok and sol.status.startswith("no branch solved (")
    assert "interior maximum iterations" in sol.status and "infeasible" in sol.status


def test_a_nan_in_d2_fails_the_check(short, short_scenario):
    """A NaN is no answer: every constraint it touches fails, at its sample (before, the NaN
    maxima compared false and the check passed)."""
    traj, sol = short
    prob = statement(traj, short_scenario, sol.branch)
    assert prob.check(sol.d2) == []
    d2 = sol.d2.copy()
    d2[57] = np.nan
    failed = {v.group: v for v in prob.check(d2)}
    assert set(failed) >= {"stroke", "d2_speed", "d2_accel", "reach"}
    assert failed["stroke"].sample == 57 and failed["reach"].sample == 57


def _J(traj, sc, sol) -> float:
    return objective(traj.t, torques(sol.Q, traj.F, sc.robot.params()))


def test_a_valid_interval_narrower_than_the_dp_grid_is_found(root):
    """A tau4 rating of 4.5 N m leaves a valid interval of about 6.7 mm at t = 64.8 s
    (penetration 9), which the DP's first grid (1 cm) misses: the second, FINE_STEP grid finds
    it, and the OCP solves the problem it had called infeasible. Its optimum is the one with
    the stroke cut to [0, 1.485] m, which puts a grid point inside that interval."""
    from ocp.methods.optimal.guess import STAGE_SPACING, _grid, stage_costs

    sc = load(root / "environment.toml", ["limits.tau4_max=4.5"])
    traj = plan(sc)
    prob = statement(traj, sc, (1, 1))
    stride = round(STAGE_SPACING / traj.dt)
    k = np.unique(np.r_[np.arange(0, traj.samples, stride), traj.samples - 1])
    assert stage_costs(prob, k, _grid(prob, stride * traj.dt))[1] >= 0   # the first grid misses
    sol = optimal.solve(traj, sc)
    assert sol.ok, sol.status
    cut = load(root / "environment.toml", ["limits.tau4_max=4.5", "limits.d2=[0.0, 1.485]"])
    ref = optimal.solve(traj, cut)
    assert ref.ok, ref.status
    assert _J(traj, sc, sol) == pytest.approx(_J(traj, cut, ref), rel=1e-6)


def test_a_path_across_a_gap_between_stages_is_guessed_again(root):
    """With the clearance and d2_speed = 0.5 m/s the DP path, straight between its 0.2 s
    stages, crosses a gap between valid intervals (t = 63.3 s) that the repair's two grid steps
    cannot bridge: the DP again with a stage at every sample solves it, at an objective no
    worse than under the tighter default speed limit, whose problem is a restriction of it."""
    from ocp.methods.problem import GuessError

    fast = load(root / "environment.toml", ["limits.head_clearance=0.08",
                                             "limits.d2_speed=0.5"])
    traj = plan(fast)
    with pytest.raises(GuessError, match="near the DP path"):
        _ = initial_guess(statement(traj, fast, (1, 1))).d2
    sol = optimal.solve(traj, fast)
    assert sol.ok, sol.status
    slow = load(root / "environment.toml", ["limits.head_clearance=0.08"])
    ref = optimal.solve(traj, slow)
    assert ref.ok and slow.limits.d2_speed < fast.limits.d2_speed
    assert _J(traj, fast, sol) <= _J(traj, slow, ref) * (1 + 1e-9)


def test_a_guess_that_cannot_be_made_valid_is_not_called_infeasible(short, short_scenario,
                                                                   monkeypatch):
    """Where neither DP path can be made valid, the branch is reported as not solved (a
    claim about the guess): the OCP says no branch was solved, not that none is feasible."""
    from ocp.methods.optimal import guess
    from ocp.methods.problem import GuessError

    def refuse(*args, **kwargs):
        raise GuessError("no valid d2 near the DP path (in the test)")

    monkeypatch.setattr(guess, "moved", refuse)
    monkeypatch.setattr(solver, "solve", lambda prob, d2, **kw: kw["repair"](d2, np.array([0])))
    traj, _ = short
    sol = optimal.solve(traj, short_scenario)
    assert not sol.ok and sol.status.startswith("no branch solved (")
    assert "not solved: no valid d2 near the DP path (in the test)" in sol.status


def test_narrow_intervals_at_many_stages_are_passed(root):
    """A 4.2 N m tau4 rating with d2_speed = 0.5 m/s leaves valid d2 narrower than the DP's
    first grid at several stages (penetration 9): each is searched alone on the fine grid and
    the DP passes through them; the OCP meets every limit, at an objective no lower than under
    the looser 4.5 N m rating, whose problem is a relaxation of it (the whole fine DP at every
    sample had taken 5.5 s and 0.4 GB here and found no path)."""
    tight = load(root / "environment.toml", ["limits.tau4_max=4.2", "limits.d2_speed=0.5"])
    loose = load(root / "environment.toml", ["limits.tau4_max=4.5", "limits.d2_speed=0.5"])
    traj = plan(tight)
    sol, ref = optimal.solve(traj, tight), optimal.solve(traj, loose)
    assert sol.ok and ref.ok, (sol.status, ref.status)
    assert _J(traj, tight, sol) >= _J(traj, loose, ref) * (1 - 1e-9)


@pytest.mark.parametrize("branch", [(3, 3), (1, 3), (1, 0), (1, -1), (True, 1), (1,)])
def test_a_branch_that_is_none_of_the_four_is_refused_by_the_statement(short_scenario,
                                                                         branch):
    """At once, naming the four: the C searches would refuse it much later, with their
    arguments in a row."""
    traj = plan(short_scenario)
    with pytest.raises(ValueError, match=r"expected one of \[\(1, 1\), \(1, 2\), \(2, 1\)"):
        statement(traj, short_scenario, branch)
    assert statement(traj, short_scenario, (2, 1)).per_sample.branch == (2, 1)


@pytest.mark.parametrize("guess, spacing, message", [
    ("short", 0.1, r"shape \(\d+,\), got \(10,\)"),
    ("column", 0.1, r"shape \(\d+,\), got \(\d+, 1\)"),
    ("scalar", 0.1, r"got \(\)"),
    ("path", 0.0, r"knot_spacing 0.0 s: outside \[0.001, 10\] s"),
    ("path", 1e9, r"knot_spacing 1000000000.0 s: outside"),
    ("path", float("nan"), r"knot_spacing nan s: outside"),
])
def test_a_guess_or_knot_spacing_a_solve_cannot_take_is_named(short_scenario, guess, spacing,
                                                                message):
    """Through the Python API: one ValueError naming the argument, before any work (a guess of
    the wrong shape had blamed the task's arrays, or indexed past them)."""
    traj = plan(short_scenario)
    prob = statement(traj, short_scenario, (1, 1))
    g = initial_guess(prob)
    d2 = {"short": np.zeros(10), "column": g.path[:, None], "scalar": 0.4, "path": g.path}[guess]
    with pytest.raises(ValueError, match=message):
        solver.solve(prob, d2, knot_spacing=spacing, repair=g.repaired)
