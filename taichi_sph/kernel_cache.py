"""Taichi's offline cache of compiled kernels: its folder, and the lock file a killed
process leaves in it.

Taichi guards the cache's index (``ticache.tcb``) with a lock file, ``ticache.lock``,
that a process creates (``O_CREAT | O_EXCL``) and deletes around each read or write of
the index: when it starts, and when it ends. A process killed in between (SIGKILL, the
out-of-memory killer, a cluster's pre-emption; the test suite's SIGKILLs left one on
the project's VM on 2026-12-22) leaves the file behind, and Taichi never removes it:
from then on every process tries for 0.25 s, prints two warnings ("Lock ... failed"),
and neither reads nor writes the cache, so every kernel is compiled again at every
start (a 40 x 4 improved-preset solver built and stepped once: 8.2-9.8 s instead of
2.7-3.9 s) until someone runs ``ti cache clean``, which deletes the whole cache.
:func:`release_stale_lock` removes such a file instead;
:func:`taichi_sph.runtime.init` calls it before Taichi starts and before it stops.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path

LOCK_NAME = "ticache.lock"
"""Taichi's lock file in the cache folder (Taichi 1.7's ``KernelCompilationManager``)."""
GUARD_NAME = "ticache.lock.taichi-sph"
"""A file this package locks (``flock``) while it decides whether Taichi's lock is
stale, so that two of its processes never both remove one (the second could remove a
lock a third had just taken)."""
STALE_LOCK_SECONDS = 5.0
"""Age of the lock file past which its holder is taken to be dead, s. A live holder
keeps it for a few milliseconds (5 ms for each read of this project's 580 kB index,
measured with ``strace``); Taichi itself gives up after 5 tries 50 ms apart."""
POLL_SECONDS = 0.05
"""Interval between looks at a lock that is not stale yet, s."""


def cache_folder(options: dict) -> Path:
    """The folder Taichi will cache kernels in, given the ``ti.init`` ``options``: the
    option ``offline_cache_file_path``, else the environment variable
    ``TI_OFFLINE_CACHE_FILE_PATH``, else Taichi's default (``~/.cache/taichi/ticache``)."""
    folder = options.get("offline_cache_file_path") or os.environ.get("TI_OFFLINE_CACHE_FILE_PATH")
    if not folder:
        from taichi.lang import impl

        folder = impl.default_cfg().offline_cache_file_path
    return Path(folder).expanduser()


@contextlib.contextmanager
def _guarded(folder: Path) -> Iterator[None]:
    """Hold this package's guard on ``folder`` (no guard where ``fcntl`` is missing)."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no guard
        yield
        return
    with open(folder / GUARD_NAME, "a") as guard:
        fcntl.flock(guard, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(guard, fcntl.LOCK_UN)


def release_stale_lock(
    folder: Path,
    stale_after: float = STALE_LOCK_SECONDS,
    clock: Callable[[], float] = time.time,
    sleep: Callable[[float], None] = time.sleep,
) -> bool:
    """Remove Taichi's cache lock in ``folder`` once it is stale: ``stale_after`` seconds
    old, or watched unchanged that long (a clock that disagrees with the file system's).

    A younger lock is waited for (looked at every :data:`POLL_SECONDS`) until it goes,
    as a live holder's does within milliseconds, or grows stale. Returns True if a
    stale lock was removed; False where there is no lock, or it could not be removed
    (a read-only cache: Taichi then warns as before).
    """
    lock = folder / LOCK_NAME
    watched, since = None, clock()
    while True:
        try:
            seen = lock.stat()
        except OSError:  # no lock (or an unreadable folder)
            return False
        if (seen.st_ino, seen.st_mtime_ns) != watched:
            watched, since = (seen.st_ino, seen.st_mtime_ns), clock()
        now = clock()
        if now - seen.st_mtime < stale_after and now - since < stale_after:
            sleep(POLL_SECONDS)
            continue
        try:
            with _guarded(folder):
                current = lock.stat()
                if (current.st_ino, current.st_mtime_ns) == watched:
                    lock.unlink()
                    return True
        except OSError:  # another process removed it meanwhile, or a read-only cache
            return False
