"""One writer at a time: an advisory lock (``fcntl.flock``) on a lock file, held for a
whole study or run. The kernel releases it when its holder dies, so a lock left by a
killed process is taken over (and said so); a live holder is named by its PID."""

from __future__ import annotations

import fcntl
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from .errors import ConfigError


class Busy(ConfigError):
    """Another live process holds the lock."""


def _holder(fd: int) -> int | None:
    os.lseek(fd, 0, os.SEEK_SET)
    text = os.read(fd, 64).decode("ascii", "replace").strip()
    return int(text) if text.isdigit() else None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@contextmanager
def exclusive(lock_file: Path, what: str) -> Iterator[str | None]:
    """Hold ``lock_file`` for the body; yields a note when a dead holder's lock was taken
    over (else ``None``). Raises :class:`Busy` (one line naming the holder's PID and
    ``what`` is locked) if another process holds it, or :class:`ConfigError` if the lock
    file cannot be made."""
    try:
        fd = os.open(lock_file, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as error:
        raise ConfigError(f"cannot lock {what}: {lock_file}: {error.strerror or error}") from error
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(fd)
            raise Busy(
                f"{what} is in use by process {holder if holder is not None else '(unknown)'} "
                f"(lock {lock_file}); wait for it to finish or stop it"
            ) from None
        previous = _holder(fd)
        note = None
        if previous is not None and previous != os.getpid() and not _alive(previous):
            note = f"took over the lock of {what} left by process {previous} (no longer running)"
        os.ftruncate(fd, 0)
        os.lseek(fd, 0, os.SEEK_SET)
        os.write(fd, f"{os.getpid()}\n".encode())
        try:
            yield note
        finally:
            os.ftruncate(fd, 0)
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)
