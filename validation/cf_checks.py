"""Both CF checkers on a tiny run file and on the ``study.nc`` of a two-point study.

    python validation/cf_checks.py

The IOOS ``compliance-checker`` (``-t cf:1.10 -c strict``, also run by
``tests/test_cf.py``) checks the files as written. ``cfchecks`` (the cfchecker package,
needs the udunits2 C library, so it is not in the ``test`` extra) knows CF versions up
to 1.8 only: it is run on a copy whose ``Conventions`` reads ``CF-1.8``, which is the
strictest check it can make of these files. Nothing is downloaded: cfchecks is given
the standard name table that compliance-checker ships, and empty area-type and region
tables (the files use neither). Prints each checker's errors and warnings.
"""

import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import compliance_checker
import netCDF4

STUDY = """\
description = "a two-point study for the CF checkers"
cost = "seconds"

[base]
case = { name = "lock-exchange", nx = 40 }
scheme = { settle_steps = 20 }
output = { t_star_end = 0.2, output_interval = 0.1, snapshot_t_star = [0.0, 0.2] }

[axes]
"scheme.name" = ["paper", "improved"]
"""


def taichi_sph(*arguments: str) -> None:
    subprocess.run(["taichi-sph", *arguments, "--quiet"], check=True)


STANDARD_NAMES = Path(compliance_checker.__file__).parent / "data" / "cf-standard-name-table.xml"
EMPTY_TABLES = {
    f"{table}.xml": f"<{table}><version_number>0</version_number><date>-</date></{table}>"
    for table in ("area_type_table", "standard_region_table")
}


def compliance_checker_findings(path: Path, folder: Path) -> tuple[int, int]:
    """(errors, warnings): failed high and medium priority checks."""
    report = folder / f"{path.stem}-ioos.json"
    subprocess.run(
        ["compliance-checker", "-t", "cf:1.10", "-c", "strict", "-f", "json"]
        + ["-o", str(report), str(path)],
        capture_output=True,
    )
    result = json.loads(report.read_text())["cf:1.10"]
    failed = {
        level: [c for c in result[f"{level}_priorities"] if c["value"][0] < c["value"][1]]
        for level in ("high", "medium")
    }
    for level, checks in failed.items():
        for check in checks:
            print(f"  compliance-checker {level}: {check['name']}: {'; '.join(check['msgs'])}")
    return len(failed["high"]), len(failed["medium"])


def cfchecks(path: Path, folder: Path) -> tuple[int, int]:
    """(errors, warnings) of cfchecks on a copy of ``path`` marked CF-1.8."""
    copy = folder / f"{path.stem}-cf18.nc"
    copy.write_bytes(path.read_bytes())
    with netCDF4.Dataset(copy, "a") as dataset:
        dataset.Conventions = "CF-1.8"
    for table, text in EMPTY_TABLES.items():
        (folder / table).write_text(text)
    report = subprocess.run(
        ["cfchecks", "-s", str(STANDARD_NAMES), "-a", str(folder / "area_type_table.xml")]
        + ["-r", str(folder / "standard_region_table.xml"), str(copy)],
        capture_output=True,
        text=True,
    ).stdout
    for line in report.splitlines():
        if line.startswith(("ERROR", "WARN")):
            print(f"  cfchecks: {line}")
    errors = int(re.search(r"ERRORS detected:\s*(\d+)", report).group(1))
    warnings = int(re.search(r"WARNINGS given:\s*(\d+)", report).group(1))
    return errors, warnings


def main() -> None:
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        run_file = folder / "run.nc"
        taichi_sph(
            "run",
            "lock-exchange",
            "--nx",
            "40",
            "--t-star-end",
            "0.2",
            "--set",
            "scheme.settle_steps=20",
            "--out",
            str(run_file),
        )
        study_file = folder / "cf-check.toml"
        study_file.write_text(STUDY)
        taichi_sph("study", str(study_file), "--out", str(folder / "study"))
        findings = {
            path.name: (compliance_checker_findings(path, folder), cfchecks(path, folder))
            for path in (run_file, folder / "study" / "study.nc")
        }
    for file, ((ioos_errors, ioos_warnings), (cf_errors, cf_warnings)) in findings.items():
        print(
            f"{file}: compliance-checker cf:1.10 strict {ioos_errors} errors, "
            f"{ioos_warnings} warnings; cfchecks (as CF-1.8) {cf_errors} errors, "
            f"{cf_warnings} warnings"
        )
    sys.exit(any(ioos[0] or cf[0] for ioos, cf in findings.values()))


if __name__ == "__main__":
    main()
