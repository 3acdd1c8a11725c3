"""A study folder you can trust: stale, concurrent, corrupt, unplaceable and full-disk
cases, orphans, output paths and limits, each failure one line."""

import hashlib
import os
import resource
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from hypothesis import given, settings
from hypothesis import strategies as st

from taichi_sph.checkpoint import folder_for, step_files
from taichi_sph.cli import main
from taichi_sph.config import ConfigError
from taichi_sph.interruption import StopRequest
from taichi_sph.study import STUDY_LOCK, load_study, open_study, run_file_problem, run_study
from taichi_sph.study_dataset import STALE

from .helpers import TINY_STUDY, tiny_args

RUN = "lock-exchange_s0.910_nx40_dh1.00.nc"
"""The run file of the tiny study's first point."""
LONG_STUDY = TINY_STUDY.replace("settle_steps = 20", "settle_steps = 3000")
"""About 3,100 steps a point: long enough to be caught running."""


def study_file(tmp_path: Path, text: str, axes: str, name: str = "tiny") -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(text + "\n[axes]\n" + axes + "\n")
    return path


def cli(*argv: str, **kwargs) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "taichi_sph.cli", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kwargs,
    )


def one_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("taichi-sph"), stderr
    return lines[0]


def wait_for(condition, seconds: float = 120.0) -> None:
    deadline = time.time() + seconds
    while not condition():
        assert time.time() < deadline, "timed out"
        time.sleep(0.02)


@pytest.fixture
def finished_study(tmp_path):
    """A two-point tiny study, run to completion: (study file, study folder)."""
    path = study_file(tmp_path, TINY_STUDY, '"case.nx" = [40, 60]')
    out = tmp_path / "out"
    run_study(path, out=out, progress=False)
    assert (open_study(out).status == "completed").all()
    return path, out


# ------------------------------------------------------------ stale results
def test_old_files_of_another_configuration_are_not_reported_completed(finished_study):
    # The study file changes (a longer run), and the rerun is stopped before any run
    # starts: the old files answer other points, so nothing is completed.
    path, out = finished_study
    path.write_text(path.read_text().replace("t_star_end = 0.2", "t_star_end = 0.3"))
    stopped = StopRequest()
    stopped(signal.SIGINT)
    ds = open_study(run_study(path, out=out, progress=False, stop=stopped))
    assert ds.attrs["completed"] == 0
    assert (ds.status == "interrupted (not started)").all()
    assert "kinetic_energy" not in ds  # no data of the old files


def test_a_stale_file_is_marked_stale_and_its_data_left_out(finished_study):
    # Without a rerun (study.nc written from the folder as it is), a file of another
    # configuration says so instead of passing for the new point.
    from taichi_sph.study_dataset import write_study_dataset

    path, out = finished_study
    path.write_text(path.read_text().replace("settle_steps = 20", "settle_steps = 21"))
    ds = open_study(write_study_dataset(load_study(path), out))
    assert (ds.status == STALE).all() and ds.attrs["completed"] == 0


def test_this_runs_failure_ranks_above_an_older_file(finished_study):
    from taichi_sph.study_dataset import write_study_dataset

    path, out = finished_study
    study = load_study(path)
    failure = "failed: worker killed by signal 9: no output"
    ds = open_study(write_study_dataset(study, out, {study.points[0].run_id: failure}))
    statuses = sorted(str(s) for s in ds.status.values.ravel())
    assert statuses == ["completed", failure]


def test_the_cli_exits_0_only_when_every_point_completed_as_asked(
    finished_study, capsys, monkeypatch
):
    # Every worker of the rerun is killed: the old files must not make it a success.
    from taichi_sph import study_runner

    path, out = finished_study
    assert main(["study", str(path), "--out", str(out), "--quiet"]) == 0
    path.write_text(path.read_text().replace("t_star_end = 0.2", "t_star_end = 0.3"))

    def killed(run_id, *args, **kwargs):
        return study_runner.RunOutcome(run_id, "failed: worker killed", 0.0, np.nan, b"")

    monkeypatch.setattr(study_runner, "execute_point", killed)
    assert main(["study", str(path), "--out", str(out), "--quiet"]) == 1
    assert "0/2 runs completed" in capsys.readouterr().err


