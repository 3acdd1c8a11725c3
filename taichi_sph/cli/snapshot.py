"""``taichi-sph snapshot RUN.nc``: stored particle states to PNG (headless)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..config import ConfigError
from .common import EXIT_OK, number


def add_parser(commands) -> None:
    snapshot = commands.add_parser(
        "snapshot", help="render stored particle states of a run file to PNG (headless)"
    )
    snapshot.add_argument("run_file", type=Path, help="a run's netCDF file")
    which = snapshot.add_mutually_exclusive_group()
    which.add_argument(
        "--t-star", type=number, default=None, help="the snapshot at this t* (default: all)"
    )
    which.add_argument("--all", action="store_true", help="every stored snapshot (default)")
    snapshot.add_argument(
        "--color",
        "--colour",
        dest="colour",
        default="phase",
        choices=("phase", "pressure", "speed", "density"),
    )
    snapshot.add_argument(
        "--out",
        type=Path,
        default=None,
        help="folder for the PNGs (default: snapshots/ beside the run file), or with"
        " --t-star a .png file",
    )
    snapshot.add_argument(
        "--movie",
        type=Path,
        default=None,
        help="also write a movie of all snapshots (.gif, or .mp4 with taichi-sph[movies])",
    )


def command(args: argparse.Namespace) -> int:
    from ..rendering import save_snapshots

    if args.run_file.is_dir():
        raise ConfigError(f"{args.run_file} is a folder; give a run file (.nc)")
    if not args.run_file.is_file():
        raise ConfigError(f"{args.run_file} does not exist")
    out = args.out if args.out is not None else args.run_file.parent / "snapshots"
    try:
        written = save_snapshots(args.run_file, out, args.t_star, args.colour, args.movie)
    except ConfigError:
        raise
    except (OSError, ValueError) as error:
        raise ConfigError(f"{args.run_file} is not a readable run file ({error})") from error
    for path in written:
        print(path)
    return EXIT_OK
