"""``taichi-sph study``: run a study grid; ``study list``, ``study show NAME``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..config import ConfigError
from .common import EXIT_FAILED, EXIT_OK


def add_parser(commands) -> None:
    study = commands.add_parser(
        "study",
        help="run a study grid (or: study list, study show NAME)",
        description="Run every point of a study into DIR/runs/<run_id>.nc and DIR/study.nc; "
        "'taichi-sph study list' lists the predefined studies, 'taichi-sph study show NAME' "
        "prints a study's grid.",
    )
    study.add_argument("target", help="a predefined study name or a TOML file; or list, show")
    study.add_argument("name", nargs="?", help="the study to show (with 'show')")
    study.add_argument(
        "--out", type=Path, default=None, help="study directory (default results/<study name>)"
    )
    study.add_argument(
        "--workers",
        type=int,
        default=None,
        help="runs at a time, sharing the cores as threads (default: one per core, as many "
        "as there are runs and the memory holds; 1 with --scheduler)",
    )
    study.add_argument(
        "--scheduler",
        default=None,
        help="address of a dask.distributed scheduler, e.g. tcp://host:8786",
    )
    study.add_argument("--force", action="store_true", help="rerun completed runs too")
    study.add_argument("--quiet", action="store_true", help="no progress output")


def _study_list() -> int:
    from ..study import load_study, study_files

    print(f"{'name':<22} {'runs':>4} {'particles':>9}  description / cost")
    for name in study_files():
        study = load_study(name)
        print(
            f"{name:<22} {len(study.points):>4} {study.largest_particle_count:>9}  "
            f"{study.description}\n{'':<38}{study.cost}"
        )
    return EXIT_OK


def _study_show(name: str | None) -> int:
    from ..study import load_study

    if not name:
        raise ConfigError("study show needs a study name or file")
    study = load_study(name)
    print(f"{study.name}: {study.description} ({study.cost})")
    for point in study.points:
        case = point.config.case
        print(
            f"  {point.run_id:<40} s={case.density_ratio:.3f} nx={case.nx} nz={case.nz} "
            f"D/H={case.depth_ratio:g} t*_end={point.config.output.t_star_end:g}"
        )
    return EXIT_OK


def command(args: argparse.Namespace) -> int:
    from ..interruption import stop_on_signals
    from ..study import load_study, open_study, run_study

    if args.target == "list":
        return _study_list()
    if args.target == "show":
        return _study_show(args.name)
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {args.workers}")
    study = load_study(args.target)
    out = args.out if args.out is not None else Path("results") / study.name
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out} exists and is not a directory")
    with stop_on_signals() as stop:
        path = run_study(
            args.target,
            out=out,
            workers=args.workers,
            scheduler=args.scheduler,
            force=args.force,
            progress=not args.quiet,
            stop=stop,
        )
    with open_study(path) as ds:
        completed = int(ds.attrs["completed"])
        total = int(ds.attrs["runs"])
    print(f"{completed}/{total} runs completed: {path}", file=sys.stderr)
    if stop.requested:
        print("taichi-sph: stopped; rerun the same command to continue", file=sys.stderr)
        return stop.exit_code
    return EXIT_OK if completed == total else EXIT_FAILED
