"""Batch calls over samples split into fixed chunks and run on a few threads: the one home of
the toolkit's thread count.

The C batch functions release the GIL (ctypes does), so their chunks run in parallel. The
chunks are fixed (CHUNKS, whatever the thread count), so that what a caller sums over them, and
so every result, is the same bit for bit on one thread as on two. The one call made at every
NLP point (clib.spline_terms) takes edges() and threads_here() and runs its chunks on threads
made in C: a hand-off to this pool and back costs about a quarter of a millisecond here.
"""

from __future__ import annotations

import contextlib
import functools
import itertools
import os
import queue
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

from ocp.base.errors import UserError

T = TypeVar("T")
U = TypeVar("U")

#: The sample ranges a batch call is split into.
CHUNKS = 2
#: Environment variable of the thread count (default: min(CHUNKS, cores)); 1 runs every chunk
#: in the caller's thread, as a process that shares the cores with others should.
ENV = "HEADSCAN_THREADS"
#: Below this many samples a batch is not split: a thread's hand-off costs more.
MIN_SAMPLES = 2000
#: The ranges map_pieces splits a batch into, for the runners to take in turn.
PIECES = 8

_pool: tuple[int, ThreadPoolExecutor] | None = None
_local = threading.local()


@functools.cache
def cores() -> int:
    """os.cpu_count(), read once: glibc reads /sys for it at every call (13-40 us here, and
    threads() is asked at every batch call, 17 times an OCP solve)."""
    return os.cpu_count() or 1


def threads() -> int:
    """The thread count: $HEADSCAN_THREADS (a whole number >= 1), else min(CHUNKS, cores)."""
    raw = os.environ.get(ENV, "")
    try:
        n = int(raw) if raw else min(CHUNKS, cores())
    except ValueError:
        raise UserError(f"${ENV} = {raw!r} is not a whole number of threads") from None
    if n < 1:
        raise UserError(f"${ENV} = {raw!r}: at least 1 thread")
    return n