# -------------------------------------------------------------- one writer
def test_a_second_study_on_a_busy_folder_is_refused_with_the_holders_pid(tmp_path):
    path = study_file(tmp_path, LONG_STUDY, '"case.nx" = [40]')
    out = tmp_path / "out"
    first = cli("study", str(path), "--out", str(out), "--quiet")
    try:
        wait_for(lambda: step_files(folder_for(out / "runs" / RUN)))
        second = cli("study", str(path), "--out", str(out), "--quiet")
        _, err = second.communicate(timeout=120)
        assert second.returncode == 2
        assert f"in use by process {first.pid}" in one_line(err)
    finally:
        first.send_signal(signal.SIGTERM)
        first.communicate(timeout=120)
    # the first study was not disturbed: it completed, or stopped as told
    assert first.returncode in (0, 143)
    with xr.open_dataset(out / "runs" / RUN) as ds:
        assert ds.attrs["status"] in ("completed", "interrupted")


@pytest.mark.parametrize(("restore", "returncode"), [(False, 0), (True, -signal.SIGTERM)])
def test_a_finished_worker_outlives_a_late_stop(restore, returncode):
    # A stop that reaches a study's worker after its result file is written (while it
    # reports or shuts down) used to kill it, and its parent then discarded the
    # complete file (a run of the test above found no file). The worker keeps its
    # handlers to the end: the late signal is only recorded.
    code = (
        "import os, signal, time\n"
        "from taichi_sph.interruption import stop_on_signals\n"
        f"with stop_on_signals(restore={restore}) as stop:\n"
        "    pass\n"
        "os.kill(os.getpid(), signal.SIGTERM)\n"
        "time.sleep(0.2)\n"
        "print(stop.signal)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == returncode
    if not restore:
        assert done.stdout.strip() == str(int(signal.SIGTERM))


def test_a_worker_stopped_as_its_result_appears_keeps_it(tmp_path):
    # The worker itself, told to stop the moment its result file is in place (while it
    # reports and shuts down): it must exit as a finished run (0, with its summary),
    # not be killed by the signal; its parent would then discard the file.
    import json

    from .helpers import small_config

    out = tmp_path / "run.nc"
    worker = subprocess.Popen(
        [sys.executable, "-m", "taichi_sph.worker", str(out), str(os.getpid())],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    request = {"config": small_config().to_dict(), "threads": 1, "checkpoint": None}
    worker.stdin.write(json.dumps(request))
    worker.stdin.close()
    wait_for(lambda: out.is_file() or worker.poll() is not None)
    worker.send_signal(signal.SIGTERM)
    stdout = worker.stdout.read()
    worker.wait(timeout=120)
    assert worker.returncode == 0, worker.stderr.read()
    assert json.loads(stdout.strip().splitlines()[-1])["status"] == "completed"
    assert out.is_file()


def test_two_runs_on_one_result_file_are_refused(tmp_path):
    out = tmp_path / "run.nc"
    first = cli(*tiny_args(out, settle_steps=3000))
    try:
        wait_for(lambda: (tmp_path / ".run.nc.lock").is_file() and first.poll() is None)
        time.sleep(0.5)
        second = cli(*tiny_args(out))
        _, err = second.communicate(timeout=120)
        assert second.returncode == 2
        assert f"result file {out} is in use by process {first.pid}" in one_line(err)
    finally:
        first.kill()
        first.communicate()


def test_a_dead_holders_lock_is_taken_over_and_said_so(tmp_path, capsys):
    path = study_file(tmp_path, TINY_STUDY, '"case.nx" = [40]')
    out = tmp_path / "out"
    out.mkdir()
    dead = subprocess.Popen(["true"])
    dead.wait()
    (out / STUDY_LOCK).write_text(f"{dead.pid}\n")
    run_study(path, out=out, progress=True)
    assert f"left by process {dead.pid} (no longer running)" in capsys.readouterr().err


def test_another_studys_folder_is_not_overwritten(finished_study, tmp_path, capsys):
    _, out = finished_study
    other = study_file(tmp_path, TINY_STUDY, '"case.nx" = [40]', name="other")
    assert main(["study", str(other), "--out", str(out), "--quiet"]) == 2
    assert "holds the results of study 'tiny'" in capsys.readouterr().err
    assert open_study(out).attrs["study"] == "tiny"


# ------------------------------------------------------------- corruption
def test_a_flipped_byte_in_a_run_file_is_caught_and_the_run_redone(finished_study, capsys):
    path, out = finished_study
    run_file = out / "runs" / RUN
    with xr.open_dataset(run_file) as ds:
        energy = float(ds.kinetic_energy.values[-1])
    data = bytearray(run_file.read_bytes())
    at = data.find(struct.pack("<d", energy))
    assert at > 0
    data[at + 2] ^= 0x40
    run_file.write_bytes(bytes(data))
    assert run_file_problem(run_file).startswith(f"unreadable run file {run_file}")
    capsys.readouterr()
    run_study(path, out=out, progress=True)
    assert f"unreadable run file {run_file}" in capsys.readouterr().err
    with xr.open_dataset(run_file) as ds:
        assert float(ds.kinetic_energy.values[-1]) == energy


# --------------------------------------------------- a result not placed
def test_a_result_that_cannot_be_placed_halts_the_study_and_keeps_the_rest(tmp_path, capsys):
    path = study_file(tmp_path, TINY_STUDY, '"case.nx" = [40, 60]')
    out = tmp_path / "out"
    first = RUN.replace("nx40", "nx60")  # the costlier run, which the study starts first
    (out / "runs" / first).mkdir(parents=True)  # a folder where its run file goes
    # one run at a time, so the second has not started when the first cannot be placed
    assert main(["study", str(path), "--out", str(out), "--quiet", "--workers", "1"]) == 1
    line = one_line(capsys.readouterr().err)
    assert f"cannot place the result of {first[:-3]}" in line and "no further run" in line
    ds = open_study(out)
    statuses = {int(nx): str(ds.status.sel(resolution=nx).item()) for nx in ds.resolution}
    assert statuses[60].startswith("failed: cannot place the run file")
    assert statuses[40] == "interrupted (not started)"


# ---------------------------------------------------------------- orphans
def test_workers_die_with_a_killed_study_and_write_no_temporary_folders(tmp_path):
    path = study_file(tmp_path, LONG_STUDY, '"case.nx" = [40]')
    out, tmpdir = tmp_path / "out", tmp_path / "tmp"
    tmpdir.mkdir()
    environment = {**os.environ, "TMPDIR": str(tmpdir)}
    study = cli("study", str(path), "--out", str(out), "--quiet", env=environment)
    wait_for(lambda: step_files(folder_for(out / "runs" / RUN)))
    workers = [
        int(pid)
        for task in Path(f"/proc/{study.pid}/task").iterdir()
        for pid in (task / "children").read_text().split()
    ]
    assert workers
    study.kill()
    study.communicate()
    killed_at = time.time()
    for pid in workers:
        while Path(f"/proc/{pid}").exists() and "Z" not in _state(pid):
            assert time.time() - killed_at < 1.0, "a worker outlived its study by over 1 s"
            time.sleep(0.01)
    assert not list(tmpdir.iterdir())


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return "Z"


# -------------------------------------------------------------- full disk
def test_a_file_size_limit_is_one_line_and_exit_1(tmp_path):
    # A 64 kB file-size limit (ulimit -f): the run completes but its result file (about
    # 200 kB) cannot be written; the message says so in one line, with no traceback.
    out = tmp_path / "run.nc"
    limit = 64 * 1024

    def small_files():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    no_cache = ["--set", "runtime.offline_cache=false", "--checkpoint-every", "0"]
    process = subprocess.Popen(
        [sys.executable, "-m", "taichi_sph.cli", *tiny_args(out), *no_cache],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=small_files,
    )
    _, err = process.communicate(timeout=300)
    assert process.returncode == 1
    assert f"cannot write {out}" in one_line(err)
    assert not out.exists() and not list(tmp_path.glob(".run.nc.*.tmp"))


# ----------------------------------------------------------- output paths
@pytest.mark.parametrize("name", [".", "", "/"])
def test_an_out_that_is_not_a_file_name_is_refused(name, one_line_error):
    assert main([*tiny_args(Path("unused.nc"))[:-2], "--out", name]) == 2
    one_line_error()


def test_a_fifo_or_device_is_never_replaced(tmp_path, one_line_error):
    fifo = tmp_path / "pipe.nc"
    os.mkfifo(fifo)
    assert main(tiny_args(fifo)) == 2
    assert "not a regular file" in one_line_error()
    assert fifo.is_fifo()


def test_a_name_too_long_for_the_file_system_is_refused_before_the_run(tmp_path, one_line_error):
    out = tmp_path / ("x" * 240 + ".nc")
    started = time.time()
    assert main(tiny_args(out)) == 2
    assert "too long" in one_line_error()
    assert time.time() - started < 5


def test_an_unwritable_frames_folder_is_found_before_the_run(tmp_path, one_line_error):
    blocker = tmp_path / "file"
    blocker.write_text("")
    out = tmp_path / "run.nc"
    assert main([*tiny_args(out), "--frames", str(blocker / "frames")]) == 2
    assert "--frames" in one_line_error()
    assert not folder_for(out).exists()


# ----------------------------------------------------------------- limits
@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--nx", "100000"], "GB"),
        (["--threads", "10000"], "--threads must be at most"),
        (["--arch", "cuda"], "not available"),
    ],
)
def test_impossible_resources_are_refused_before_any_folder_is_made(
    tmp_path, one_line_error, flags, message
):
    out = tmp_path / "sub" / "run.nc"
    code = main([*tiny_args(out), *flags])
    if flags[0] == "--arch" and code == 0:
        pytest.skip("this machine has CUDA")
    assert code == 2
    assert message in one_line_error()
    assert not folder_for(out).exists()


