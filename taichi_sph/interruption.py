"""SIGINT/SIGTERM as a request to stop between steps, not an exception mid-step.

A :class:`StopRequest` installed with :func:`stop_on_signals` records the first
signal; the time loop checks :attr:`StopRequest.requested` between steps, writes
a checkpoint and the results so far, and the process exits ``128 + signal``
(130 for SIGINT, 143 for SIGTERM).
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
INTERRUPTED = "interrupted"
"""Status of a run stopped by SIGINT/SIGTERM; its checkpoint continues it."""


class Interrupted(Exception):
    """Raised between two steps when a stop was requested (caught by the run layer)."""


class StopRequest:
    """The signal that asked the process to stop, if any, and who to tell."""

    def __init__(self) -> None:
        self.signal: int | None = None
        self._listeners: list[Callable[[int], None]] = []
        self._lock = threading.Lock()

    @property
    def requested(self) -> bool:
        """True once a stop signal arrived."""
        return self.signal is not None

    @property
    def exit_code(self) -> int:
        """``128 + signal number``: 130 for SIGINT, 143 for SIGTERM (0 if none)."""
        return 128 + self.signal if self.signal is not None else 0

    def add_listener(self, listener: Callable[[int], None]) -> None:
        """Call ``listener(signum)`` on every stop signal (e.g. to forward it to children)."""
        with self._lock:
            self._listeners.append(listener)

    def __call__(self, signum: int, frame: object = None) -> None:
        """The signal handler: remember the first signal, tell the listeners."""
        if self.signal is None:
            self.signal = signum
        with self._lock:
            listeners = list(self._listeners)
        for listener in listeners:
            listener(signum)

    def check(self) -> None:
        """Raise :class:`Interrupted` if a stop was requested."""
        if self.requested:
            raise Interrupted(signal.Signals(self.signal).name)


@contextmanager
def stop_on_signals(restore: bool = True) -> Iterator[StopRequest]:
    """Route SIGINT and SIGTERM to a fresh :class:`StopRequest` (main thread only);
    the previous handlers come back on exit, unless ``restore`` is false (a process
    whose work is done: a late signal is then only recorded, and cannot kill it while
    it reports; Python's shut-down puts the default action back, so such a process
    ignores the signals before it exits)."""
    stop = StopRequest()
    previous = {sig: signal.signal(sig, stop) for sig in STOP_SIGNALS}
    try:
        yield stop
    finally:
        if restore:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
