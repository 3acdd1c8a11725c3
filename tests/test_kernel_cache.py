"""The lock file a killed process leaves in Taichi's kernel cache is removed, and a live
holder's is waited for."""

import os
import subprocess
import sys
import textwrap
import time

from taichi_sph.kernel_cache import LOCK_NAME, STALE_LOCK_SECONDS, release_stale_lock


class FakeClock:
    """A clock that :meth:`sleep` advances, calling ``on_sleep`` each time."""

    def __init__(self, now: float, on_sleep=None) -> None:
        self.now, self.on_sleep, self.sleeps = now, on_sleep, 0

    def time(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += seconds
        self.sleeps += 1
        if self.on_sleep is not None:
            self.on_sleep(self)


def plant_lock(folder, age: float):
    """A lock file in ``folder`` whose time is ``age`` seconds ago."""
    lock = folder / LOCK_NAME
    lock.touch()
    then = time.time() - age
    os.utime(lock, (then, then))
    return lock


def test_a_stale_lock_is_removed_at_once(tmp_path):
    lock = plant_lock(tmp_path, 60.0)
    clock = FakeClock(time.time())
    assert release_stale_lock(tmp_path, clock=clock.time, sleep=clock.sleep)
    assert not lock.exists()
    assert clock.sleeps == 0


def test_a_live_holders_lock_is_waited_for_and_left_to_it(tmp_path):
    # the holder releases its lock after three looks, as Taichi does within milliseconds
    lock = plant_lock(tmp_path, 0.0)

    def holder_releases(clock):
        if clock.sleeps == 3:
            lock.unlink()

    clock = FakeClock(time.time(), holder_releases)
    assert not release_stale_lock(tmp_path, clock=clock.time, sleep=clock.sleep)
    assert clock.sleeps == 3


def test_a_lock_dated_in_the_future_is_removed_once_watched_for_the_stale_age(tmp_path):
    # a file system whose clock runs ahead: the lock's age never grows, so it is judged
    # by how long it has been watched unchanged
    lock = plant_lock(tmp_path, -3600.0)
    clock = FakeClock(time.time())
    assert release_stale_lock(tmp_path, clock=clock.time, sleep=clock.sleep)
    assert not lock.exists()
    assert clock.now - time.time() >= STALE_LOCK_SECONDS - 0.1


def test_no_lock_or_no_cache_folder_is_nothing_to_do(tmp_path):
    assert not release_stale_lock(tmp_path)
    assert not release_stale_lock(tmp_path / "missing")


def test_taichi_starts_and_stops_without_warnings_after_a_killed_process(tmp_path):
    # A stale lock before the start (a process killed earlier) and another one left
    # while this process runs (one killed meanwhile): Taichi, started by the package,
    # neither warns nor loses its cache, whose index it reads at the start and writes
    # at the end. Without the package's release, Taichi prints "Lock ... failed" twice.
    cache = tmp_path / "ticache"
    cache.mkdir()
    plant_lock(cache, 60.0)
    script = textwrap.dedent(
        f"""
        import os, time
        import taichi as ti
        from taichi_sph import runtime
        from taichi_sph.config import RuntimeConfig

        runtime.init(RuntimeConfig(arch="cpu", threads=1))
        field = ti.field(ti.f32, 4)

        @ti.kernel
        def fill():
            for i in field:
                field[i] = i

        fill()
        lock = os.path.join({str(cache)!r}, {LOCK_NAME!r})
        open(lock, "w").close()
        then = time.time() - 60.0
        os.utime(lock, (then, then))
        """
    )
    program = tmp_path / "program.py"  # Taichi reads a kernel's source from its file
    program.write_text(script)
    env = {**os.environ, "TI_OFFLINE_CACHE_FILE_PATH": str(cache)}
    done = subprocess.run(
        [sys.executable, str(program)], env=env, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    assert "Lock" not in done.stderr, done.stderr
    assert not (cache / LOCK_NAME).exists()
    assert (cache / "ticache.tcb").is_file()  # the index was written at the end
