"""Figures drawn by processes forked before the work whose figures they draw: the drawers.

`headscan solve` spent 0.4 s importing matplotlib after its methods and before its first figure:
a process forked at the command's start imports it (and the figures) while the command imports
the rest and runs the methods (at a lower priority, so that they keep the cores), then forks the
second drawer, which inherits it; this module imports neither, so that the fork comes first.
Jobs (name, draw(path)) are sent as they are known, pickled by the caller (a job that cannot be
sent fails there, not silently in a queue's thread); each is drawn once, by whichever drawer is
free. Where the system cannot fork, a job is drawn when sent.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import pickle
import queue
import signal
import sys
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ocp.base.parallel import BACKGROUND_NICE

if TYPE_CHECKING:
    from ocp.base.files import Staging

#: A figure to draw: its file name and the function that draws it into a path (picklable:
#: a module-level function or a functools.partial of one).
Job = tuple[str, Callable[[Path], Any]]
#: [s] how often an idle drawer looks whether the process that forked it is still there: one
#: whose caller was killed exits instead of waiting for jobs forever.
POLL_S = 0.25


class Drawers:
    """The drawing processes of one run, or (proc None) drawing in the caller."""

    def __init__(self, workers: int, proc: Any = None, jobs: Any = None):
        self.workers = workers
        self.proc = proc
        self.jobs = jobs
        self.paths: list[Path] = []

    def draw(self, stage: Staging, jobs: list[Job]) -> None:
        """Send each job, to be drawn into ``stage.path(name)``."""
        for name, draw in jobs:
            path = stage.path(name)
            self.paths.append(path)
            if self.proc is None:
                draw(path)
            else:
                self.jobs.put(pickle.dumps((path, draw), protocol=pickle.HIGHEST_PROTOCOL))

    def finish(self) -> None:
        """Wait until every job sent is drawn; RuntimeError if a drawer failed or a figure is
        missing."""
        if self.proc is None:
            return
        for _ in range(self.workers):
            self.jobs.put(None)
        self.jobs.close()
        self.proc.join()
        if self.proc.exitcode != 0:
            raise RuntimeError(f"drawing the figures failed (exit status {self.proc.exitcode})")
        missing = [p.name for p in self.paths if not p.exists()]
        if missing:
            raise RuntimeError(f"the drawers exited without drawing {', '.join(missing)}")

    def stop(self) -> None:
        """Stop every drawer at once (the caller failed: its error is the one to report)."""
        if self.proc is None or self.proc.exitcode is not None:
            return
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except OSError:  # its group not made yet: nor, then, the drawers it forks
            self.proc.kill()
        self.proc.join()
        self.jobs.close()


def start(workers: int = 2) -> Drawers:
    """``workers`` drawers, forked now (Linux: fork is unsafe on macOS, where Python's default
    is spawn for that reason), in a process group of their own; elsewhere, drawing in the
    caller. Fork before starting threads."""
    if not sys.platform.startswith("linux") or workers < 1:
        return Drawers(workers)
    sys.stdout.flush()  # else a drawer writes the caller's pending output a second time
    sys.stderr.flush()
    ctx = multiprocessing.get_context("fork")
    jobs = ctx.Queue()
    jobs.cancel_join_thread()  # jobs no drawer took (one failed) must not hold the exit
    proc = ctx.Process(target=_first, args=(jobs, os.getpid(), workers), daemon=False)
    proc.start()
    with contextlib.suppress(OSError):  # either side may set it first: both do
        os.setpgid(proc.pid, proc.pid)
    return Drawers(workers, proc, jobs)


def _first(jobs: Any, caller: int, workers: int) -> None:
    """The first drawer: import pyplot, fork the others, draw, and wait for them (stopped where
    this one failed or the caller is gone); exit status 1 if any failed."""
    with contextlib.suppress(OSError):
        os.setpgid(0, 0)
    with contextlib.suppress(OSError):
        os.nice(BACKGROUND_NICE)
    from ocp.outputs import figures

    figures.pyplot()
    me, others = os.getpid(), []
    for _ in range(workers - 1):
        pid = os.fork()
        if pid == 0:
            os._exit(_drawn(jobs, me))
        others.append(pid)
    ok = _drawn(jobs, caller) == 0
    for pid in others:
        if not ok:  # the run fails (or its caller is gone): the others' work is void
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
        ok = os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]) == 0 and ok
    if not ok:
        sys.exit(1)


def _drawn(jobs: Any, parent: int) -> int:
    """Draw the jobs taken from the queue until its end (None) or a failure, or until the
    process ``parent`` is gone: 0 at the end, 1 otherwise (the error on stderr)."""
    try:
        while True:
            try:
                item = jobs.get(timeout=POLL_S)
            except queue.Empty:
                if os.getppid() != parent:
                    return 1
                continue
            if item is None:
                return 0
            path, draw = pickle.loads(item)
            draw(path)
    except BaseException:
        traceback.print_exc()
        return 1
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
