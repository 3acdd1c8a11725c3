"""What the subcommands share: argument types, one-line errors, exit codes."""

from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

from ..config import ARCHES, NEIGHBOUR_LAYOUTS, PRECISIONS, ConfigError, RuntimeConfig

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


def number(text: str) -> float:
    """A finite float (argparse type)."""
    try:
        value = float(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from error
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def floats(text: str) -> tuple[float, ...]:
    """Comma-separated finite floats (argparse type)."""
    try:
        return tuple(number(v) for v in text.split(",") if v.strip())
    except argparse.ArgumentTypeError as error:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated finite numbers, got {text!r}"
        ) from error


def one_line(message: object) -> str:
    """``message`` with line breaks shown as ``\\n``, so every error is one line."""
    return str(message).replace("\r", "\\r").replace("\n", "\\n")


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``taichi-sph run: error: ...``, exit code 2)."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"{one_line(self.prog)}: error: {one_line(message)}\n")


def add_runtime_options(parser: argparse.ArgumentParser) -> None:
    """``--arch``, ``--precision``, ``--threads``, ``--neighbour-layout`` and
    ``--no-pin-threads``, defaults from :class:`RuntimeConfig`."""
    defaults = RuntimeConfig()
    parser.add_argument("--arch", choices=ARCHES, default=defaults.arch)
    parser.add_argument("--precision", choices=PRECISIONS, default=defaults.precision)
    parser.add_argument(
        "--threads",
        type=int,
        default=None,
        help="CPU threads (default: one per 2,000 fluid particles, at most all cores)",
    )
    parser.add_argument(
        "--neighbour-layout",
        choices=NEIGHBOUR_LAYOUTS,
        default=defaults.neighbour_layout,
        help="the neighbour lists in memory: the same lists, results the same to round-off "
        "(default auto: rows on the CPU, columns on a GPU)",
    )
    parser.add_argument(
        "--no-pin-threads",
        dest="pin_threads",
        action="store_false",
        default=defaults.pin_threads,
        help="leave Taichi's CPU worker threads free to share a core (default: each held "
        "to a core of its own, on Linux; the same results)",
    )


def check_writable(path: Path) -> None:
    """Fail early (ConfigError) if ``path`` cannot be written."""
    if path.is_dir():
        raise ConfigError(f"output path {path} is a directory; give a file name")
    parent = path.parent if str(path.parent) else Path(".")
    try:
        parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=parent, prefix=".write-test-"):
            pass
    except OSError as error:
        raise ConfigError(f"cannot write to {parent}: {error.strerror or error}") from error