# ------------------------------------------------------------ study files
@pytest.mark.parametrize(
    ("axes", "message"),
    [
        ("density = [[976.0, 1000.0], [976.4, 1000.0]]", "both make run"),
        ("density = [[976.0, 1000.0], [97.6, 100.0]]", "both make run"),
        ("density = [[1000.0, 1000.0]]", "must be below density_heavy"),
        ('"output.snapshot_t_star" = [[0.0], [0.2]]', "takes one number"),
    ],
)
def test_study_files_that_cannot_make_a_true_study_nc_are_refused(tmp_path, axes, message):
    with pytest.raises(ConfigError, match=message):
        load_study(study_file(tmp_path, TINY_STUDY, axes))


def test_too_many_output_times_are_refused_after_expansion(tmp_path):
    times = ", ".join(f"{k * 1e-6:.6f}" for k in range(200_001))
    text = TINY_STUDY.replace("snapshot_t_star = [0.0]", f"snapshot_t_star = [{times}]")
    with pytest.raises(ConfigError, match="at most 100000 output times"):
        load_study(study_file(tmp_path, text, '"case.nx" = [40]'))


def test_study_nc_records_the_study_file_as_it_was_at_the_start(tmp_path, monkeypatch):
    from taichi_sph import study_runner

    path = study_file(tmp_path, TINY_STUDY, '"case.nx" = [40]')
    original_text = path.read_text()
    real = study_runner.write_study_dataset

    def edited_meanwhile(*args, **kwargs):
        path.write_text(original_text + "\n# edited while the study ran\n")
        return real(*args, **kwargs)

    monkeypatch.setattr(study_runner, "write_study_dataset", edited_meanwhile)
    ds = open_study(run_study(path, out=tmp_path / "out", progress=False))
    assert ds.attrs["study_file"] == original_text
    assert ds.attrs["study_file_sha256"] == hashlib.sha256(original_text.encode()).hexdigest()


