"""The drawers (ocp.outputs.drawing): every job drawn once, by a forked drawer; a failure, a job
that cannot be sent or one that draws nothing is an error; stopped or orphaned, none is left."""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
import textwrap
import time
from functools import partial
from pathlib import Path

import pytest

from ocp.base.files import Staging
from ocp.outputs import drawing

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="the drawers fork on Linux alone")


def mark(pause_s: float, path: Path) -> None:
    """A job: after pause_s, append the drawing process's id to path."""
    time.sleep(pause_s)
    with open(path, "a") as f:
        f.write(f"{os.getpid()}\n")


def fail(k: int, path: Path) -> None:
    raise RuntimeError(f"job {k} failed")


def nothing(path: Path) -> None:
    """A job that draws no file."""


def alive(pid: int) -> bool:
    """Whether pid runs (a zombie, left to a parent that does not reap, does not)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def wait_gone(pids: list[int], within_s: float = 10.0) -> bool:
    end = time.monotonic() + within_s
    while time.monotonic() < end:
        if not any(alive(p) for p in pids):
            return True
        time.sleep(0.05)
    return False


def test_every_job_is_drawn_once_by_the_two_drawers(tmp_path):
    jobs = [(f"job{k}.txt", partial(mark, 0.05)) for k in range(10)]
    with Staging(tmp_path / "out") as stage:
        drawers = drawing.start()
        drawers.draw(stage, jobs[:6])
        drawers.draw(stage, jobs[6:])  # sent later, as solve's late figures
        drawers.finish()
        stage.commit()
    pids = [(tmp_path / "out" / f"job{k}.txt").read_text().split() for k in range(10)]
    assert all(len(p) == 1 for p in pids)
    by = {int(p[0]) for p in pids}
    assert len(by) == 2 and os.getpid() not in by and drawers.proc.pid in by


def test_a_job_failing_in_a_drawer_fails_finish(tmp_path):
    with Staging(tmp_path / "out") as stage:
        drawers = drawing.start()
        drawers.draw(stage, [("a.txt", partial(mark, 0.0)), ("b.txt", partial(fail, 1))])
        with pytest.raises(RuntimeError, match="exit status 1"):
            drawers.finish()


def test_a_job_that_draws_nothing_fails_finish(tmp_path):
    with Staging(tmp_path / "out") as stage:
        drawers = drawing.start()
        drawers.draw(stage, [("a.txt", partial(mark, 0.0)), ("b.png", nothing)])
        with pytest.raises(RuntimeError, match=r"without drawing b\.png"):
            drawers.finish()


def test_a_job_that_cannot_be_sent_fails_in_the_caller(tmp_path):
    with Staging(tmp_path / "out") as stage:
        drawers = drawing.start()
        with pytest.raises((pickle.PicklingError, AttributeError)):
            drawers.draw(stage, [("a.txt", lambda path: path.write_text("x"))])
        drawers.stop()
        assert drawers.proc.exitcode is not None


def hold(path: Path) -> None:
    """A job: write the drawing process's id to path, then take a minute."""
    path.write_text(f"{os.getpid()}\n")
    time.sleep(60.0)


def test_stop_leaves_no_drawer(tmp_path):
    with Staging(tmp_path / "out") as stage:
        drawers = drawing.start()
        drawers.draw(stage, [(f"job{k}.txt", hold) for k in range(2)])
        files = [stage.dir / f"job{k}.txt" for k in range(2)]
        end = time.monotonic() + 60.0
        while not all(f.exists() and f.read_text().endswith("\n") for f in files):
            assert time.monotonic() < end, "the drawers did not start both jobs"
            time.sleep(0.05)
        pids = [int(f.read_text()) for f in files]
        assert {_group_of(p) for p in pids} == {drawers.proc.pid}
        t0 = time.monotonic()
        drawers.stop()
        assert time.monotonic() - t0 < 30.0  # not after the jobs' minute
        assert wait_gone(pids)


def _group_of(pid: int) -> int | None:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return int(f.read().rsplit(")", 1)[1].split()[2])
    except (FileNotFoundError, ProcessLookupError):
        return None


def test_drawers_whose_caller_is_killed_exit(tmp_path):
    """The caller killed while the drawers wait for jobs: they notice and exit (POLL_S)."""
    script = textwrap.dedent(f"""
        import os, signal, sys, time
        sys.path.insert(0, {os.getcwd()!r})
        from ocp.outputs import drawing
        d = drawing.start()
        time.sleep(1.0)
        print(d.proc.pid, flush=True)
        os.kill(os.getpid(), signal.SIGKILL)
    """)
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         cwd=tmp_path, timeout=60)
    assert res.returncode == -signal.SIGKILL
    first = int(res.stdout.split()[0])
    group = [int(p) for p in os.listdir("/proc") if p.isdigit() and _group_of(int(p)) == first]
    assert wait_gone([first, *group])


def test_without_fork_the_caller_draws(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, "platform", "darwin")
    with Staging(tmp_path / "out") as stage:
        drawers = drawing.start()
        assert drawers.proc is None
        drawers.draw(stage, [("a.txt", partial(mark, 0.0))])
        assert (stage.dir / "a.txt").read_text().split() == [str(os.getpid())]
        drawers.finish()


def test_a_refused_solve_stops_the_drawers_it_started(tmp_path, monkeypatch, capsys):
    """`headscan solve` forks its drawers before it reads the scenario: refusing the scenario,
    it stops them (exit status 2, one line)."""
    from ocp import cli

    started = []

    def start(*args, **kwargs):
        started.append(real(*args, **kwargs))
        return started[-1]

    real = drawing.start
    monkeypatch.setattr(drawing, "start", start)
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot]\nL1 = 'long'\n")
    assert cli.main(["solve", str(bad), "--out", str(tmp_path / "out")]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert len(started) == 1 and started[0].proc.exitcode is not None
    assert not (tmp_path / "out").exists()
