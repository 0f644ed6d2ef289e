"""`headscan points`: every penetration reported, reachable by default, optimum certified."""

from __future__ import annotations

import json

import numpy as np
import pytest
from reference import valid_pose

from ocp import cli
from ocp.base.scenario import BRANCHES
from ocp.model.functions import function


@pytest.fixture(scope="module")
def report(root):
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert cli.main(["points", str(root / "environment.toml"), "--json"]) == 0
    return json.loads(buf.getvalue())


def test_every_penetration_reachable(report, scenario):
    assert [r["index"] for r in report] == list(range(len(scenario.penetrations.cx)))
    assert all(r["status"] == "ok" and r["reachable"] for r in report)


def test_surface_points_and_normals(report, scenario):
    h = scenario.head
    for r in report:
        x, y, z = r["C"]
        assert (x**2 + y**2) / h.a**2 + (z - h.d) ** 2 / h.b**2 == pytest.approx(1, abs=1e-12)
        n = np.array(r["normal"])
        grad = np.array([x / h.a**2, y / h.a**2, (z - h.d) / h.b**2])
        np.testing.assert_allclose(n, grad / np.linalg.norm(grad), atol=1e-12)
        assert r["alpha"] == pytest.approx(np.arccos(n[2]), abs=1e-12)


def brute_force(X, F, scenario, n=20001):
    """Independent of ocp.poses: a dense grid through the CasADi path, limits checked here."""
    lim = scenario.limits
    p = scenario.robot.params()
    d2 = np.linspace(*lim.d2, n)
    igm = function("igm").map(n)
    crit = function("criterion").map(n)
    best = (np.inf, None, None)
    for i, j in BRANCHES:
        Q = np.array(igm(np.tile(X, (n, 1)).T, d2, 1 if i == 1 else -1, 1 if j == 1 else -1, p))
        ok = np.abs(Q[5]) <= 1
        for k, rng in ((2, lim.theta3), (3, lim.theta4), (4, lim.theta5)):
            ok &= (Q[k] >= rng[0]) & (Q[k] <= rng[1])
        c = np.array(crit(Q[:5], np.tile(F, (n, 1)).T, p)).ravel()
        c[~ok] = np.inf
        k = int(np.argmin(c))
        if c[k] < best[0]:
            best = (c[k], d2[k], [i, j])
    return best


def test_optimum_is_global(report, scenario):
    for r in report:
        X = np.array([*r["C"], r["alpha"]])
        F = -scenario.task.force * np.array(r["axis"])
        cost, d2, branch = brute_force(X, F, scenario)
        opt = r["optimum"]
        assert opt["cost"] <= cost + 1e-9, (r["index"], opt, cost, d2, branch)
        assert opt["cost"] == pytest.approx(cost, rel=1e-6)
        # The intuitive choice (eq. 29) is never better than the optimum.
        if r["intuitive"]:
            assert r["intuitive"]["d2"] == pytest.approx(np.hypot(*r["C"][:2]))
            assert r["intuitive"]["cost"] >= opt["cost"]


def test_reachable_intervals_are_tight(report, scenario):
    p = scenario.robot.params()
    for r in report:
        X = np.array([*r["C"], r["alpha"]])
        for e in r["reachable"]:
            lo, hi = e["d2"]
            b = tuple(e["branch"])
            inside = np.linspace(lo, hi, 50)
            assert valid_pose(X[:, None], inside, b, p, scenario.limits, 1.0)[1].all()
            for edge, step in ((lo, -1e-6), (hi, 1e-6)):
                if scenario.limits.d2[0] < edge + step < scenario.limits.d2[1]:
                    assert not valid_pose(X, np.array(edge + step), b, p, scenario.limits,
                                          1.0)[1]


def test_reachable_intervals_cover_every_valid_d2(report, scenario):
    """A dense scan of the stroke (2999 points, off any grid of the search): every valid d2 of
    every branch lies in one of that branch's reported intervals."""
    p = scenario.robot.params()
    grid = np.linspace(*scenario.limits.d2, 2999)
    for r in report:
        X = np.array([*r["C"], r["alpha"]])
        for b in BRANCHES:
            valid = valid_pose(X[:, None], grid, b, p, scenario.limits, 1.0)[1]
            spans = [e["d2"] for e in r["reachable"] if tuple(e["branch"]) == b]
            covered = np.zeros(grid.size, bool)
            for lo, hi in spans:
                covered |= (grid >= lo - 1e-9) & (grid <= hi + 1e-9)
            assert not (valid & ~covered).any(), (r["index"] if "index" in r else r["C"], b,
                                                  grid[valid & ~covered][:3])


def test_tangent_axis_makes_the_first_penetrations_unreachable(root, capsys):
    """Eq. 14 as printed (tangent) puts the wrist above the surface: with L1 = 1.2 the inner
    penetrations cannot be reached; they are reported, not dropped."""
    assert cli.main(["points", str(root / "environment.toml"), "--json",
                     "--set", "task.probe_axis='tangent'"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert len(rep) == 15
    assert rep[0]["status"] == "unreachable" and rep[0]["optimum"] is None
    assert rep[0]["alpha"] > np.pi / 2
    assert "no d2 in the stroke reaches C" in rep[0]["reason"]


@pytest.mark.parametrize(("limits", "named"), [
    # a flatter head (b = 0.4 m): no d2 keeps the arm 9 cm from it
    (["head.b=0.4", "limits.head_clearance=0.09"], "head clearance"),
    (["limits.theta4=[2.9, 3.0]"], "joint ranges")])
def test_an_unreachable_penetration_names_the_limit_that_excludes_it(root, capsys, limits,
                                                                     named):
    """Where C is reachable but one limit excludes every d2 that reaches it, the reason names
    that limit, not the reach; without the limit the same penetration is ok."""
    sets = [a for limit in limits for a in ("--set", limit)]
    assert cli.main(["points", str(root / "environment.toml"), "--json", *sets]) == 0
    rep = json.loads(capsys.readouterr().out)
    out = [r for r in rep if r["status"] == "unreachable"]
    assert out
    for r in out:
        assert r["reason"].startswith("C is reachable in the stroke") and named in r["reason"]


def test_table_output(root, capsys):
    assert cli.main(["points", str(root / "environment.toml")]) == 0
    out = capsys.readouterr().out.splitlines()
    # a header of two lines, the 15 penetrations, and the note on penetration 9's '-': its
    # intuitive d2 is in no reachable interval; every interval shown (9 has four)
    assert len(out) == 2 + 15 + 1
    assert "optimum" in out[0]
    assert out[-1].startswith("intuitive '-': ")
    nine = next(line for line in out[2:] if line.split()[0] == "9")
    assert nine.count(":[") == 4 and "..." not in nine
