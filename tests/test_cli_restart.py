"""The run command's checkpoints: SIGTERM and SIGINT stop a run with a checkpoint and
the results so far, SIGKILL loses nothing before the last checkpoint, --resume
continues bit for bit, and two runs of the same input write the same bytes."""

import functools
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest
import xarray as xr

from taichi_sph.checkpoint import CheckpointPolicy, folder_for, step_files
from taichi_sph.cli import build_parser, config_from_args, main
from taichi_sph.result_dataset import write_dataset
from taichi_sph.simulation import run

from .helpers import (
    TINY,
    StopAtStep,
    assert_same_run,
    differences_besides_wall_time,
    tiny_args,
)


def args_with(out: Path, *more: str) -> list[str]:
    """:data:`TINY` with 3,000 settling steps and a checkpoint every 100: about 3,100
    steps of 160 particles, a few seconds, long enough to be stopped."""
    return tiny_args(out, "--checkpoint-every", "100", *more, settle_steps=3000)


@functools.cache
def reference() -> xr.Dataset:
    """The run of args_with never stopped, as read back from its file."""
    config = config_from_args(build_parser().parse_args(args_with(Path("unused.nc"))))
    with tempfile.TemporaryDirectory() as folder:
        path = write_dataset(run(config).dataset, Path(folder) / "reference.nc")
        with xr.open_dataset(path) as ds:
            return ds.load()


def start(argv: list[str]) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "taichi_sph.cli", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def wait_for_checkpoint(folder: Path, after: int = 0, timeout: float = 120.0) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline:
        steps = [int(p.stem.split("-")[1]) for p in step_files(folder)]
        if steps and max(steps) > after:
            return
        time.sleep(0.02)
    raise AssertionError(f"no checkpoint after step {after} in {folder}")


def test_sigterm_then_sigkill_then_resume_is_bitwise_identical(tmp_path):
    out = tmp_path / "run.nc"
    folder = folder_for(out)
    # 1. SIGTERM: the step finishes, a checkpoint and the results so far are written.
    process = start(args_with(out))
    wait_for_checkpoint(folder)
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 143, err
    assert "--resume" in err and "Traceback" not in err
    with xr.open_dataset(out) as ds:
        assert ds.attrs["status"] == "interrupted"
        stopped_at = int(ds.attrs["steps"])
    assert step_files(folder)[-1].name == f"step-{stopped_at:09d}.npz"
    # 2. Resumed, then killed outright after a newer checkpoint.
    process = start(args_with(out, "--resume"))
    wait_for_checkpoint(folder, after=stopped_at + 100)
    process.kill()
    process.communicate(timeout=60)
    assert process.returncode == -signal.SIGKILL
    # 3. Resumed again to the end: the same bits as a run never stopped.
    assert main(args_with(out, "--resume")) == 0
    with xr.open_dataset(out) as ds:
        assert_same_run(ds.load(), reference())
    assert not folder.exists(), "a completed run keeps no checkpoints"


def test_sigint_stops_with_exit_130_and_resumes(tmp_path):
    out = tmp_path / "run.nc"
    folder = folder_for(out)

    def interrupt_after_first_checkpoint():
        wait_for_checkpoint(folder)
        os.kill(os.getpid(), signal.SIGINT)

    thread = threading.Thread(target=interrupt_after_first_checkpoint)
    thread.start()
    code = main(args_with(out))
    thread.join()
    assert code == 130
    with xr.open_dataset(out) as ds:
        assert ds.attrs["status"] == "interrupted"
    assert main(args_with(out, "--resume")) == 0
    with xr.open_dataset(out) as ds:
        assert_same_run(ds.load(), reference())


def test_checkpoints_of_other_arguments_or_without_resume_are_refused(tmp_path, one_line_error):
    out = tmp_path / "run.nc"
    config = config_from_args(build_parser().parse_args(tiny_args(out)))
    assert config == TINY
    run(config, checkpoints=CheckpointPolicy(folder_for(out)), stop=StopAtStep(30))
    assert main(tiny_args(out)) == 2
    assert "add --resume" in one_line_error()
    assert main(tiny_args(out, "--resume", "--density-light", "950")) == 2
    assert "different configuration (case.density_light differ" in one_line_error()
    assert not out.exists()
    assert main(tiny_args(out, "--resume", "--threads", "1")) == 0


def test_a_checkpoint_folder_that_cannot_be_made_is_a_clear_error(tmp_path, one_line_error):
    out = tmp_path / "run.nc"
    folder_for(out).write_text("in the way")
    assert main(tiny_args(out)) == 2
    assert f"cannot write to {folder_for(out)}" in one_line_error()
    assert not out.exists()


@pytest.mark.parametrize("flags", [["--checkpoint-every", "-1"], ["--checkpoint-minutes", "0"]])
def test_bad_checkpoint_flags_are_usage_errors(tmp_path, one_line_error, flags):
    assert main(tiny_args(tmp_path / "sub" / "run.nc", *flags)) == 2
    assert "checkpoint" in one_line_error()
    assert not (tmp_path / "sub").exists()


def test_the_same_input_writes_the_same_bytes(tmp_path):
    first, second = tmp_path / "a.nc", tmp_path / "b.nc"
    assert main(tiny_args(first)) == 0
    assert main(tiny_args(second)) == 0
    assert differences_besides_wall_time(first, second) == []


def test_thread_counts_give_the_same_results(tmp_path):
    one, two = tmp_path / "one.nc", tmp_path / "two.nc"
    write_dataset(run(TINY.replace(runtime={"threads": 1})).dataset, one)
    write_dataset(run(TINY.replace(runtime={"threads": 2})).dataset, two)
    with xr.open_dataset(one) as a, xr.open_dataset(two) as b:
        for name in a.variables:
            assert a[name].equals(b[name]), name
        assert a.attrs["threads"] == 1 and b.attrs["threads"] == 2
