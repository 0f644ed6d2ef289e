"""The chunked batch calls: a partition of the samples, in order, the same on any thread count,
and safe in a forked child."""

from __future__ import annotations

import itertools
import multiprocessing
import os
import sys
import threading

import pytest
from hypothesis import given
from hypothesis import strategies as st

from ocp.base import parallel
from ocp.base.errors import UserError


@given(st.integers(0, 100_000), st.sampled_from([1.0, 0.5, 61.0, 801.0]))
def test_chunks_partition_the_samples_in_order(n, cost):
    parts = parallel.chunks(n, cost)
    assert parts[0].start == 0 and parts[-1].stop == n
    assert all(a.stop == b.start for a, b in itertools.pairwise(parts))
    assert len(parts) == (1 if n * cost < parallel.MIN_SAMPLES else parallel.CHUNKS)
    assert all(s.stop > s.start for s in parts) or n == 0


@pytest.mark.parametrize("threads", ["1", "2"])
def test_map_chunks_returns_each_chunk_in_order(monkeypatch, threads):
    monkeypatch.setenv(parallel.ENV, threads)
    n = 10 * parallel.MIN_SAMPLES + 3
    seen = parallel.map_chunks(lambda s: (s, threading.current_thread().name), n)
    assert [s for s, _ in seen] == parallel.chunks(n)
    workers = {name for _, name in seen}
    assert (len(workers) == 1) == (threads == "1")


@pytest.mark.parametrize("raw", ["two", "0", "-1", "1.5"])
def test_a_bad_thread_count_is_one_clear_error(monkeypatch, raw):
    monkeypatch.setenv(parallel.ENV, raw)
    with pytest.raises(UserError, match=parallel.ENV):
        parallel.threads()


def _child(queue) -> None:
    queue.put(len(parallel.map_chunks(lambda s: s, 10 * parallel.MIN_SAMPLES)))


@pytest.mark.skipif("fork" not in multiprocessing.get_all_start_methods(), reason="no fork")
def test_a_forked_child_gets_its_own_pool(monkeypatch):
    # The parent's pool has a thread; the child inherits the pool object without it.
    monkeypatch.setenv(parallel.ENV, "2")
    parallel.map_chunks(lambda s: s, 10 * parallel.MIN_SAMPLES)
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    proc = ctx.Process(target=_child, args=(queue,))
    proc.start()
    proc.join(timeout=30)
    if proc.is_alive():
        proc.kill()
        pytest.fail("the forked child waited on its parent's pool")
    assert proc.exitcode == 0 and queue.get(timeout=5) == parallel.CHUNKS


def test_a_chunk_that_splits_again_does_not_wait_on_the_pool(monkeypatch):
    monkeypatch.setenv(parallel.ENV, "2")
    n = 10 * parallel.MIN_SAMPLES
    out: list = []

    def outer(s: slice) -> int:
        return sum(len(parallel.map_chunks(lambda t: t, n)) for _ in range(3))

    # Two callers at once: both pool threads busy with chunks that split again.
    callers = [threading.Thread(target=lambda: out.append(parallel.map_chunks(outer, n)))
               for _ in range(2)]
    for t in callers:
        t.start()
    for t in callers:
        t.join(timeout=30)
        assert not t.is_alive(), "the nested split waited on the pool"
    assert out == [[3 * parallel.CHUNKS] * parallel.CHUNKS] * 2


def _nothing() -> None:
    pass


@pytest.mark.skipif("fork" not in multiprocessing.get_all_start_methods(), reason="no fork")
def test_no_pool_thread_is_alive_across_a_fork(monkeypatch):
    monkeypatch.setenv(parallel.ENV, "2")
    parallel.map_chunks(lambda s: s, 10 * parallel.MIN_SAMPLES)
    assert any(t.name.startswith("headscan") for t in threading.enumerate())
    proc = multiprocessing.get_context("fork").Process(target=_nothing)
    proc.start()
    proc.join(timeout=30)
    assert proc.exitcode == 0
    assert not any(t.name.startswith("headscan") for t in threading.enumerate())
    assert len(parallel.map_chunks(lambda s: s, 10 * parallel.MIN_SAMPLES)) == parallel.CHUNKS


