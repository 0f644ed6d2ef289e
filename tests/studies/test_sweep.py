"""`headscan sweep` on Dask: equal to serial solves, resumable after a kill, clear errors."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time

import pytest
from conftest import SHORT

from ocp import cli
from ocp.studies.sweep import Param, cases, parse_param, read_journal, run_sweep, solve_case

pytestmark = pytest.mark.slow
BASE = tuple(SHORT)
COMPARE = ("status", "ok", "objective", "peak_tau3", "peak_tau4", "peak_tau5", "d2_min",
           "d2_max", "branch", "pointwise_objective")


def test_local_cluster_equals_serial(root, tmp_path):
    params = [Param("robot.L1", (1.2, 1.3)), Param("robot.payload_mass", (0.0, 3.0))]
    env = str(root / "environment.toml")
    rows = run_sweep(env, BASE, params, tmp_path / "out", workers=2, quiet=True)
    assert len(rows) == 4
    for row, overrides in zip(rows, cases(params), strict=True):
        serial = solve_case(env, BASE, overrides)
        for key in COMPARE:
            assert row.get(key) == serial.get(key), key
    with (tmp_path / "out" / "sweep.csv").open() as fh:
        table = list(csv.DictReader(fh))
    assert [r["robot.L1"] for r in table] == ["1.2", "1.2", "1.3", "1.3"]
    assert (tmp_path / "out" / "sweep.png").read_bytes()[:4] == b"\x89PNG"
    alone = run_sweep(env, BASE, params, tmp_path / "serial", quiet=True, serial=True)
    assert [[r.get(k) for k in COMPARE] for r in alone] == [[r.get(k) for k in COMPARE]
                                                            for r in rows]
    assert read_journal(tmp_path / "serial" / "sweep.jsonl").keys() == {r["case"] for r in rows}
    assert (tmp_path / "serial" / "sweep.png").read_bytes()[:4] == b"\x89PNG"


def test_failing_case_is_a_row(root, tmp_path):
    rows = run_sweep(str(root / "environment.toml"), BASE, [Param("robot.L1", (0.6, 1.2))],
                     tmp_path / "out", workers=1, quiet=True, with_pointwise=False)
    assert [r["ok"] for r in rows] == [False, True]
    assert "no feasible branch" in rows[0]["status"]


def test_resume_after_kill(root, tmp_path):
    out = tmp_path / "out"
    args = [sys.executable, "-m", "ocp.cli", "sweep", str(root / "environment.toml"),
            "--out", str(out), "--workers", "1", "--quiet", "--no-pointwise",
            "--param", "robot.L1=1.15:1.35:8"]
    for s in SHORT:
        args += ["--set", s]
    proc = subprocess.Popen(args, cwd=root, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    journal = out / "sweep.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline and len(read_journal(journal)) < 2:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = read_journal(journal)
    assert 2 <= len(before) < 8, "the sweep was not interrupted half-way"
    assert not (out / "sweep.csv").exists()
    assert cli.main([*args[3:], "--resume"]) == 0
    lines = [json.loads(x) for x in journal.read_text().splitlines() if x.strip()]
    ids = [r["case"] for r in lines]
    assert len(ids) == len(set(ids)) == 8, "a case was solved twice or lost"
    for case, row in before.items():
        assert next(r for r in lines if r["case"] == case)["wall_s"] == row["wall_s"]
    with (out / "sweep.csv").open() as fh:
        assert len(list(csv.DictReader(fh))) == 8


@pytest.mark.parametrize("param, message", [
    ("robot.L9=1:2:3", "unknown key robot.L9"),
    ("robot.L1=1:2:0", "empty range"),
    ("robot.L1=a:b:3", "must be numbers"),
    ("robot.L1=tall", "expected a number"),
    ("robot.L1", "expected table.key="),
])
def test_bad_param_exit_2(root, tmp_path, capsys, param, message):
    code = cli.main(["sweep", str(root / "environment.toml"), "--out", str(tmp_path / "o"),
                     "--param", param, "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and message in err[0], err
    assert not (tmp_path / "o" / "sweep.jsonl").exists()


def test_parse_param():
    assert parse_param("robot.L1=1.0:1.4:9").values[1] == 1.05
    assert parse_param("robot.payload_mass=0,1.5,3").values == (0, 1.5, 3)


def test_resume_refuses_other_inputs_and_drops_a_torn_line(root, tmp_path, capsys):
    out = tmp_path / "out"
    base = [a for s in SHORT for a in ("--set", s)]
    args = ["sweep", str(root / "environment.toml"), "--out", str(out), "--workers", "1",
            "--quiet", "--no-pointwise", "--param", "robot.L1=1.2,1.3", *base]
    assert cli.main(args) == 0
    journal = out / "sweep.jsonl"
    rows = journal.read_text().splitlines()
    assert len(rows) == 2
    # The same grid over another base scenario is another study: refused, nothing touched.
    assert cli.main([*args, "--resume", "--set", "robot.payload_mass=3"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "from other inputs" in err[0], err
    assert journal.read_text().splitlines() == rows
    # A kill in the middle of writing the last row: that case is solved again, on its own line.
    journal.write_text(rows[0] + "\n" + rows[1][: len(rows[1]) // 2])
    assert cli.main([*args, "--resume"]) == 0
    lines = journal.read_text().splitlines()
    assert len(lines) == 2 and lines[0] == rows[0]
    assert {json.loads(x)["case"] for x in lines} == {"robot.L1=1.2", "robot.L1=1.3"}


def test_a_resume_stopped_midway_leaves_no_table_of_the_earlier_grid(root, tmp_path,
                                                                     monkeypatch):
    """A finished sweep resumed on a larger grid and stopped before its end (Ctrl-C): the
    journal keeps every case solved, and no sweep.csv or sweep.png of the smaller grid is left
    to pass for this run's; the next resume writes the whole grid's."""
    import contextlib

    from ocp.studies import sweep

    env, out = str(root / "environment.toml"), tmp_path / "out"
    small, large = [Param("robot.L1", (1.2, 1.3))], [Param("robot.L1", (1.2, 1.25, 1.3))]
    run_sweep(env, BASE, small, out, quiet=True, serial=True, with_pointwise=False)
    assert (out / "sweep.csv").exists() and (out / "sweep.png").exists()
    # the table kept elsewhere through a link: written through, the link kept
    elsewhere = tmp_path / "table.csv"
    (out / "sweep.csv").rename(elsewhere)
    (out / "sweep.csv").symlink_to(elsewhere)
    solved = sweep._solved

    @contextlib.contextmanager
    def interrupted(*args, **kw):
        def rows():
            raise KeyboardInterrupt
            yield
        yield rows()

    monkeypatch.setattr(sweep, "_solved", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(env, BASE, large, out, resume=True, quiet=True, serial=True,
                  with_pointwise=False)
    assert sorted(p.name for p in out.iterdir()) == ["sweep.csv", "sweep.jsonl"]
    assert (out / "sweep.csv").is_symlink() and not elsewhere.exists()
    assert len(read_journal(out / "sweep.jsonl")) == 2
    monkeypatch.setattr(sweep, "_solved", solved)
    rows = run_sweep(env, BASE, large, out, resume=True, quiet=True, serial=True,
                     with_pointwise=False)
    with elsewhere.open() as fh:
        assert [r["robot.L1"] for r in csv.DictReader(fh)] == ["1.2", "1.25", "1.3"]
    assert (out / "sweep.csv").is_symlink() and len(rows) == 3


def test_ctrl_c_stops_a_sweep_without_its_workers_tracebacks(root, tmp_path):
    """Ctrl-C reaches the whole process group: the sweep says it was interrupted (exit 130)
    and its workers, which ignore SIGINT, print no traceback; the journal keeps its cases."""
    out = tmp_path / "out"
    args = [sys.executable, "-m", "ocp.cli", "sweep", str(root / "environment.toml"),
            "--out", str(out), "--workers", "2", "--quiet", "--no-pointwise",
            "--param", "robot.L1=1.15:1.35:40", *[a for s in SHORT for a in ("--set", s)]]
    proc = subprocess.Popen(args, cwd=root, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    journal = out / "sweep.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline and len(read_journal(journal)) < 2:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)
    err = proc.communicate(timeout=60)[1]
    assert proc.returncode == 130, err
    assert "headscan: interrupted" in err and "Traceback" not in err, err
    assert 2 <= len(read_journal(journal)) < 40
