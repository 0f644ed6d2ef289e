"""The planner: profile bounds, dwell lengths, straight lines, the head's symmetry, and the
sizes and dwells it refuses."""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ocp import cli
from ocp.base.scenario import MAX_SAMPLES, load
from ocp.task import planner
from ocp.task.head import penetrations, sector_points
from ocp.task.planner import PlanningError, plan, trapezoid


@pytest.fixture(scope="module")
def traj(scenario):
    return plan(scenario)


@settings(max_examples=200, deadline=None)
@given(st.floats(1e-4, 3.0), st.floats(0.01, 1.0), st.floats(0.01, 2.0))
def test_profile_is_bounded_and_covers_the_line(L, v_max, a_max):
    prof = trapezoid(L, v_max, a_max)
    tau = np.linspace(0, prof.duration, 2001)
    s, v, a = prof.sample(tau)
    assert np.all(v <= v_max * (1 + 1e-12)) and np.all(np.abs(a) <= a_max * (1 + 1e-12))
    assert s[0] == 0 and s[-1] == pytest.approx(L, rel=1e-12)
    assert v[-1] == pytest.approx(0, abs=1e-9 * v_max)
    # Rest to rest in minimum time: bang-coast-bang.
    t_min = 2 * np.sqrt(L / a_max) if L < v_max**2 / a_max else L / v_max + v_max / a_max
    assert prof.duration == pytest.approx(t_min, rel=1e-12)
    assert np.all(np.diff(s) >= -1e-15)


def test_speeds_and_accelerations_within_bounds(traj, scenario):
    v = np.linalg.norm(traj.Xdot[:3], axis=0)
    a = np.linalg.norm(traj.Xddot[:3], axis=0)
    assert v.max() <= scenario.task.v_max * (1 + 1e-12)
    assert a.max() <= scenario.task.a_max * (1 + 1e-12)
    assert v.max() == pytest.approx(scenario.task.v_max)  # long moves reach the cruise speed


def test_rates_are_derivatives_of_positions(traj):
    """Xdot and Xddot against central differences of the sampled X (alpha included)."""
    dt = traj.dt
    fd = (traj.X[:, 2:] - traj.X[:, :-2]) / (2 * dt)
    mid = traj.Xdot[:, 1:-1]
    # Where the acceleration switches the difference is only first-order accurate.
    assert np.abs(fd - mid).max() <= 0.5 * 0.1 * dt + 1e-12
    fdd = (traj.Xdot[:, 2:] - traj.Xdot[:, :-2]) / (2 * dt)
    smooth = np.all(np.abs(traj.Xddot[:, 2:] - traj.Xddot[:, :-2]) < 1e-12, axis=0)
    np.testing.assert_allclose(fdd[:, smooth], traj.Xddot[:, 1:-1][:, smooth], atol=1e-9)


def test_dwells(traj, scenario):
    dt, dwell = traj.dt, scenario.task.dwell
    assert len(traj.dwells) == len(traj.points)
    edges = np.flatnonzero(np.diff(np.r_[0, traj.contact.astype(int), 0]))
    runs = (edges[1::2] - edges[::2]) * dt
    assert len(runs) == len(traj.points)
    assert np.all(np.abs(runs - dwell) <= dt + 1e-9)
    for (on, off, k), a, b in zip(traj.dwells, edges[::2], edges[1::2], strict=True):
        assert off - on == pytest.approx(dwell)
        assert np.all(traj.X[:, a:b] == traj.points[k].X[:, None])
        assert np.all(traj.F[:, a:b] == -scenario.task.force * traj.points[k].axis[:, None])
        assert np.linalg.norm(traj.F[:, a:b], axis=0) == pytest.approx(scenario.task.force)
    assert np.all(traj.F[:, ~traj.contact] == 0)
    assert np.all(traj.Xdot[:, traj.contact] == 0)


def test_moves_are_straight_with_alpha_in_step(traj):
    for k in range(len(traj.points) - 1):
        sel = (~traj.contact) & (traj.penetration == k + 1)
        a, b = traj.points[k].X, traj.points[k + 1].X
        frac = (traj.X[:3, sel] - a[:3, None]).T @ (b[:3] - a[:3]) / np.sum((b[:3] - a[:3]) ** 2)
        np.testing.assert_allclose(traj.X[:, sel], a[:, None] + np.outer(b - a, frac), atol=1e-12)


def test_total_duration(traj, scenario):
    moves = sum(trapezoid(float(np.linalg.norm(b.C - a.C)), scenario.task.v_max,
                          scenario.task.a_max).duration
                for a, b in zip(traj.points[:-1], traj.points[1:], strict=True))
    total = moves + len(traj.points) * scenario.task.dwell
    assert traj.duration == pytest.approx(np.floor(total / traj.dt + 1e-9) * traj.dt)


