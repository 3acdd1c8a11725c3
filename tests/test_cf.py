"""Result files the field's tools read: the IOOS compliance checker finds no CF-1.10
error in a run file or in ``study.nc``, and cf_xarray finds the axes."""

import json
import warnings

import cf_xarray  # noqa: F401 (registers the .cf accessor)
import numpy as np
import pytest
import xarray as xr

with warnings.catch_warnings():  # the checker's own deprecation notices
    warnings.simplefilter("ignore", DeprecationWarning)
    from compliance_checker.runner import CheckSuite, ComplianceChecker

from taichi_sph.result_dataset import write_dataset
from taichi_sph.study import run_study

from .helpers import TINY_STUDY

ACCEPTED_WARNINGS = {"§4.2 Longitude Coordinate"}
"""The checker takes any coordinate with ``axis = "X"`` for a longitude and warns that
``m`` is no unit of longitude: the tank's x is a length, as DATASET.md asks."""


def cf_findings(path, tmp_path) -> tuple[list, list]:
    """(errors, warnings) of ``compliance-checker -t cf:1.10 -c strict`` on ``path``."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        CheckSuite.load_all_available_checkers()
    report = tmp_path / f"{path.stem}-cf.json"
    ComplianceChecker.run_checker(
        str(path),
        ["cf:1.10"],
        verbose=0,
        criteria="strict",
        output_filename=str(report),
        output_format="json",
    )
    result = json.loads(report.read_text())["cf:1.10"]

    def failed(level: str) -> list:
        return [
            (check["name"], check["msgs"])
            for check in result[f"{level}_priorities"]
            if check["value"][0] < check["value"][1]
        ]

    return failed("high"), failed("medium")


@pytest.fixture(scope="module")
def study_file_path(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cf-study")
    path = folder / "two.toml"
    # improved-0.6: the 0.7 preset at half the sound speed fails the tiny tank's 20
    # settling steps against the gate (docs/validation.md section 5)
    path.write_text(TINY_STUDY + '\n[axes]\n"scheme.name" = ["paper", "improved-0.6"]\n')
    return run_study(path, out=folder / "out", progress=False)


def test_a_run_file_has_no_cf_error(tiny_reference, tmp_path):
    path = write_dataset(tiny_reference, tmp_path / "run.nc")
    errors, warnings = cf_findings(path, tmp_path)
    assert errors == []
    assert {name for name, _ in warnings} <= ACCEPTED_WARNINGS


def test_study_nc_has_no_cf_error_and_keeps_each_runs_provenance(study_file_path, tmp_path):
    errors, warnings = cf_findings(study_file_path, tmp_path)
    assert errors == []
    assert {name for name, _ in warnings} <= ACCEPTED_WARNINGS
    with xr.open_dataset(study_file_path) as ds:
        assert (ds.status == "completed").all()
        assert (ds.package_version != "").all() and (ds.steps > 0).all()
        assert np.isfinite(ds.wall_time).all() and (ds.cpu_threads >= 1).all()
        assert "taichi-sph" in ds.attrs["source"] and ds.attrs["history"]


def test_cf_xarray_finds_the_axes_and_strings_read_back_as_strings(tiny_reference, tmp_path):
    path = write_dataset(tiny_reference, tmp_path / "run.nc")
    with xr.open_dataset(path) as ds:
        assert ds.cf.axes == {"X": ["x"], "Z": ["z"]}
        assert ds.froude_number.sel(current="dense").size == 1
        assert "_FillValue" not in ds.t_star.encoding and "_FillValue" not in ds.x.encoding
        assert ds.particle_phase.attrs["flag_values"].dtype == np.int8


def test_two_identical_runs_differ_only_in_wall_time(tiny_reference, tmp_path):
    # the history attribute carries no time stamp: same input, same bytes but wall_time
    from .helpers import differences_besides_wall_time

    first = write_dataset(tiny_reference, tmp_path / "a.nc")
    second = write_dataset(tiny_reference, tmp_path / "b.nc")
    assert differences_besides_wall_time(first, second) == []
