"""Headless snapshots: PNGs of the expected size showing both phases; clear errors."""

import os
import subprocess
import sys

import matplotlib.image as mpimg
import numpy as np
import pytest
import xarray as xr

from taichi_sph.cli import main
from taichi_sph.rendering import PHASE_COLOURS
from taichi_sph.result_dataset import write_dataset
from taichi_sph.simulation import run

from .helpers import small_config


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    config = small_config(
        case={"nx": 60},
        scheme={"settle_steps": 30},
        output={"t_star_end": 0.2, "output_interval": 0.1, "snapshot_t_star": (0.0, 0.2)},
    )
    return write_dataset(run(config).dataset, tmp_path_factory.mktemp("run") / "tiny.nc")


def colour_share(image: np.ndarray, hex_colour: str) -> float:
    rgb = np.array([int(hex_colour[k : k + 2], 16) / 255 for k in (1, 3, 5)])
    return float(np.mean(np.all(np.abs(image[..., :3] - rgb) < 0.02, axis=-1)))


def test_snapshots_render_headless_with_both_phases(run_file, tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["MPLBACKEND"] = ""
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "taichi_sph.cli",
            "snapshot",
            str(run_file),
            "--all",
            "--out",
            str(tmp_path),
            "--movie",
            str(tmp_path / "movie.gif"),
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    pngs = sorted(tmp_path.glob("*.png"))
    assert [p.name for p in pngs] == ["tiny_phase_t00.00.png", "tiny_phase_t00.20.png"]
    image = mpimg.imread(pngs[0])
    assert image.shape[1] == 1320 and 200 < image.shape[0] < 600  # 12 in at 110 dpi
    assert colour_share(image, PHASE_COLOURS[0]) > 0.01, "light fluid visible"
    assert colour_share(image, PHASE_COLOURS[1]) > 0.01, "dense fluid visible"
    assert (tmp_path / "movie.gif").stat().st_size > 10_000


@pytest.mark.parametrize("colour", ["pressure", "speed", "density"])
def test_continuous_colourings_are_not_blank(run_file, tmp_path, colour):
    assert (
        main(
            [
                "snapshot",
                str(run_file),
                "--t-star",
                "0.2",
                "--color",
                colour,
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    image = mpimg.imread(next(tmp_path.glob("*.png")))
    assert np.std(image[..., :3]) > 0.05


def test_not_a_run_file_is_one_line(tmp_path, capsys):
    bogus = tmp_path / "bogus.nc"
    bogus.write_text("not netCDF")
    assert main(["snapshot", str(bogus)]) == 2
    assert "is not a readable run file" in capsys.readouterr().err


def test_dataset_without_particles_names_what_is_missing(run_file, tmp_path, capsys):
    import xarray as xr

    stripped = tmp_path / "stripped.nc"
    xr.open_dataset(run_file).drop_vars(["particle_x"]).to_netcdf(stripped)
    assert main(["snapshot", str(stripped)]) == 2
    assert "lacks particle_x" in capsys.readouterr().err


def test_a_run_writes_frames_as_it_goes(tmp_path):
    frames = tmp_path / "frames"
    assert (
        main(
            [
                "run",
                "lock-exchange",
                "--nx",
                "60",
                "--settle-steps",
                "30",
                "--t-star-end",
                "0.2",
                "--snapshots",
                "0,0.2",
                "--frames",
                str(frames),
                "--quiet",
                "--out",
                str(tmp_path / "run.nc"),
            ]
        )
        == 0
    )
    pngs = sorted(frames.glob("*.png"))
    assert [p.name for p in pngs] == ["frame_phase_t00.00.png", "frame_phase_t00.20.png"]
    image = mpimg.imread(pngs[-1])
    assert colour_share(image, PHASE_COLOURS[0]) > 0.01
    assert colour_share(image, PHASE_COLOURS[1]) > 0.01


def test_a_snapshot_that_was_not_stored_is_an_error_naming_those_there_are(
    run_file, tmp_path, one_line_error
):
    # the file stores t* = 0 and 0.2: asking for 0.1 draws neither in its place
    assert main(["snapshot", str(run_file), "--t-star", "0.1", "--out", str(tmp_path)]) == 2
    assert "no snapshot at t* = 0.1; stored at t* = 0, 0.2" in one_line_error()
    assert not list(tmp_path.glob("*.png"))


def test_snapshot_files_carry_the_time_drawn(run_file, tmp_path, capsys):
    assert (
        main(["snapshot", str(run_file), "--t-star", "0.2000000001", "--out", str(tmp_path)]) == 0
    )
    assert [p.name for p in tmp_path.glob("*.png")] == ["tiny_phase_t00.20.png"]


def test_an_mp4_movie_has_a_frame_per_snapshot(run_file, tmp_path):
    import imageio_ffmpeg

    movie = tmp_path / "movie.mp4"
    assert main(["snapshot", str(run_file), "--out", str(tmp_path), "--movie", str(movie)]) == 0
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(movie))
    with xr.open_dataset(run_file) as ds:
        assert frames == ds.sizes["snapshot"]


def test_one_snapshot_goes_to_the_png_file_named(run_file, tmp_path):
    target = tmp_path / "figures" / "current.png"
    assert main(["snapshot", str(run_file), "--t-star", "0.2", "--out", str(target)]) == 0
    assert [p.name for p in tmp_path.rglob("*.png")] == ["current.png"]
    assert mpimg.imread(target).shape[1] == 1320


def test_a_png_file_for_every_snapshot_is_one_line(run_file, tmp_path, one_line_error):
    # several snapshots cannot share one file name: refused before anything is drawn
    assert main(["snapshot", str(run_file), "--out", str(tmp_path / "all.png")]) == 2
    assert "names one PNG file: give --t-star" in one_line_error()
    assert not list(tmp_path.iterdir())


@pytest.fixture()
def failed_run_file(run_file, tmp_path):
    # a run that failed between its two snapshots keeps the second as NaN
    with xr.open_dataset(run_file) as ds:
        failed = ds.load()
    for name in [v for v in failed.data_vars if "snapshot" in failed[v].dims]:
        if failed[name].dtype.kind == "f":
            failed[name].loc[{"snapshot": 0.2}] = np.nan
    failed.attrs["status"] = "failed: density deviates 31 % from rest at step 9; first offending"
    return write_dataset(failed, tmp_path / "failed.nc")


def test_a_snapshot_the_run_did_not_reach_is_an_error_saying_how_it_ended(
    failed_run_file, tmp_path, one_line_error
):
    argv = ["snapshot", str(failed_run_file), "--t-star", "0.2", "--out", str(tmp_path / "a.png")]
    assert main(argv) == 2
    message = one_line_error()
    assert "no snapshot at t* = 0.2; stored at t* = 0; the run ended failed: density" in message
    assert "first offending" not in message
    assert main(["snapshot", str(failed_run_file), "--out", str(tmp_path / "all")]) == 0
    assert [p.name for p in (tmp_path / "all").iterdir()] == ["failed_phase_t00.00.png"]