def test_a_bad_scheduler_address_is_one_line(tmp_path, capsys):
    path = study_file(tmp_path, TINY_STUDY, '"case.nx" = [40]')
    out = tmp_path / "out"
    assert main(["study", str(path), "--out", str(out), "--scheduler", "not a url"]) == 2
    assert "--scheduler 'not a url'" in one_line(capsys.readouterr().err)


# ---------------------------------------------------------------- smaller
def test_a_read_only_study_folder_is_exit_2(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    path = study_file(tmp_path, TINY_STUDY, '"case.nx" = [40]')
    assert main(["study", str(path), "--out", str(blocker / "out")]) == 2
    one_line(capsys.readouterr().err)


def test_a_folder_named_like_a_checkpoint_does_not_break_resume(tmp_path):
    out = tmp_path / "run.nc"
    (folder_for(out) / "step-000000999.npz").mkdir(parents=True)
    assert step_files(folder_for(out)) == []
    assert main([*tiny_args(out), "--resume"]) == 0


def test_leftover_temporary_files_are_cleaned_by_the_next_run(tmp_path):
    out = tmp_path / "run.nc"
    leftover = tmp_path / ".run.nc.0123abcd.tmp"
    leftover.write_bytes(b"half a file")
    assert main(tiny_args(out)) == 0
    assert not leftover.exists()


def test_a_folder_given_as_run_file_is_named_as_a_folder(tmp_path, one_line_error):
    assert main(["snapshot", str(tmp_path)]) == 2
    assert "is a folder" in one_line_error()


def test_an_early_ctrl_c_is_one_line(tmp_path):
    # SIGINT while the package is still being imported: as soon as numpy's core is
    # loaded (the interpreter's own start-up, some 25 ms, is out of the package's reach).
    process = cli(*tiny_args(tmp_path / "run.nc"))
    maps = Path(f"/proc/{process.pid}/maps")
    wait_for(lambda: "_multiarray_umath" in maps.read_text(), seconds=60)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    assert "Traceback" not in err and "interrupted" in err


@settings(max_examples=30, deadline=None)
@given(
    pairs=st.lists(
        st.tuples(
            st.sampled_from([976.0, 976.4, 97.6, 910.0, 910.3, 950.0, 1000.0]),
            st.sampled_from([1000.0, 100.0, 1025.0]),
        ),
        min_size=1,
        max_size=4,
    )
)
def test_any_density_grid_gives_distinct_points_or_names_the_collision(tmp_path_factory, pairs):
    # Whatever pairs a study sweeps, each point of study.nc is one configuration: the
    # study loads with distinct run ids and distinct study coordinates, or is refused
    # naming the collision (or the impossible pair).
    axes = "density = [" + ", ".join(f"[{a}, {b}]" for a, b in pairs) + "]"
    path = study_file(tmp_path_factory.mktemp("grid"), TINY_STUDY, axes)
    try:
        study = load_study(path)
    except ConfigError as error:
        assert any(why in str(error) for why in ("both make run", "must be below", "exceed"))
        return
    ids = [p.run_id for p in study.points]
    configs = {p.run_id: p.config for p in study.points}
    assert len(set(ids)) == len(ids) == len(configs)
    ratios = [round(p.config.case.density_ratio, 3) for p in study.points]
    assert len(set(ratios)) == len(ratios)
