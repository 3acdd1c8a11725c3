"""The run command: bad input gets one line and exit code 2; the result file follows
DATASET.md; a run that goes unstable is recorded as failed."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from taichi_sph import __version__
from taichi_sph.cli import build_parser, config_from_args, main
from taichi_sph.config import scheme_preset
from taichi_sph.result_dataset import read_config, write_dataset
from taichi_sph.simulation import run
from taichi_sph.study import load_study

from .helpers import small_config

BAD_ARGUMENTS = {
    "light not below heavy": ["--density-light", "1000", "--density-heavy", "1000"],
    "light above heavy": ["--density-light", "1100"],
    "negative density": ["--density-light", "-5"],
    "zero density": ["--density-heavy", "0"],
    "nx below minimum": ["--nx", "10"],
    "nx not giving whole rows": ["--nx", "105"],
    "depth ratio zero": ["--depth-ratio", "0"],
    "depth ratio above one": ["--depth-ratio", "1.2"],
    "negative end time": ["--t-star-end", "-1"],
    "zero end time": ["--t-star-end", "0"],
    "negative snapshot": ["--snapshots", "-1"],
    "unwritable output": ["--out", "/proc/forbidden/run.nc"],
    "output is a directory": ["--out", "/tmp"],
}


@pytest.mark.parametrize("label", BAD_ARGUMENTS)
def test_bad_input_is_one_line_and_exit_2(label, one_line_error, tmp_path):
    args = ["run", "lock-exchange", "--quiet"] + BAD_ARGUMENTS[label]
    if "--out" not in args:
        args += ["--out", str(tmp_path / "never.nc")]
    assert main(args) == 2
    one_line_error()
    assert not (tmp_path / "never.nc").exists()


def test_unknown_arch_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["run", "lock-exchange", "--arch", "tpu"])
    assert exit_info.value.code == 2
    assert "invalid choice" in capsys.readouterr().err


def test_console_script_prints_no_traceback():
    out = subprocess.run(
        [sys.executable, "-m", "taichi_sph.cli", "run", "lock-exchange", "--nx", "10"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
    assert "nx must be at least" in out.stderr


@pytest.fixture(scope="module")
def tiny_run():
    config = small_config(
        case={"nx": 40},
        scheme={"settle_steps": 40},
        output={"t_star_end": 0.2, "output_interval": 0.1, "snapshot_t_star": (0.0, 0.2)},
    )
    return config, run(config)


def test_dataset_follows_the_contract(tiny_run, tmp_path):
    config, result = tiny_run
    path = write_dataset(result.dataset, tmp_path / "run.nc")
    assert not list(tmp_path.glob(".*tmp")), "temporary file left behind"
    ds = xr.open_dataset(path)
    for name in (
        "front_position",
        "current_depth",
        "interface_height",
        "pressure",
        "dense_fraction",
        "bed_pressure",
        "kinetic_energy",
        "potential_energy",
        "compression_energy",
        "front_speed",
        "froude_number",
        "particle_x",
        "particle_z",
        "particle_phase",
        "particle_pressure",
        "particle_speed",
    ):
        assert name in ds, name
    for name, variable in ds.variables.items():  # CF: no units on strings
        assert "long_name" in variable.attrs, name
        assert ("units" in variable.attrs) == (variable.dtype.kind in "fiu"), name
    assert ds.pressure.dims == ("t_star", "z", "x")
    assert ds.front_position.dims == ("current", "t_star")
    assert list(ds.current.values) == ["dense", "light"]
    assert ds.z.attrs["positive"] == "up"
    for attr in (
        "density_light",
        "density_heavy",
        "density_ratio",
        "depth_ratio",
        "tank_length",
        "tank_depth",
        "gravity",
        "nx",
        "nz",
        "particle_spacing",
        "smoothing_length",
        "alpha",
        "reference_pressure",
        "sound_speed_factor",
        "boundary_beta",
        "xsph_eps",
        "shepard_interval",
        "settle_steps",
        "scheme",
        "arch",
        "precision",
        "package_version",
        "git_commit",
        "wall_time",
        "cpu_threads",
        "steps",
        "status",
        "run_config_json",
    ):
        assert attr in ds.attrs, attr
    assert ds.attrs["Conventions"] == "CF-1.10"
    assert ds.attrs["status"] == "completed"
    assert ds.attrs["cpu_threads"] == 1  # 160 fluid particles, no threads asked: one
    assert read_config(ds) == config
    np.testing.assert_allclose(ds.t_star.values, [0.0, 0.1, 0.2])
    phase = ds.particle_phase.sel(snapshot=0.0).values
    assert set(np.unique(phase)) == {0, 1, 2}
    assert ds.sizes["x"] == 200 and ds.sizes["z"] == 20


def test_unstable_run_is_recorded_as_failed(tmp_path):
    # A density window far below the settling compression makes the first health
    # check fail: the run must stop, report why, and still produce a dataset.
    config = small_config(
        case={"nx": 40}, scheme={"settle_steps": 400, "max_density_deviation": 1e-6}
    )
    result = run(config)
    assert result.status.startswith("failed: density deviates")
    path = write_dataset(result.dataset, tmp_path / "failed.nc")
    ds = xr.open_dataset(path)
    assert ds.attrs["status"].startswith("failed:")
    assert np.isnan(ds.front_position).all()


def test_run_with_the_improved_scheme_records_it(tmp_path, capsys):
    # --scheme improved takes the preset's own defaults (no settling) and the
    # file records the preset by name and in full
    out = tmp_path / "improved.nc"
    argv = ["run", "tank", "--nx", "40", "--scheme", "improved", "--t-star-end", "0.05"]
    assert main([*argv, "--output-interval", "0.05", "--quiet", "--out", str(out)]) == 0
    ds = xr.open_dataset(out)
    assert ds.attrs["scheme"] == "improved"
    scheme = read_config(ds).scheme
    assert scheme.wall_model == "dummy" and scheme.settle_steps == 0


def test_set_reaches_any_field_by_the_road_of_a_study_file(tmp_path):
    # --set goes through the same apply-and-validate road as a study file's values, so
    # a command line and a study point with the same settings are the same run.
    argv = [
        "run",
        "lock-exchange",
        "--scheme",
        "improved",
        "--set",
        "scheme.density_diffusion=0.1",
        "--set",
        "scheme.pressure_gradient=monaghan",
        "--set",
        "output.snapshot_t_star=[0.0, 1.0]",
    ]
    config = config_from_args(build_parser().parse_args(argv))
    assert config.scheme == scheme_preset(
        "improved", density_diffusion=0.1, pressure_gradient="monaghan"
    )
    assert config.output.snapshot_t_star == (0.0, 1.0)
    study = tmp_path / "one.toml"
    study.write_text(
        '[base]\nscheme = { name = "improved", density_diffusion = 0.1, '
        'pressure_gradient = "monaghan" }\noutput = { snapshot_t_star = [0.0, 1.0] }\n'
    )
    assert load_study(study).points[0].config == config


@pytest.mark.parametrize(
    ("setting", "message"),
    [
        ("scheme.nope=1", "unknown key(s) in 'scheme': nope"),
        ("nodot=1", "expected SECTION.FIELD=VALUE"),
        ("scheme.xsph_eps=2", "xsph_eps must lie in [0, 1]"),
        ("case.nx=many", "case.nx must be int"),
    ],
)
def test_a_bad_set_is_one_line(setting, message, one_line_error, tmp_path):
    out = tmp_path / "never.nc"
    assert main(["run", "lock-exchange", "--set", setting, "--out", str(out)]) == 2
    assert message in one_line_error()
    assert not out.exists()


def test_cli_polish(tmp_path, capsys, one_line_error):
    # --version; bare taichi-sph lists the commands; a typo gets the nearest key; the
    # default result file is named for the run, and an existing one is not replaced
    with pytest.raises(SystemExit) as version:
        main(["--version"])
    assert version.value.code == 0
    assert capsys.readouterr().out.strip() == f"taichi-sph {__version__}"
    assert main([]) == 2
    listing = capsys.readouterr().out
    assert all(name in listing for name in ("run", "study", "snapshot", "report", "bench"))
    assert main(["run", "lock-exchange", "--set", "scheme.wall_mdel=dummy"]) == 2
    assert "wall_mdel (did you mean 'wall_model'?)" in one_line_error()
    out = tmp_path / "run.nc"
    out.write_bytes(b"an earlier result")
    assert main(["run", "lock-exchange", "--out", str(out)]) == 2
    assert "exists: --force to replace it" in one_line_error()
    assert out.read_bytes() == b"an earlier result"


def test_the_default_result_file_is_named_for_the_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = ["run", "lock-exchange", "--nx", "40", "--settle-steps", "20", "--t-star-end", "0.1"]
    assert main([*argv, "--quiet"]) == 0
    assert (tmp_path / "results" / "lock-exchange_s0.910_nx40_dh1.00_paper.nc").is_file()


def test_a_closed_pipe_ends_the_command_quietly():
    process = subprocess.Popen(
        [sys.executable, "-m", "taichi_sph.cli", "study", "show", "paper-convergence"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    process.stdout.close()  # like "| head" that has stopped reading
    _, err = process.communicate(timeout=60)
    assert err == b""
    assert process.returncode in (0, 141)


def test_the_commit_is_taken_only_from_the_packages_own_checkout(tmp_path):
    # the package installed into a virtual environment inside a user's own repository
    # must not record the user's commit
    import shutil

    import taichi_sph

    user_repo = tmp_path / "my-project"
    site = user_repo / ".venv" / "lib" / "site-packages"
    shutil.copytree(Path(taichi_sph.__file__).parent, site / "taichi_sph")
    for argv in (
        ["init", "-q"],
        ["add", "-A"],
        ["-c", "user.email=a@b", "-c", "user.name=a", "commit", "-qm", "user's work"],
    ):
        subprocess.run(["git", *argv], cwd=user_repo, check=True, capture_output=True)
    code = "from taichi_sph.result_dataset import git_commit; print(git_commit())"
    out = subprocess.run(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "PYTHONPATH": str(site)},
    )
    assert out.stdout.strip() == "unknown"


def test_results_are_readable_by_the_group_as_the_umask_says(tiny_reference, tmp_path):
    previous = os.umask(0o022)
    try:
        path = write_dataset(tiny_reference, tmp_path / "run.nc")
    finally:
        os.umask(previous)
    assert path.stat().st_mode & 0o777 == 0o644


def test_a_run_too_short_for_a_front_speed_says_why(tmp_path, capsys):
    # to t* = 0.5 the front never reaches 1 H from the gate: no speed, and the last
    # line says why instead of printing "nan"
    argv = ["run", "lock-exchange", "--nx", "40", "--settle-steps", "10", "--t-star-end", "0.5"]
    assert main([*argv, "--quiet", "--out", str(tmp_path / "short.nc")]) == 0
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last.endswith("Fr dense not measured (the front spent fewer than 3 outputs 1-4 H out)")
    assert "nan" not in last
