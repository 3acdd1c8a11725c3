"""Study runner: grid expansion, run ids, combination, failures, resume, dask, bad input,
stop signals and damaged run files."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from taichi_sph.checkpoint import folder_for, step_files
from taichi_sph.cli import main
from taichi_sph.config import ConfigError, SimulationConfig
from taichi_sph.preflight import available_memory, cores, memory_estimate, runs_at_a_time
from taichi_sph.result_dataset import write_dataset
from taichi_sph.simulation import run
from taichi_sph.study import (
    Launcher,
    load_study,
    open_study,
    run_file_complete,
    run_file_problem,
    run_study,
    study_files,
)
from taichi_sph.study_file import tomllib
from taichi_sph.study_runner import failure_reason, longest_first

from .helpers import TINY_STUDY, assert_same_run


def tiny_study(tmp_path: Path, axes: str, extra: str = "", name: str = "tiny") -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(TINY_STUDY + "\n[axes]\n" + axes + "\n" + extra)
    return path


def test_predefined_studies_expand():
    names = set(study_files())
    assert {
        "quick",
        "paper-table1",
        "paper-convergence",
        "paper-partial-depth",
        "paper-static",
    } <= names
    quick = load_study("quick")
    ids = [p.run_id for p in quick.points]
    assert ids == [
        "lock-exchange_s0.976_nx200_dh1.00",
        "lock-exchange_s0.950_nx200_dh1.00",
        "lock-exchange_s0.910_nx200_dh1.00",
        "lock-exchange_s0.910_nx200_dh0.50",
    ]
    assert [p.run_id for p in load_study("quick").points] == ids, "ids are stable"
    # the file's description and cost, not a point's (a loop variable once shadowed them)
    written = tomllib.loads(quick.text)
    assert quick.description == written["description"] != ""
    assert quick.cost == written["cost"] != ""
    assert quick.points[0].config.case.density_light == 1000.0
    assert quick.points[0].config.case.density_heavy == 1025.0
    assert len(load_study("paper-convergence").points) == 15
    assert {p.config.case.depth_ratio for p in load_study("paper-partial-depth").points} == {
        0.35,
        0.5,
        0.7,
        1.0,
    }


def test_other_swept_fields_appear_in_the_run_id(tmp_path):
    study = load_study(tiny_study(tmp_path, '"scheme.xsph_eps" = [0.0, 0.5]'))
    assert [p.run_id for p in study.points] == [
        "lock-exchange_s0.910_nx40_dh1.00_xsph_eps0",
        "lock-exchange_s0.910_nx40_dh1.00_xsph_eps0.5",
    ]


def test_by_default_one_run_per_core_as_many_as_there_are_runs_and_the_memory_holds():
    configs = [SimulationConfig().replace(case={"nx": nx}) for nx in (40, 60, 80)]
    largest = memory_estimate(configs[-1])
    assert memory_estimate(configs[0]) < largest
    assert runs_at_a_time(configs, cores=2, available=10 * largest) == 2
    assert runs_at_a_time(configs, cores=8, available=10 * largest) == 3
    assert runs_at_a_time(configs, cores=8, available=2.5 * largest) == 2
    assert runs_at_a_time(configs, cores=8, available=0.5 * largest) == 1
    assert runs_at_a_time([], cores=8, available=largest) == 1


def test_a_study_says_how_many_runs_go_at_a_time(tmp_path, capsys):
    path = tiny_study(tmp_path, '"case.nx" = [40, 60]')
    todo = [point.config for point in load_study(path).points]
    chosen = runs_at_a_time(todo, cores(), available_memory())
    assert main(["study", str(path), "--out", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    assert f"2 run(s) to do, {chosen} at a time, {cores() // chosen} thread(s) each" in err
    assert main(["study", str(path), "--out", str(tmp_path / "out"), "--workers", "3"]) == 0
    assert "run(s) to do" not in capsys.readouterr().err  # both done: nothing to share out


def test_runs_of_different_resolutions_combine_on_shared_coordinates(tmp_path):
    path = tiny_study(
        tmp_path,
        '"case.nx" = [40, 60]\ndensity = [[950.0, 1000.0], [910.0, 1000.0]]',
        extra='[[extra]]\n"case.depth_ratio" = 0.5\n',
    )
    study_nc = run_study(path, out=tmp_path / "out", progress=False)
    ds = open_study(study_nc)
    assert list(ds.resolution.values) == [40, 60]
    assert list(ds.density_ratio.values) == [0.91, 0.95]
    assert list(ds.depth_ratio.values) == [0.5, 1.0]
    assert ds.front_position.dims == (
        "density_ratio",
        "resolution",
        "depth_ratio",
        "current",
        "t_star",
    )
    assert (ds.status.sel(depth_ratio=1.0) == "completed").all()
    assert ds.status.sel(depth_ratio=0.5, resolution=40, density_ratio=0.91) == "completed"
    assert ds.status.sel(depth_ratio=0.5, resolution=60, density_ratio=0.95) == "missing"
    assert np.isnan(ds.kinetic_energy.sel(depth_ratio=0.5, resolution=60, density_ratio=0.95)).all()
    one = ds.front_position.sel(current="dense", density_ratio=0.91, resolution=40, depth_ratio=1.0)
    assert one.dims == ("t_star",) and np.isfinite(one).all()
    run_file = xr.open_dataset(
        tmp_path
        / "out"
        / "runs"
        / f"{ds.run_id.sel(density_ratio=0.91, resolution=60, depth_ratio=1.0).item()}.nc"
    )
    np.testing.assert_array_equal(
        run_file.kinetic_energy.values,
        ds.kinetic_energy.sel(density_ratio=0.91, resolution=60, depth_ratio=1.0).values,
    )
    assert ds.froude_number.sel(current="dense", depth_ratio=1.0).to_pandas().shape == (2, 2)
    # DATASET.md: a long_name on every variable and units on every number, in the study
    # file too (CF: strings have no units)
    for name, variable in ds.variables.items():
        assert "long_name" in variable.attrs, name
        assert ("units" in variable.attrs) == (variable.dtype.kind in "fiu"), name
    assert ds.front_position.attrs["comment"] == run_file.front_position.attrs["comment"]


def test_other_swept_fields_become_study_dimensions(tmp_path):
    path = tiny_study(tmp_path, '"scheme.xsph_eps" = [0.0, 0.5]')
    ds = open_study(run_study(path, out=tmp_path / "out", progress=False))
    assert list(ds.xsph_eps.values) == [0.0, 0.5]
    assert (ds.status == "completed").all()
    assert not np.array_equal(
        ds.kinetic_energy.sel(xsph_eps=0.0).values, ds.kinetic_energy.sel(xsph_eps=0.5).values
    )


def test_failed_point_becomes_nan_without_breaking_the_study(tmp_path):
    path = tmp_path / "fail.toml"
    path.write_text(
        TINY_STUDY + '\n[axes]\n"case.nx" = [40, 60]\n'
        '\n[[extra]]\n"case.nx" = 80\n"scheme.max_density_deviation" = 1e-9\n'
    )
    assert main(["study", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 1
    ds = open_study(tmp_path / "out").squeeze(["density_ratio", "depth_ratio"])
    failed = ds.sel(resolution=80, max_density_deviation=1e-9)
    assert str(failed.status.item()).startswith("failed: density deviates")
    assert np.isnan(failed.front_position).all()
    assert (ds.status.sel(resolution=[40, 60], max_density_deviation=0.1) == "completed").all()
    assert np.isfinite(ds.front_position.sel(resolution=[40, 60], max_density_deviation=0.1)).all()


def test_killed_study_resumes_without_redoing_finished_runs(tmp_path):
    path = tiny_study(tmp_path, '"case.nx" = [40, 60, 80]')
    out = tmp_path / "out"
    runs = out / "runs"
    process = subprocess.Popen(
        [sys.executable, "-m", "taichi_sph.cli", "study", str(path), "--out", str(out), "--quiet"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.time() + 300
    while time.time() < deadline and not list(runs.glob("*.nc")):
        time.sleep(0.2)
    os.killpg(process.pid, signal.SIGKILL)  # the pool's workers die with it
    process.wait()
    finished = {p.name: p.stat().st_mtime_ns for p in runs.glob("*.nc")}
    assert 1 <= len(finished) < 3, finished
    (runs / "lock-exchange_s0.910_nx80_dh1.00.nc").write_bytes(b"CDF half a file")
    assert main(["study", str(path), "--out", str(out), "--quiet"]) == 0
    after = {p.name: p.stat().st_mtime_ns for p in runs.glob("*.nc")}
    assert len(after) == 3
    for name, mtime in finished.items():
        assert after[name] == mtime, f"{name} was rerun"
    assert not list(runs.glob(".*.tmp"))
    assert (open_study(out).status == "completed").all()


def test_dask_cluster_gives_the_same_study_file_as_the_local_pool(tmp_path):
    distributed = pytest.importorskip("distributed")
    path = tiny_study(tmp_path, '"case.nx" = [40, 60]')
    local = open_study(run_study(path, out=tmp_path / "local", progress=False)).load()
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=True, dashboard_address=None
    ) as cluster:
        remote = open_study(
            run_study(
                path, out=tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False
            )
        ).load()
    # the same data; only the wall time each run took and the threads it ran on differ
    # (two runs of one thread each here, the cluster's runs on the client's cores)
    made = ["wall_time", "cpu_threads"]
    xr.testing.assert_identical(
        local.drop_vars(made), remote.drop_vars(made).assign_attrs(local.attrs)
    )


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("description = 'x'\n[axes\n", "malformed TOML"),
        ("colour = 'red'\n", "unknown key.*colour"),
        ("[base]\ncase = { nx = 'many' }\n", "case.nx must be int"),
        ("[base]\ncase = { nx = 7 }\n", "nx must be at least"),
        ('[axes]\n"case.nx" = []\n', "non-empty array"),
        ("[axes]\ndensity = [[910.0]]\n", "light, heavy"),
        ('[axes]\n"case.wobble" = [1]\n', "unknown key.*wobble"),
    ],
)
def test_bad_study_files_name_file_and_key(tmp_path, capsys, content, message):
    path = tmp_path / "bad.toml"
    path.write_text(content)
    with pytest.raises(ConfigError, match=message):
        load_study(path)
    out = tmp_path / "never"
    assert main(["study", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0]
    assert not out.exists()


def test_unknown_study_lists_the_known_ones(capsys):
    assert main(["study", "no-such-study"]) == 2
    err = capsys.readouterr().err
    assert "unknown study 'no-such-study'" in err and "taichi-sph study list" in err
    assert main(["study", "quik"]) == 2
    assert "did you mean 'quick'?" in capsys.readouterr().err


def test_list_and_show(capsys):
    assert main(["study", "list"]) == 0
    listing = capsys.readouterr().out
    assert "paper-convergence" in listing and "36000" in listing
    assert main(["study", "show", "paper-partial-depth"]) == 0
    assert "lock-exchange_s0.910_nx300_dh0.35" in capsys.readouterr().out


def test_a_crashing_worker_is_recorded_and_the_study_goes_on(tmp_path):
    # A point asking for CUDA on a machine without it makes its worker process
    # exit with an error; the study records why and still finishes the others.
    path = tiny_study(tmp_path, '"runtime.arch" = ["cpu", "cuda"]')
    ds = open_study(run_study(path, out=tmp_path / "out", progress=False))
    status = {str(a): str(ds.status.sel(arch=a).item()) for a in ds.arch.values}
    if status["cuda"] == "completed":
        pytest.skip("this machine has CUDA")
    assert status["cpu"] == "completed"
    assert status["cuda"].startswith("failed: worker exit code 1")
    assert "not available" in status["cuda"]


def test_a_failed_runs_reason_is_its_error_not_taichis_log_after_it():
    # Taichi may log as its runtime stops, after the error (a lock of its kernel cache
    # that it could not take, say): the reason recorded is the error's line.
    error = "taichi_sph.errors.ArchUnavailable: arch 'cuda' is not available on this machine"
    stderr = "\n".join(
        [
            "Traceback (most recent call last):",
            error,
            "[W 12/22/26 03:47:28.145 22901] [offline_cache.h:run@187] Lock ... failed.",
        ]
    )
    assert failure_reason(stderr) == error
    assert failure_reason("[E 12/22/26 03:47:28.145 22901] only Taichi") == (
        "[E 12/22/26 03:47:28.145 22901] only Taichi"
    )
    assert failure_reason("  \n") == "no output"


def test_sigterm_stops_the_study_and_a_rerun_continues_bit_for_bit(tmp_path, capsys):
    # Two runs of about 3,000 steps, one at a time: SIGTERM to the study during the
    # first (the larger, which a study starts first) leaves its checkpoint and an
    # "interrupted" run file, and the second unstarted.
    path = tmp_path / "long.toml"
    path.write_text(
        TINY_STUDY.replace("settle_steps = 20", "settle_steps = 3000")
        + '\n[axes]\n"case.nx" = [40, 60]\n'
    )
    out = tmp_path / "out"
    first = out / "runs" / "lock-exchange_s0.910_nx60_dh1.00.nc"
    process = subprocess.Popen(
        [
            *(sys.executable, "-m", "taichi_sph.cli", "study", str(path)),
            *("--out", str(out), "--quiet", "--workers", "1"),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 120
    while time.time() < deadline and not step_files(folder_for(first)):
        time.sleep(0.02)
    process.send_signal(signal.SIGTERM)  # to the study only: it forwards it
    _, err = process.communicate(timeout=120)
    assert process.returncode == 143, err
    assert "Traceback" not in err
    with xr.open_dataset(first) as ds:
        assert ds.attrs["status"] == "interrupted"
    checkpoint_step = int(step_files(folder_for(first))[-1].stem.split("-")[1])
    status = open_study(out).status.squeeze(["density_ratio", "depth_ratio"])
    assert status.sel(resolution=60) == "interrupted"
    assert status.sel(resolution=40) == "interrupted (not started)"
    capsys.readouterr()
    assert main(["study", str(path), "--out", str(out), "--workers", "1"]) == 0
    assert f"completed (resumed from step {checkpoint_step})" in capsys.readouterr().err
    assert (open_study(out).status == "completed").all()
    assert not folder_for(first).exists()
    point = load_study(path).points[1]
    assert point.config.case.nx == 60
    threads = os.cpu_count() or 1  # what the study gives its one worker
    reference = run(point.config.replace(runtime={"threads": threads})).dataset
    reference_file = write_dataset(reference, tmp_path / "reference.nc")
    with xr.open_dataset(first) as resumed, xr.open_dataset(reference_file) as never_stopped:
        assert_same_run(resumed.load(), never_stopped.load())


def test_a_truncated_run_file_is_reported_and_run_again(tmp_path, capsys):
    path = tiny_study(tmp_path, '"case.nx" = [40]')
    out = tmp_path / "out"
    run_study(path, out=out, progress=False)
    run_file = out / "runs" / "lock-exchange_s0.910_nx40_dh1.00.nc"
    data = run_file.read_bytes()
    run_file.write_bytes(data[: len(data) * 3 // 4])
    assert run_file_problem(run_file).startswith(f"unreadable run file {run_file}")
    assert not run_file_complete(run_file)
    capsys.readouterr()
    run_study(path, out=out, progress=True)
    err = capsys.readouterr().err
    assert f"unreadable run file {run_file}" in err and "run again" in err
    assert run_file_complete(run_file)


def test_a_run_made_with_another_configuration_is_run_again(tmp_path, capsys):
    # The study file changes after a run completed (a longer run, same run id): the
    # old file is not taken for the new point. The runtime settings alone do not
    # count as a change.
    path = tiny_study(tmp_path, '"case.nx" = [40]')
    out = tmp_path / "out"
    run_study(path, out=out, progress=False)
    run_file = out / "runs" / "lock-exchange_s0.910_nx40_dh1.00.nc"
    point = load_study(path).points[0]
    assert run_file_problem(run_file, point.config) is None
    other_threads = point.config.replace(runtime={"threads": 7})
    assert run_file_complete(run_file, other_threads)
    path.write_text(path.read_text().replace("t_star_end = 0.2", "t_star_end = 0.3"))
    longer = load_study(path).points[0]
    assert longer.run_id == point.run_id
    assert run_file_problem(run_file, longer.config) == "made with another configuration"
    capsys.readouterr()
    run_study(path, out=out, progress=True)
    assert "made with another configuration; it is run again" in capsys.readouterr().err
    with xr.open_dataset(run_file) as ds:
        assert float(ds.t_star.max()) == pytest.approx(0.3)
    assert run_file_complete(run_file, longer.config)


def test_a_run_file_from_before_a_field_existed_is_read_with_that_fields_old_behaviour(tmp_path):
    # A run file written by an older version lacks the fields added since (e.g.
    # hydrostatic_split, new in 0.3.0), and those versions did what the field's
    # default does (split off). So a paper-preset file of 0.2.0 still answers for
    # the paper preset, but an improved-preset one does not answer for 0.3.0's
    # improved preset (split on), as it would if the preset's value filled the gap.
    # (That preset is "improved-0.6" now; the tiny tank's 20 settling steps against
    # the gate are too few for 0.7's half sound speed: it fails at step 20.)
    def older_file(scheme: str) -> tuple[Path, SimulationConfig]:
        (tmp_path / scheme).mkdir()
        path = tiny_study(tmp_path / scheme, '"case.nx" = [40]')
        text = path.read_text().replace("scheme = {", f'scheme = {{ name = "{scheme}",')
        path.write_text(text)
        out = tmp_path / scheme / "out"
        run_study(path, out=out, progress=False)
        run_file = out / "runs" / "lock-exchange_s0.910_nx40_dh1.00.nc"
        config = load_study(path).points[0].config
        assert run_file_problem(run_file, config) is None
        with xr.open_dataset(run_file) as ds:
            ds.load()
        stored = json.loads(ds.attrs["run_config_json"])
        del stored["scheme"]["hydrostatic_split"]
        ds.attrs["run_config_json"] = json.dumps(stored)
        older = tmp_path / scheme / "older.nc"
        ds.to_netcdf(older)
        return older, config

    paper_file, paper = older_file("paper")
    assert run_file_problem(paper_file, paper) is None
    improved_file, improved = older_file("improved-0.6")
    assert run_file_problem(improved_file, improved) == "made with another configuration"


def test_a_killed_worker_fails_its_run_the_study_goes_on_and_a_rerun_resumes(
    tmp_path, monkeypatch, capsys
):
    # The first worker is SIGKILLed (as by the out-of-memory killer) after its
    # first checkpoint: its run is marked failed with the reason, the second run
    # completes, and a rerun continues the killed one from its checkpoint.
    path = tmp_path / "long.toml"
    path.write_text(
        TINY_STUDY.replace("settle_steps = 20", "settle_steps = 3000")
        + '\n[axes]\n"case.nx" = [40, 60]\n'
    )
    out = tmp_path / "out"
    first = out / "runs" / "lock-exchange_s0.910_nx60_dh1.00.nc"
    original = Launcher.start
    killed: list = []

    def start_then_kill_the_first(self, command):
        child = original(self, command)
        if not killed:
            killed.append(child)

            def kill_after_a_checkpoint():
                while not step_files(folder_for(first)) and child.poll() is None:
                    time.sleep(0.02)
                child.kill()

            threading.Thread(target=kill_after_a_checkpoint, daemon=True).start()
        return child

    monkeypatch.setattr(Launcher, "start", start_then_kill_the_first)
    # one run at a time, so that the first child started is the nx = 60 run's, the
    # costlier (two at a time, the pool's two threads raced to start theirs, and the
    # wrong one was killed)
    status = open_study(run_study(path, out=out, progress=False, workers=1)).status
    status = status.squeeze(["density_ratio", "depth_ratio"])
    assert str(status.sel(resolution=60).item()).startswith("failed: worker killed by signal 9")
    assert status.sel(resolution=40) == "completed"
    assert not first.exists() and step_files(folder_for(first))
    monkeypatch.undo()
    capsys.readouterr()
    assert (open_study(run_study(path, out=out, progress=True)).status == "completed").all()
    assert "completed (resumed from step" in capsys.readouterr().err


def test_a_study_starts_its_costliest_runs_first():
    # particle-steps: 36,000 particles outweigh 4,000; near s = 1 the same t* is a longer
    # physical time (t* = t sqrt(g'/H)), so more steps; equal costs keep study order
    order = [p.run_id for p in longest_first(list(load_study("paper-convergence").points))]
    assert order[:2] == ["lock-exchange_s0.976_nx600_dh1.00", "lock-exchange_s0.950_nx600_dh1.00"]
    assert order[-1] == "lock-exchange_s0.910_nx200_dh1.00"
    quick = [p.run_id for p in longest_first(list(load_study("quick").points))]
    assert quick == [
        "lock-exchange_s0.976_nx200_dh1.00",
        "lock-exchange_s0.950_nx200_dh1.00",
        "lock-exchange_s0.910_nx200_dh1.00",  # the same steps as the D/H = 0.5 lock,
        "lock-exchange_s0.910_nx200_dh0.50",  # which comes after it in the study file
    ]
