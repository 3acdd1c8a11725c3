"""``taichi-sph export RUN.nc --vtk DIR``: a run file as ParaView/VTK files."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..config import ConfigError
from .common import EXIT_OK


def add_parser(commands) -> None:
    export = commands.add_parser(
        "export",
        help="write a run file's particle states and profiles as VTK files for ParaView",
        description="One .vtp per stored particle state and one .vti of the profile grid "
        "per output time, each series with a .pvd collection (open it in ParaView).",
    )
    export.add_argument("run_file", type=Path, help="a run's netCDF file")
    export.add_argument("--vtk", type=Path, required=True, metavar="DIR", help="output folder")


def command(args: argparse.Namespace) -> int:
    from ..vtk_export import export_vtk

    if not args.run_file.is_file():
        raise ConfigError(f"{args.run_file} is not a run file")
    if args.vtk.exists() and not args.vtk.is_dir():
        raise ConfigError(f"--vtk {args.vtk} exists and is not a folder")
    try:
        written = export_vtk(args.run_file, args.vtk)
    except (KeyError, ValueError, RuntimeError) as error:
        if isinstance(error, ConfigError):
            raise
        raise ConfigError(f"{args.run_file} is not a readable run file ({error})") from error
    except OSError as error:
        raise ConfigError(f"cannot write the VTK files into {args.vtk}: {error}") from error
    for path in written[:2]:
        print(path)
    print(f"{len(written) - 2} VTK files in {args.vtk}")
    return EXIT_OK
