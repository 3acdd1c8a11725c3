"""The command line's parser and error handling: one builder and one handler per
subcommand, each failure one line (exit codes in :mod:`taichi_sph.cli`)."""

from __future__ import annotations

import argparse
import sys

from ..config import ArchUnavailable, ConfigError
from . import bench, report, run, snapshot, study
from .common import EXIT_FAILED, EXIT_USAGE, Parser, one_line

COMMANDS = {"run": run, "study": study, "snapshot": snapshot, "report": report, "bench": bench}
"""Each subcommand's module: ``add_parser(commands)`` and ``command(args) -> exit code``."""


def build_parser() -> argparse.ArgumentParser:
    """The ``taichi-sph`` command line, one builder per subcommand."""
    parser = Parser(prog="taichi-sph", description="Two-phase WCSPH lock-exchange solver (Taichi).")
    commands = parser.add_subparsers(dest="command", required=True)
    for module in COMMANDS.values():
        module.add_parser(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``taichi-sph`` console script."""
    args = build_parser().parse_args(argv)
    try:
        return COMMANDS[args.command].command(args)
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