def chunks(n: int, cost: float = 1.0) -> list[slice]:
    """CHUNKS contiguous ranges covering range(n), one if n items of ``cost`` samples' work
    each come to less than MIN_SAMPLES (a DP stage's row of G grid points costs G)."""
    if n * cost < MIN_SAMPLES:
        return [slice(0, n)]
    edges = [n * k // CHUNKS for k in range(CHUNKS + 1)]
    return [slice(a, b) for a, b in itertools.pairwise(edges)]


def _executor() -> ThreadPoolExecutor:
    """The process's pool: CHUNKS threads, so that two callers at once (a notebook's threads,
    say) each hand off a chunk. It is shut down before a fork (_shutdown_before_fork) and made
    again on the next use; a child forked past Python's hooks makes its own too (it would
    inherit the parent's pool but not its threads, and wait on them for ever)."""
    global _pool
    if _pool is None or _pool[0] != os.getpid():
        _pool = (os.getpid(), ThreadPoolExecutor(max_workers=CHUNKS,
                                                 thread_name_prefix="headscan"))
    return _pool[1]


def _shutdown_before_fork() -> None:
    # A process forks with no thread of the pool alive (the drawers of `headscan solve`,
    # a sweep's forked workers): the child inherits no lock a pool thread might hold, and
    # Python 3.12 no longer warns about forking a threaded process.
    global _pool
    if _pool is not None and _pool[0] == os.getpid():
        _pool[1].shutdown(wait=True)
    _pool = None


os.register_at_fork(before=_shutdown_before_fork)


def _in_pool(fn: Callable[[slice], T], s: slice) -> T:
    # A chunk that splits again runs its parts in place: pool threads waiting on the pool
    # could wait for ever.
    _local.in_pool = True
    return fn(s)


def edges(n: int) -> list[int]:
    """The boundaries of chunks(n): [0, ..., n], for C code that splits the samples itself."""
    return [0, *(s.stop for s in chunks(n))]


def threads_here() -> int:
    """The threads a batch call made in this thread may use: threads(), or 1 on the pool's own
    threads (a chunk that splits again runs its parts in place)."""
    return 1 if getattr(_local, "in_pool", False) else threads()


def map_chunks(fn: Callable[[slice], T], n: int, cost: float = 1.0) -> list[T]:
    """fn on each of chunks(n, cost), in order; the first in the caller's thread, the others on
    the pool when threads_here() > 1."""
    parts = chunks(n, cost)
    if len(parts) == 1 or threads_here() == 1:
        return [fn(s) for s in parts]
    try:
        futures = [_executor().submit(_in_pool, fn, s) for s in parts[1:]]
    except RuntimeError:  # another thread forked meanwhile and shut the pool down
        return [fn(s) for s in parts]
    first = fn(parts[0])
    return [first, *(f.result() for f in futures)]


def map_items(fn: Callable[[T], U], items: Sequence[T]) -> list[U]:
    """fn on each item, results in order, on up to threads_here() runners (the caller and at
    most CHUNKS threads of the pool) that each take the next item left; batch calls within an
    item run in place. A pool made per call cost 0.1 ms to the pool's 0.03 (0.6 ms at p90
    with the other core busy), and its threads split their batch calls onto the pool again."""
    runners = min(threads_here(), len(items), CHUNKS + 1)
    if runners <= 1:
        return [fn(x) for x in items]
    todo: queue.SimpleQueue[int] = queue.SimpleQueue()
    for i in range(len(items)):
        todo.put(i)
    out: dict[int, U] = {}

    def run() -> None:
        was, _local.in_pool = getattr(_local, "in_pool", False), True
        try:
            while True:
                try:
                    i = todo.get_nowait()
                except queue.Empty:
                    return
                out[i] = fn(items[i])
        finally:
            _local.in_pool = was

    try:
        helpers = [_executor().submit(run) for _ in range(runners - 1)]
    except RuntimeError:  # another thread forked meanwhile and shut the pool down
        helpers = []
    try:
        run()
    finally:
        for f in helpers:
            f.result()
    return [out[i] for i in range(len(items))]


def map_pieces(fn: Callable[[slice], T], n: int, pieces: int = PIECES) -> list[T]:
    """fn on ``pieces`` contiguous ranges of range(n) in order, each taken by the next free
    runner (map_items); one call where chunks(n) is one or threads_here() is 1. For batches
    whose samples cost unequal time and whose results are the samples' own (no sum over a
    range): the interval search's halves took 3.6 and 4.9 ms with the clearance and ratings,
    so one thread waited a quarter of the time."""
    if len(chunks(n)) == 1 or threads_here() == 1:
        return [fn(slice(0, n))]
    edges = [n * k // pieces for k in range(pieces + 1)]
    return map_items(fn, [slice(a, b) for a, b in itertools.pairwise(edges)])


#: How much nicer than the foreground background threads run: Linux's scheduler then gives
#: them about a tenth of a core that a foreground thread also wants.
BACKGROUND_NICE = 10
NICE_MAX = 19


def background() -> None:
    """Lower the calling thread's scheduling priority by BACKGROUND_NICE (Linux, where nice is
    per thread; a no-op elsewhere): for a pool whose work should fill the cores the foreground
    leaves idle, not slow it. Only for threads that run C with the GIL released: one
    descheduled while it holds the GIL would stall the foreground."""
    if sys.platform.startswith("linux"):
        tid = threading.get_native_id()
        with contextlib.suppress(OSError):
            now = os.getpriority(os.PRIO_PROCESS, tid)
            os.setpriority(os.PRIO_PROCESS, tid, min(NICE_MAX, now + BACKGROUND_NICE))


@contextlib.contextmanager
def single_threaded() -> Iterator[None]:
    """Within the block threads() is 1 (for a measurement against one thread)."""
    old = os.environ.get(ENV)
    os.environ[ENV] = "1"
    try:
        yield
    finally:
        if old is None:
            del os.environ[ENV]
        else:
            os.environ[ENV] = old
