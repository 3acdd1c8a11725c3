"""Taichi's CPU worker threads held to a core each (``thread_pinning``): the pool is found
by its threads' shared wait, each worker gets a core of its own, and nothing else is
touched. Linux only (``/proc/self/task``, ``sched_setaffinity``)."""

import os
import sys
import threading

import pytest

from taichi_sph import runtime, thread_pinning
from taichi_sph.config import RuntimeConfig

pytestmark = pytest.mark.skipif(
    not sys.platform.startswith("linux") or len(os.sched_getaffinity(0)) < 2,
    reason="pinning is done on Linux, and needs two cores to show",
)


def _wait_on(lock: threading.Lock) -> None:
    with lock:
        pass


def _blocked_threads(count: int, locks: list[threading.Lock]):
    """Start ``count`` threads, thread k blocked on ``locks[k % len(locks)]`` (held)."""
    for lock in locks:
        lock.acquire()
    threads = [
        threading.Thread(target=_wait_on, args=(locks[k % len(locks)],)) for k in range(count)
    ]
    for thread in threads:
        thread.start()
    return threads


def _release(threads, locks) -> None:
    for lock in locks:
        lock.release()
    for thread in threads:
        thread.join()


def test_threads_waiting_on_one_lock_are_found_and_pinned_a_core_each():
    before = thread_pinning.thread_ids()
    locks = [threading.Lock()]
    threads = _blocked_threads(3, locks)
    try:
        workers = thread_pinning.pool_workers(before, 3)
        assert workers == sorted(t.native_id for t in threads)
        cores = sorted(os.sched_getaffinity(0))
        pinned = thread_pinning.pin(workers, cores)
        assert pinned == (cores[0], cores[1], cores[0])  # in turn, round the cores
        assert [os.sched_getaffinity(w) for w in workers] == [{core} for core in pinned]
        assert os.sched_getaffinity(0) == set(cores)  # the calling thread is left free
    finally:
        _release(threads, locks)


def test_threads_that_do_not_wait_together_are_not_taken_for_the_pool(monkeypatch):
    monkeypatch.setattr(thread_pinning, "SETTLE_SECONDS", 0.2)
    before = thread_pinning.thread_ids()
    locks = [threading.Lock(), threading.Lock()]
    threads = _blocked_threads(2, locks)
    try:
        assert thread_pinning.pool_workers(before, 2) == []
        assert thread_pinning.pool_workers(before, 3) == []  # fewer new threads than asked
        assert thread_pinning.pin_pool(before, 2) == ()
    finally:
        _release(threads, locks)


def test_a_pool_with_fewer_workers_than_cores_is_left_free(monkeypatch):
    # several runs at a time, each with a share of the cores, would all hold their
    # workers to the same first cores
    cores = sorted(os.sched_getaffinity(0))
    monkeypatch.setattr(thread_pinning.os, "sched_getaffinity", lambda _: {*cores, max(cores) + 1})
    before = thread_pinning.thread_ids()
    locks = [threading.Lock()]
    threads = _blocked_threads(len(cores), locks)
    try:
        assert len(thread_pinning.pool_workers(before, len(cores))) == len(cores)
        assert thread_pinning.pin_pool(before, len(cores)) == ()
    finally:
        _release(threads, locks)


def _affinity_by_thread() -> dict[int, set[int]]:
    """The cores each thread of this process but the calling one may run on (threads
    that end while they are read are left out)."""
    held = {}
    for thread in thread_pinning.thread_ids() - {threading.get_native_id()}:
        try:
            held[thread] = os.sched_getaffinity(thread)
        except ProcessLookupError:
            continue
    return held


def _affinities() -> list[set[int]]:
    return list(_affinity_by_thread().values())


def _threads_held_to(core: int) -> list[int]:
    return [thread for thread, cores in _affinity_by_thread().items() if cores == {core}]


def _cpu_seconds(thread: int) -> float:
    """User and system CPU time of one of this process's threads, s."""
    fields = (thread_pinning.TASKS / str(thread) / "stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _parallel_work() -> None:
    """About half a second of one core's arithmetic, in one parallel loop of 6,400 short
    iterations (Taichi hands them out in blocks)."""
    import taichi as ti

    out = ti.field(ti.f32, 6400)

    @ti.kernel
    def work():
        for i in range(6400):
            x = ti.cast(i, ti.f32)
            for _ in range(30_000):
                x = x * 0.999 + 0.001
            out[i] = x

    work()
    ti.sync()


def test_taichis_two_workers_each_get_a_core_and_unpinned_stay_free(monkeypatch):
    monkeypatch.setenv(runtime.PIN_THREADS_ENV, "1")  # the suite leaves runs unpinned
    cores = sorted(os.sched_getaffinity(0))
    try:
        runtime.init(RuntimeConfig(threads=2))
        assert runtime.pinned_cores() == (cores[0], cores[1])
        pinned = {core: _threads_held_to(core) for core in cores[:2]}
        assert [len(threads) for threads in pinned.values()] == [1, 1]
        # the pinned threads are the pool: a parallel loop's work is done on them
        cpu_before = {core: _cpu_seconds(pinned[core][0]) for core in pinned}
        _parallel_work()
        for core, (thread,) in pinned.items():
            assert _cpu_seconds(thread) - cpu_before[core] > 0.05
        runtime.init(RuntimeConfig(threads=2, pin_threads=False))
        assert runtime.pinned_cores() == ()
        assert all(cores_of == set(cores) for cores_of in _affinities())
    finally:
        runtime.reset()


def test_where_the_threads_waits_cannot_be_read_nothing_is_pinned_at_once(monkeypatch):
    calls = []

    def unreadable(thread: int):
        calls.append(thread)
        raise PermissionError(f"/proc/self/task/{thread}/syscall")

    monkeypatch.setattr(thread_pinning, "_waiting_on", unreadable)
    before = thread_pinning.thread_ids()
    locks = [threading.Lock()]
    cores = len(os.sched_getaffinity(0))
    threads = _blocked_threads(cores, locks)
    try:
        assert thread_pinning.pin_pool(before, cores) == ()
        assert len(calls) == 1  # given up at the first unreadable thread, not polled
    finally:
        _release(threads, locks)


def test_the_environment_can_leave_every_run_unpinned(monkeypatch):
    monkeypatch.setenv(runtime.PIN_THREADS_ENV, "off")
    try:
        runtime.init(RuntimeConfig(threads=len(os.sched_getaffinity(0))))
        assert runtime.pinned_cores() == ()
        assert all(len(cores_of) > 1 for cores_of in _affinities())
    finally:
        runtime.reset()