def test_a_pool_recorded_by_another_process_is_not_used(monkeypatch):
    """A child forked past Python's at-fork hooks holds its parent's pool: not used there."""
    import os
    from concurrent.futures import ThreadPoolExecutor

    monkeypatch.setenv(parallel.ENV, "2")
    stale = ThreadPoolExecutor(max_workers=1)
    stale.shutdown()  # a submission to it raises
    monkeypatch.setattr(parallel, "_pool", (os.getpid() + 1, stale))
    assert len(parallel.map_chunks(lambda s: s, 10 * parallel.MIN_SAMPLES)) == parallel.CHUNKS


def test_a_pool_shut_down_by_a_fork_meanwhile_runs_the_chunks_in_place(monkeypatch):
    import os
    from concurrent.futures import ThreadPoolExecutor

    monkeypatch.setenv(parallel.ENV, "2")
    closed = ThreadPoolExecutor(max_workers=1)
    closed.shutdown()
    monkeypatch.setattr(parallel, "_pool", (os.getpid(), closed))
    n = 10 * parallel.MIN_SAMPLES
    assert parallel.map_chunks(lambda s: s, n) == parallel.chunks(n)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="nice is per thread on Linux")
def test_a_background_thread_is_nicer_and_the_caller_is_not():
    """background lowers the priority of the calling thread alone, by BACKGROUND_NICE (at most
    to the least priority)."""
    mine = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    seen = []

    def work():
        parallel.background()
        seen.append(os.getpriority(os.PRIO_PROCESS, threading.get_native_id()))

    t = threading.Thread(target=work)
    t.start()
    t.join()
    assert seen == [min(parallel.NICE_MAX, mine + parallel.BACKGROUND_NICE)]
    assert os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) == mine


# --- map_items: whole items (a solve's branches) on the caller and the pool ---------------------

@given(st.lists(st.integers(), max_size=12), st.sampled_from(["1", "2", "5"]))
def test_map_items_returns_fn_of_each_item_in_order(items, threads):
    os.environ[parallel.ENV] = threads
    try:
        assert parallel.map_items(lambda x: 3 * x + 1, items) == [3 * x + 1 for x in items]
    finally:
        del os.environ[parallel.ENV]


@pytest.mark.parametrize("threads", ["1", "2"])
def test_map_items_runs_on_as_many_runners_as_threads(monkeypatch, threads):
    monkeypatch.setenv(parallel.ENV, threads)
    barrier = threading.Barrier(int(threads), timeout=10)

    def one(x: int) -> str:
        if x < int(threads):  # the first items wait for each other: they ran at once
            barrier.wait()
        return threading.current_thread().name

    names = parallel.map_items(one, list(range(6)))
    assert threading.current_thread().name in names
    assert len(set(names)) == int(threads)


def test_batch_calls_within_an_item_run_in_place_and_the_caller_is_left_as_it_was(monkeypatch):
    monkeypatch.setenv(parallel.ENV, "2")
    n = 10 * parallel.MIN_SAMPLES

    def one(_: int) -> tuple[int, set[str]]:
        seen = parallel.map_chunks(lambda s: threading.current_thread().name, n)
        return parallel.threads_here(), set(seen)

    for here, names in parallel.map_items(one, list(range(4))):
        assert here == 1 and len(names) == 1
    assert parallel.threads_here() == 2


def test_an_item_that_raises_raises_in_the_caller(monkeypatch):
    monkeypatch.setenv(parallel.ENV, "2")

    def one(x: int) -> int:
        if x == 3:
            raise ValueError("item 3")
        return x

    with pytest.raises(ValueError, match="item 3"):
        parallel.map_items(one, list(range(6)))
    assert parallel.threads_here() == 2


def test_map_items_with_a_pool_shut_down_meanwhile_runs_every_item_in_place(monkeypatch):
    from concurrent.futures import ThreadPoolExecutor

    monkeypatch.setenv(parallel.ENV, "2")
    closed = ThreadPoolExecutor(max_workers=1)
    closed.shutdown()
    monkeypatch.setattr(parallel, "_pool", (os.getpid(), closed))
    me = threading.current_thread().name
    assert parallel.map_items(lambda x: (x, threading.current_thread().name), [1, 2, 3]) == [
        (1, me), (2, me), (3, me)]
