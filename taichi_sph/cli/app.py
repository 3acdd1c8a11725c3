"""The command line's parser and error handling: one builder and one handler per
subcommand, each failure one line (exit codes in :mod:`taichi_sph.cli`)."""

from __future__ import annotations

import argparse
import os
import signal
import sys

from .. import __version__
from ..config import ArchUnavailable, ConfigError
from . import bench, export, report, run, snapshot, study
from .common import EXIT_FAILED, EXIT_USAGE, Parser, one_line

EXIT_BROKEN_PIPE = 128 + signal.SIGPIPE
"""What a command killed by SIGPIPE would exit with, as ``git log | head`` does."""
COMMANDS = {
    "run": run,
    "study": study,
    "snapshot": snapshot,
    "export": export,
    "report": report,
    "bench": bench,
}
"""Each subcommand's module: ``add_parser(commands)`` and ``command(args) -> exit code``."""


def build_parser() -> argparse.ArgumentParser:
    """The ``taichi-sph`` command line, one builder per subcommand."""
    parser = Parser(prog="taichi-sph", description="Two-phase WCSPH lock-exchange solver (Taichi).")
    parser.add_argument("--version", action="version", version=f"taichi-sph {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in COMMANDS.values():
        module.add_parser(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``taichi-sph`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:  # bare taichi-sph: the commands
        parser.print_help()
        return EXIT_USAGE
    try:
        return COMMANDS[args.command].command(args)
    except BrokenPipeError:  # e.g. "taichi-sph study show NAME | head": stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except (ConfigError, ArchUnavailable) as error:
        print(f"taichi-sph: error: {one_line(error)}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("taichi-sph: interrupted", file=sys.stderr)
        return 130
    except MemoryError:
        print("taichi-sph: error: out of memory (try a smaller --nx)", file=sys.stderr)
        return EXIT_FAILED
    except OSError as error:  # e.g. a full disk: earlier results and checkpoints are intact
        print(f"taichi-sph: error: {one_line(error)}", file=sys.stderr)
        return EXIT_FAILED
