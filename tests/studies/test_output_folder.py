"""The output folder holds exactly one run: never a file of an earlier run, never half of two."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import SHORT

from ocp import cli
from ocp.outputs.tables import read_csv


def solve(root, out, *extra: str) -> int:
    args = ["solve", str(root / "environment.toml"), "--out", str(out), "--quiet"]
    for s in SHORT:
        args += ["--set", s]
    return cli.main([*args, *extra])


def strict_json(path):
    def refuse(token):
        raise ValueError(f"non-standard JSON constant {token}")

    return json.loads(path.read_text(), parse_constant=refuse)


def test_a_failed_run_leaves_no_answer_of_the_earlier_run(root, tmp_path, capsys):
    out = tmp_path / "out"
    assert solve(root, out) == 0
    assert (out / "trajectory_ocp.csv").exists() and (out / "ocp_d2.png").exists()
    assert solve(root, out, "--set", "limits.d2=[0.0, 0.3]") == 1
    s = strict_json(out / "summary.json")
    assert s["methods"]["ocp"]["ok"] is False
    assert not (out / "trajectory_ocp.csv").exists()
    assert not list(out.glob("ocp_*.png"))
    assert s["lower_bound"]["objective"] is None and "no valid d2" in s["lower_bound"]["status"]


def test_a_failing_figure_fails_the_run_and_leaves_the_earlier_one(root, tmp_path,
                                                                  monkeypatch):
    """A figure of the solutions raises in a drawer (ocp.outputs.drawing): the run fails, and
    the folder keeps the earlier run whole."""
    from ocp.outputs import figures

    out = tmp_path / "out"
    assert solve(root, out) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def broken(*args, **kwargs):
        raise RuntimeError("a broken figure")

    # pickled by name, as the function it replaces, and found so in the forked drawers
    broken.__module__, broken.__qualname__ = figures.__name__, "fig_d2"
    monkeypatch.setattr(figures, "fig_d2", broken)  # Fig. 11 and ocp_d2
    with pytest.raises(RuntimeError, match=r"exit status"):
        solve(root, out)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_one_method_run_leaves_only_its_files(root, tmp_path, capsys):
    out = tmp_path / "out"
    assert solve(root, out, "--no-figures") == 0
    assert solve(root, out, "--no-figures", "--method", "intuitive",
                 "--set", "robot.payload_mass=3") == 0
    names = {p.name for p in out.iterdir() if not p.name.startswith(".")}
    assert names == {"summary.json", "trajectory_intuitive.csv"}
    assert strict_json(out / "summary.json")["case"] == "payload 3 kg"


def test_a_folder_that_is_not_an_output_folder_is_refused(root, tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    assert solve(root, out) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a headscan output folder" in err[0]
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


def consistent(out) -> bool:
    """Every trajectory CSV in out belongs to the summary.json beside it."""
    s = strict_json(out / "summary.json")
    for path in out.glob("trajectory_*.csv"):
        m = s["methods"][path.stem.removeprefix("trajectory_")]
        c = read_csv(path)
        tau = np.vstack([c["tau3"], c["tau4"], c["tau5"]])
        J = float(np.trapezoid(np.sum(tau**2, axis=0), c["t"]))
        if not np.isclose(J, m["objective"], rtol=1e-9):
            return False
    listed = {f"trajectory_{n}.csv" for n, m in s["methods"].items() if m["ok"]}
    return listed == {p.name for p in out.glob("trajectory_*.csv")}


@pytest.mark.slow
def test_a_killed_run_never_mixes_two_runs(root, tmp_path):
    """SIGKILL a second run at several moments: the folder is the first run or the second,
    whole, and the next run removes the staging folders the killed ones left."""
    out = tmp_path / "out"
    assert solve(root, out, "--no-figures") == 0
    cmd = [sys.executable, "-m", "ocp.cli", "solve", str(root / "environment.toml"), "--out",
           str(out), "--quiet", "--no-figures", "--set", "robot.payload_mass=3"]
    for s in SHORT:
        cmd += ["--set", s]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, cwd=tmp_path)
    full = time.perf_counter() - t0
    other = [c.replace("robot.payload_mass=3", "robot.payload_mass=1.5") for c in cmd]
    cases = set()
    for frac in np.linspace(0.5, 1.0, 6):
        proc = subprocess.Popen(other, cwd=tmp_path, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        time.sleep(frac * full)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        assert consistent(out)
        cases.add(strict_json(out / "summary.json")["case"])
    assert cases <= {"payload 3 kg", "payload 1.5 kg"}
    assert solve(root, out, "--no-figures") == 0
    assert consistent(out)
    assert not list(tmp_path.glob(".out.*"))


def test_a_run_folder_holding_the_users_files_is_refused_untouched(root, tmp_path, capsys):
    """The scenario the run reads, put in the folder of an earlier run, is never swapped away
    with it: one line, exit 2, the folder as it was."""
    out = tmp_path / "run"
    assert solve(root, out, "--method", "intuitive", "--no-figures") == 0
    mine = out / "my.toml"
    mine.write_text((root / "environment.toml").read_text())
    before = sorted(p.name for p in out.iterdir())
    capsys.readouterr()
    args = ["solve", str(mine), "--out", str(out), "--quiet", "--method", "intuitive",
            "--no-figures", *[a for s in SHORT for a in ("--set", s)]]
    assert cli.main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds my.toml" in err[0], err
    assert sorted(p.name for p in out.iterdir()) == before
    mine.unlink()
    assert solve(root, out, "--method", "intuitive", "--no-figures") == 0