def test_full_head_is_the_sector_rotated(root, scenario):
    full = load(root / "environment.toml", ["penetrations.full_head=true"])
    pts = sector_points(full)
    n = len(scenario.penetrations.cx)
    assert len(pts) == full.penetrations.sectors * n == 90
    base = np.column_stack([scenario.penetrations.cx, scenario.penetrations.cy])
    for k in range(full.penetrations.sectors):
        a = 2 * np.pi * k / full.penetrations.sectors
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        np.testing.assert_allclose(pts[k * n:(k + 1) * n], base @ R.T, atol=1e-12)
    pens = penetrations(full)
    alphas = np.array([p.alpha for p in pens]).reshape(6, n)
    np.testing.assert_allclose(alphas, alphas[[0] * 6], atol=1e-12)


def test_sector_border_duplicates_are_removed(root):
    # (1, 0) and its copy 60 deg on, given also as a point of the sector: one of them goes.
    c60 = (float(np.cos(np.pi / 3)), float(np.sin(np.pi / 3)))
    sc = load(root / "environment.toml", [
        "penetrations.full_head=true", f"penetrations.cx=[1.0, 0.5, {c60[0]!r}]",
        f"penetrations.cy=[0.0, 0.3, {c60[1]!r}]"])
    pts = sector_points(sc)
    assert len(pts) == 6 * 3 - 6
    d = np.linalg.norm(pts[:, None] - pts[None], axis=2) + np.eye(len(pts))
    assert d.min() > 1e-6


def _with_task(scenario, **changes):
    """The scenario with task keys changed and not checked again (Scenario.with_changes would
    refuse a dwell below 3 dt): the planner's own checks, for a Scenario built by hand."""
    return replace(scenario, task=replace(scenario.task, **changes))


@pytest.mark.parametrize("changes", [{"dt": 3.0}, {"dwell": 0.001}, {"dt": 1.5}])
def test_every_penetration_is_inspected_or_planning_fails(scenario, changes):
    """A sampling that skips or shortens a dwell (dt = 3 s left 4 of 15 penetrations without
    contact, dwell = 1 ms all but one) is refused after planning, naming the penetration."""
    with pytest.raises(PlanningError, match=r"\[task\] dt: penetration \d+ is in contact for "
                                            r"\d+ samples .* of its [\d.]+ s dwell"):
        plan(_with_task(scenario, **changes))


@settings(max_examples=40, deadline=None)
@given(st.floats(0.005, 0.5), st.floats(0.05, 3.0))
def test_a_plan_holds_every_dwell(short_scenario, dt, dwell):
    try:
        traj = plan(_with_task(short_scenario, dt=dt, dwell=dwell))
    except PlanningError:
        assert dwell < 3 * dt  # refused only where the scenario check would refuse it too
        return
    for on, off, k in traj.dwells:
        held = traj.t[traj.contact & (traj.penetration == k)]
        assert held.size >= 2
        assert held[0] <= on + dt * (1 + 1e-6) and held[-1] >= min(off, traj.duration) - dt * 1.01


def test_samples_are_bounded(root):
    sc = load(root / "environment.toml", ["task.dt=0.0001"])
    with pytest.raises(PlanningError, match=rf"\[task\] dt: 93.7103 s of inspection at dt = "
                       rf"0.0001 s is 937103 samples, above the {MAX_SAMPLES} .*"
                       rf"\(from --set task.dt=0.0001\)$"):
        plan(sc)


def test_nlp_size_is_bounded(scenario, monkeypatch):
    n = plan(scenario).samples
    assert planner.nlp_variables(n, scenario) == 941  # the README's 941 variables
    samples = scenario.with_changes(ocp=replace(scenario.ocp, transcription="samples"))
    assert planner.nlp_variables(n, samples) == n
    monkeypatch.setattr(planner, "MAX_NLP_VARIABLES", 900)
    with pytest.raises(PlanningError, match=r"\[ocp\] knot_spacing: the OCP would have 941 "
                                            r"variables over 93.7103 s, above the 900"):
        plan(scenario)


def test_dt_above_the_duration(short_scenario):
    """The planner's own check, for a Scenario built without the file's checks (one read from
    a file or made by with_changes cannot hold the dwell with such a dt)."""
    one = replace(short_scenario.penetrations, cx=(0.472,), cy=(0.0,))
    sc = replace(short_scenario, penetrations=one, task=replace(short_scenario.task, dt=5.0))
    with pytest.raises(PlanningError, match=r"\[task\] dt: 5 s is not below the duration"):
        plan(sc)


@pytest.mark.parametrize("override, message", [
    ("task.dt=3", r"\[task\] dt: 3 s cannot hold the dwell"),
    ("task.dwell=0.001", r"\[task\] dt: 0.01 s cannot hold the dwell of 0.001 s"),
    ("task.dt=0.0001", r"is 937103 samples, above the 250000"),
])
def test_solve_refuses_with_one_line_and_writes_nothing(root, tmp_path, capsys, override,
                                                        message):
    out = tmp_path / "out"
    code = cli.main(["solve", str(root / "environment.toml"), "--out", str(out), "--quiet",
                     "--set", override])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("headscan: error: "), err
    assert re.search(message, err[0]) and f"(from --set {override})" in err[0], err
    assert not out.exists() and list(tmp_path.iterdir()) == []
