"""Taichi's CPU worker threads, each held to a core of its own (Linux).

Taichi runs a parallel loop on the CPU by waking its pool of worker threads from the
thread that launched the kernel, which then sleeps until they are done. On one of the
project's 2-core VMs (a Zen 2 EPYC) Linux often woke both workers on the one core that
was idle at that moment, the launching thread still running on the other: the second
worker waited there behind the first, which took every block of the loop, while the
other core idled. Such a loop ran on one thread, and a run's windows fell into a fast
and a slow mode (docs/performance.md, "Version 0.8.9"). Held to a core each, the
workers run side by side. Results do not change: every loop gives the same bits on any
thread and order. A pool with fewer workers than the process has cores is left free
(:func:`pin_pool`).

Taichi 1.7 starts its compile threads and then its pool (``cpu_max_num_threads``
workers, which wait together on one condition variable) in ``ti.init``; the pool is
found as the last threads started there, checked by their waiting in the same system
call on the same address (``/proc/self/task/<id>/syscall``). Where that check fails
(another Taichi, another system) nothing is pinned.
"""

from __future__ import annotations

import os
import time
from collections.abc import Collection
from pathlib import Path

TASKS = Path("/proc/self/task")
SETTLE_SECONDS = 1.0
"""Longest wait for new worker threads to reach their first wait, s (they take
microseconds)."""


def thread_ids() -> set[int]:
    """The ids of this process's threads (empty where ``/proc`` does not list them)."""
    try:
        return {int(name) for name in os.listdir(TASKS)}
    except OSError:
        return set()


def _waiting_on(thread: int) -> tuple[str, str] | None:
    """The system call a thread is blocked in and its first argument, or None while it
    runs; ``OSError`` where that cannot be read."""
    fields = (TASKS / str(thread) / "syscall").read_text().split()
    if len(fields) < 2 or not fields[0].isdigit():
        return None
    return fields[0], fields[1]


def pool_workers(started_before: Collection[int], count: int) -> list[int]:
    """Taichi's ``count`` worker threads: the last ``count`` threads started since
    ``started_before`` was read, once all wait in one system call on one address (empty
    if they do not within :data:`SETTLE_SECONDS`)."""
    new = sorted(thread_ids() - set(started_before))
    if count < 1 or len(new) < count:
        return []
    workers = new[-count:]
    deadline = time.monotonic() + SETTLE_SECONDS
    while True:
        try:
            waits = {_waiting_on(thread) for thread in workers}
        except OSError:  # a thread ended, or this system does not say
            return []
        if len(waits) == 1 and None not in waits:
            return workers
        if time.monotonic() > deadline:
            return []
        time.sleep(0.001)


def pin(workers: list[int], cores: list[int]) -> tuple[int, ...]:
    """Hold worker ``k`` to ``cores[k % len(cores)]``; returns each worker's core, or ()
    if the system refused (a worker pinned before the refusal stays so)."""
    if not workers or not cores or not hasattr(os, "sched_setaffinity"):
        return ()
    chosen = tuple(cores[k % len(cores)] for k in range(len(workers)))
    try:
        for thread, core in zip(workers, chosen, strict=True):
            os.sched_setaffinity(thread, {core})
    except OSError:
        return ()
    return chosen


def pin_pool(started_before: Collection[int], count: int) -> tuple[int, ...]:
    """Find Taichi's pool of ``count`` workers started since ``started_before`` and hold
    each to one of this process's cores, in turn; returns their cores (() if not pinned).

    Only a pool with a worker for every core this process may use is pinned: with fewer
    (a study's several runs at a time on a larger machine, each a share of the cores),
    every process would hold its workers to the same first cores and leave the others
    idle.
    """
    if not hasattr(os, "sched_getaffinity"):
        return ()
    cores = sorted(os.sched_getaffinity(0))
    if count < max(2, len(cores)):
        return ()
    return pin(pool_workers(started_before, count), cores)
