"""`headscan solve`: outputs, the objective recomputed from the CSV, atomic writes, errors."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from conftest import SHORT

from ocp import cli
from ocp.base.scenario import from_dict, load
from ocp.outputs.tables import CSV_COLUMNS, read_csv
from ocp.studies.solve import comparison_table
from ocp.task.planner import plan


@pytest.fixture(scope="module")
def solved(root, tmp_path_factory):
    out = tmp_path_factory.mktemp("solve") / "out"
    args = ["solve", str(root / "environment.toml"), "--out", str(out), "--quiet",
            "--method", "intuitive,pointwise,ocp"]
    for s in SHORT:
        args += ["--set", s]
    assert cli.main(args) == 0
    return out


def test_summary_keys(solved):
    s = json.loads((solved / "summary.json").read_text())
    for key in ("samples", "dt", "duration_s"):
        assert key in s
    for name in ("intuitive", "pointwise", "ocp"):
        m = s["methods"][name]
        for key in ("objective", "max_task_error", "d2_max_speed", "d2_max_accel",
                    "within_limits", "wall_s", "status", "branch"):
            assert key in m, (name, key)
    assert s["validation"]["perturbation"]["samples_beaten"] == 0
    assert s["methods"]["ocp"]["within_limits"] is True
    assert s["lower_bound"]["objective"] <= s["methods"]["ocp"]["objective"]


def test_summary_records_its_inputs_and_units(root, solved):
    """The effective scenario in summary.json makes the same problem again (its digest), and
    every measure whose name carries no unit has one in "units"."""
    s = json.loads((solved / "summary.json").read_text())
    sc = load(root / "environment.toml", SHORT)
    assert s["inputs"]["overrides"] == [f"--set {o}" for o in SHORT]
    assert s["inputs"]["scenario_sha256"] == sc.digest()
    assert from_dict(s["inputs"]["scenario"]).digest() == sc.digest()
    for name, m in s["methods"].items():
        for key in ("objective", "max_task_error", "d2_min", "d2_max", "d2_max_speed",
                    "d2_max_accel", "peak_over_rating"):
            assert key in m and key in s["units"], (name, key)
    assert list(s["units"]["trajectory_csv"]) == list(CSV_COLUMNS)
    assert not unitless(s, set(s["units"])), unitless(s, set(s["units"]))


#: A name that carries its unit: wall_s, spread_m, largest_difference_Nm, peak_rss_mb...
CARRIES_UNIT = re.compile(r"_(s|m|Nm|kg|mb|N|rad)$")


def unitless(node, units: set[str], path: tuple[str, ...] = ()) -> list[str]:
    """The paths of the real numbers in node whose name, and every name above it, carries no
    unit and has none in "units" (a count is a whole number; a flag a boolean)."""
    if any(CARRIES_UNIT.search(k) or k in units for k in path):
        return []
    if isinstance(node, dict):
        return [q for k, v in node.items() if k not in ("units", "inputs")
                for q in unitless(v, units, (*path, k))]
    if isinstance(node, list):
        return [q for v in node for q in unitless(v, units, path)]
    return [".".join(path)] if isinstance(node, float) else []


def test_figure_titles_name_only_the_methods_drawn():
    """A method that failed or was not run is named as such in the titles of the figures
    that would have shown it, not announced as drawn."""
    from types import SimpleNamespace

    from ocp.studies.solve import solution_figures

    sc = load(Path(__file__).parents[2] / "environment.toml", SHORT)
    traj = plan(sc)
    good = SimpleNamespace(ok=True, d2=np.zeros(traj.samples))
    on = SimpleNamespace(tau=np.zeros((3, traj.samples)),
                         least_clearance=np.zeros(traj.samples))
    cases = {
        ("intuitive", "pointwise", "ocp"): ("pointwise optimum vs intuitive", "the three"),
        ("intuitive", "ocp"): ("intuitive alone (pointwise: failed)",
                               "intuitive and ocp (pointwise: failed)"),
        ("pointwise", "ocp"): ("pointwise alone (intuitive: not run)",
                               "pointwise and ocp (intuitive: not run)"),
    }
    for shown, (pair, three) in cases.items():
        sols = {n: good for n in shown}
        if "pointwise" not in shown:
            sols["pointwise"] = SimpleNamespace(ok=False)
        titles = {name: job.args[-1] for name, job in
                  solution_figures(traj, sols, {n: on for n in shown}, sc, "case")}
        for name in ("fig10_torques_intuitive.png", "fig11_d2.png"):
            assert pair in titles[name], titles[name]
        for name in ("ocp_d2.png", "ocp_torques.png"):
            assert three in titles[name], titles[name]


def test_csv_columns_and_objective(solved):
    s = json.loads((solved / "summary.json").read_text())
    for name in ("intuitive", "pointwise", "ocp"):
        path = solved / f"trajectory_{name}.csv"
        header = path.read_text().split("\n", 1)[0].split(",")
        assert tuple(header) == CSV_COLUMNS
        c = read_csv(path)
        assert len(c["t"]) == s["samples"]
        J = np.trapezoid(c["tau3"] ** 2 + c["tau4"] ** 2 + c["tau5"] ** 2, c["t"])
        assert J == pytest.approx(s["methods"][name]["objective"], rel=1e-10)


def test_figures_written(solved):
    for name in ("fig09_perturbation.png", "fig10_torques_intuitive.png", "fig11_d2.png",
                 "fig12_static_vs_dynamic.png", "ocp_d2.png", "ocp_torques.png",
                 "ocp_criterion.png"):
        data = (solved / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_unreachable_is_a_failed_method_with_time_and_penetration(root, tmp_path, capsys):
    out = tmp_path / "out"
    args = ["solve", str(root / "environment.toml"), "--out", str(out), "--quiet",
            "--method", "intuitive", "--set", "robot.L1=0.6"]
    assert cli.main(args) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "t = 0.000 s" in err[0] and "penetration 0" in err[0] and "|c4|" in err[0]
    s = json.loads((out / "summary.json").read_text())
    assert s["methods"]["intuitive"]["ok"] is False
    assert "unreachable" in s["methods"]["intuitive"]["status"]
    assert not list(out.glob("trajectory_*.csv"))
    assert not list(tmp_path.glob(".out.*"))


def test_unknown_method(root, tmp_path, capsys):
    assert cli.main(["solve", str(root / "environment.toml"), "--out", str(tmp_path / "o"),
                     "--method", "magic"]) == 2
    assert "unknown" in capsys.readouterr().err


def test_not_converged_is_reported_not_answered(root, tmp_path, capsys):
    out = tmp_path / "out"
    args = ["solve", str(root / "environment.toml"), "--out", str(out), "--quiet",
            "--method", "pointwise", "--set", "pointwise.max_iter=2", "--no-figures"]
    for s in SHORT:
        args += ["--set", s]
    assert cli.main(args) == 1
    assert "not converged" in capsys.readouterr().err
    s = json.loads((out / "summary.json").read_text())
    entry = s["methods"]["pointwise"]
    assert entry["ok"] is False
    assert not (out / "trajectory_pointwise.csv").exists()
    # no number of the unconverged iterate stands as the method's answer, in the summary or
    # the table; its measures are kept apart, for a diagnosis
    assert "objective" not in entry and "within_limits" not in entry
    assert entry["last_iterate"]["objective"] > 0
    table = comparison_table(s, load(root / "environment.toml", SHORT))
    row = next(r for r in table.splitlines() if r.startswith("pointwise"))
    assert f"{entry['last_iterate']['objective']:.2f}" not in row and " - " in row
    # the iterations done, not the marker of a sample that did not converge (max_iter + 1)
    its = entry["iterations"]
    assert its["max"] <= 2 and its["not_converged_samples"] > 0
    assert its["total"] <= 2 * s["samples"]
    assert s["validation"]["status"].startswith("not run: the pointwise method failed")


def test_move_through_the_head_axis_is_exit_2(root, tmp_path, capsys):
    args = ["solve", str(root / "environment.toml"), "--out", str(tmp_path / "o"), "--quiet",
            "--set", "penetrations.cx=[0.5, -0.5]", "--set", "penetrations.cy=[0.0, 0.0]"]
    assert cli.main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "passes" in err[0] and "axis" in err[0]
    # the file, the keys and the overrides they came from, as every other refusal names them
    assert f"{root / 'environment.toml'}: [penetrations] cx, cy: " in err[0]
    assert "--set penetrations.cx=[0.5, -0.5]" in err[0]
    assert not (tmp_path / "o").exists()


def test_the_executable_exits_with_the_status_of_main(root):
    """`python -m ocp.cli` (cli.entry, which freezes the collector before the exit): success is
    0, bad input 2 with one line on stderr."""
    import subprocess
    import sys

    cmd = [sys.executable, "-m", "ocp.cli", "points", str(root / "environment.toml")]
    ok = subprocess.run(cmd, capture_output=True, text=True, cwd=root, check=False)
    bad = subprocess.run([*cmd, "--set", "robot.L1=-1"], capture_output=True, text=True,
                         cwd=root, check=False)
    assert ok.returncode == 0 and "reachable d2" in ok.stdout
    assert bad.returncode == 2
    assert len(bad.stderr.strip().splitlines()) == 1 and "L1" in bad.stderr


def test_a_bad_thread_count_is_refused_before_any_work(root, tmp_path, monkeypatch, capsys):
    from ocp.base import parallel

    monkeypatch.setenv(parallel.ENV, "many")
    out = tmp_path / "out"
    assert cli.main(["solve", str(root / "environment.toml"), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and parallel.ENV in err[0]
    assert not out.exists()


def test_a_method_is_outside_the_lower_bound_only_where_it_leaves_its_set(root):
    """The lower bound's reach is |c4| <= 1; the statement's has the reach margin. The intuitive
    d2 with a margin of 0.1 (and no joint ranges) fails the statement's reach but not the
    bound's, so the bound holds for it; with the joint ranges it leaves the bound's set."""
    from dataclasses import replace

    from ocp.analysis import validation
    from ocp.base.scenario import load
    from ocp.methods import intuitive
    from ocp.methods.solution import measures
    from ocp.studies.solve import lower_bound
    from ocp.task.planner import plan

    ranged = load(root / "environment.toml", ["ocp.reach_margin=0.1"])
    free = replace(ranged, limits=replace(ranged.limits, theta1=None, theta3=None, theta4=None,
                                          theta5=None))
    traj = plan(free)
    for sc, outside in ((free, False), (ranged, True)):
        sols = {"intuitive": intuitive.solve(traj, sc, True)}
        m = measures(sols["intuitive"], traj, sc)
        assert not m["within"]["reach"]  # the statement's margin fails
        summary = {"methods": {"intuitive": m}}
        lb = lower_bound(traj, sc, sols, summary, validation.lower_bound(traj, sc))
        assert ("intuitive" in lb["outside_limits"]) == outside
        if not outside:
            assert m["objective"] >= lb["objective"]
