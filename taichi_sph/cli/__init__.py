"""Command line: ``taichi-sph run | study | snapshot | report | bench``, one module per
subcommand (its arguments and what it does), put together in :mod:`.app`.

Exit codes: 0 done; 1 a run or study that failed, or an error while writing (a full
disk); 2 bad input or an environment problem found before a run starts (one line on
standard error); 130 or 143 stopped by SIGINT or SIGTERM (continue with ``--resume``,
or by running the same study again). Only the standard library is imported before
``main`` has taken over SIGINT, so even an early Ctrl-C is one line.
"""

import os
import signal
import sys
import threading


def _interrupted(signum: int, frame: object) -> None:
    print("taichi-sph: interrupted", file=sys.stderr)
    raise SystemExit(128 + signum)


def _interrupted_while_starting(signum: int, frame: object) -> None:
    # During the imports an exception raised here may surface as an ImportError of a
    # C extension (numpy turns it into one): nothing has started, so exit at once.
    print("taichi-sph: interrupted", file=sys.stderr)
    sys.stderr.flush()
    os._exit(128 + signum)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``taichi-sph`` console script."""
    in_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, _interrupted_while_starting) if in_main_thread else None
    try:
        from .app import main as run

        if in_main_thread:
            signal.signal(signal.SIGINT, _interrupted)
        return run(argv)
    finally:
        if in_main_thread:
            signal.signal(signal.SIGINT, previous)


def build_parser():
    """The ``taichi-sph`` argument parser (:func:`.app.build_parser`)."""
    from .app import build_parser as build

    return build()


def config_from_args(args):
    """The configuration of parsed ``run`` arguments (:func:`.run.config_from_args`)."""
    from .run import config_from_args as build

    return build(args)
