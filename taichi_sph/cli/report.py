"""``taichi-sph report STUDY_DIR``: the paper's figures and a table of a study."""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import EXIT_OK


def add_parser(commands) -> None:
    report = commands.add_parser(
        "report", help="the paper's figures and a table of a study (STUDY_DIR/report/)"
    )
    report.add_argument("study_dir", type=Path, help="a study directory (holding study.nc)")


def command(args: argparse.Namespace) -> int:
    from ..report import write_report

    print(write_report(args.study_dir))
    return EXIT_OK
