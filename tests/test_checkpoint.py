"""Checkpoints: a run stopped at any step and resumed gives the same bits as one that
never stopped; damaged checkpoints are detected; a full disk harms no earlier file."""

import errno
import pathlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from taichi_sph.checkpoint import (
    CheckpointError,
    CheckpointPolicy,
    check_resumable,
    latest_checkpoint,
    read_checkpoint,
    step_files,
)
from taichi_sph.config import CheckpointConfig, ConfigError
from taichi_sph.simulation import run

from .helpers import TINY, TINY_STEPS, StopAtStep, assert_same_run

OLD_CHECKPOINT = pathlib.Path(__file__).parent / "data" / "checkpoint_0.3.1_tiny_step90.npz"
"""Written by version 0.3.1 (commit d8337c6) at step 90 of TINY."""


def policy(folder: pathlib.Path, every: int = 0) -> CheckpointPolicy:
    return CheckpointPolicy(folder, CheckpointConfig(every_steps=every, every_seconds=None))


CHOSEN_STOPS = (45, 60, 100)
"""Steps of TINY to stop at: during settling, just after the Shepard step at 40; the
last settling step, with the gate still in place; after gate removal, between two
output times."""


@settings(max_examples=1, deadline=None)  # one random step besides the chosen ones
@given(step=st.integers(min_value=1, max_value=TINY_STEPS - 1))
def test_stopped_at_any_step_and_resumed_is_bitwise_identical(
    tmp_path_factory, tiny_reference, step
):
    # One run stopped at each of the steps in turn, each time resumed from the
    # checkpoint the stop wrote, ends bit for bit as the run that never stopped.
    folder = tmp_path_factory.mktemp("ckpt") / "run.nc.checkpoint"
    checkpoint, done = None, 0
    for stop in sorted({*CHOSEN_STOPS, step}):
        stopped = run(
            TINY, checkpoints=policy(folder), resume=checkpoint, stop=StopAtStep(stop - done)
        )
        assert stopped.interrupted and stopped.steps == stop
        assert stopped.checkpoint == step_files(folder)[-1]
        checkpoint, done = read_checkpoint(stopped.checkpoint), stop
        assert checkpoint.step == stop
    resumed = run(TINY, checkpoints=policy(folder), resume=checkpoint)
    assert resumed.completed and resumed.steps == TINY_STEPS
    assert_same_run(resumed.dataset, tiny_reference)


def test_periodic_checkpoints_keep_the_last_two_and_either_resumes(tmp_path, tiny_reference):
    folder = tmp_path / "run.nc.checkpoint"
    result = run(TINY, checkpoints=policy(folder, every=25))
    assert result.completed
    assert [p.name for p in step_files(folder)] == ["step-000000075.npz", "step-000000100.npz"]
    assert_same_run(result.dataset, tiny_reference)
    older = read_checkpoint(step_files(folder)[0])
    assert older.record.recorded == 1  # t* = 0 at step 60; t* = 0.1 comes after step 75
    assert_same_run(run(TINY, resume=older).dataset, tiny_reference)


def test_truncated_or_corrupt_checkpoints_are_detected_and_skipped(tmp_path):
    folder = tmp_path / "run.nc.checkpoint"
    run(TINY, checkpoints=policy(folder, every=40))
    older, newer = step_files(folder)
    good = newer.read_bytes()
    newer.write_bytes(good[: len(good) // 2])
    with pytest.raises(CheckpointError, match=str(newer)):
        read_checkpoint(newer)
    problems: list[str] = []
    assert latest_checkpoint(folder, problems).path == older
    assert len(problems) == 1 and str(newer) in problems[0]
    flipped = bytearray(good)
    flipped[len(flipped) // 2] ^= 0xFF  # inside an array: zip CRC or our SHA-256 catches it
    newer.write_bytes(bytes(flipped))
    with pytest.raises(CheckpointError, match=str(newer)):
        read_checkpoint(newer)
    newer.write_bytes(b"")
    with pytest.raises(CheckpointError, match=str(newer)):
        read_checkpoint(newer)


def test_a_checkpoint_of_another_configuration_is_refused(tmp_path):
    folder = tmp_path / "run.nc.checkpoint"
    stopped = run(TINY, checkpoints=policy(folder), stop=StopAtStep(30))
    checkpoint = read_checkpoint(stopped.checkpoint)
    check_resumable(checkpoint, TINY.replace(runtime={"threads": 1}))  # threads may differ
    other = TINY.replace(scheme={"xsph_eps": 0.3})
    with pytest.raises(ConfigError, match=r"different configuration \(scheme.xsph_eps differ"):
        check_resumable(checkpoint, other)
    with pytest.raises(ConfigError, match="different configuration"):
        run(other, resume=checkpoint)


def test_a_full_disk_stops_the_run_and_keeps_every_earlier_checkpoint(tmp_path, monkeypatch):
    folder = tmp_path / "run.nc.checkpoint"
    run(TINY, checkpoints=policy(folder, every=40), stop=StopAtStep(90))
    before = {p.name: p.read_bytes() for p in step_files(folder)}
    assert list(before) == ["step-000000080.npz", "step-000000090.npz"]
    real_write = pathlib.Path.write_bytes

    def half_then_full(self, data):
        real_write(self, data[: len(data) // 2])
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(pathlib.Path, "write_bytes", half_then_full)
    with pytest.raises(OSError, match=r"cannot write checkpoint .*step-000000100.npz.*No space"):
        run(TINY, checkpoints=policy(folder, every=10), resume=latest_checkpoint(folder))
    monkeypatch.undo()
    assert {p.name: p.read_bytes() for p in step_files(folder)} == before
    assert sorted(p.name for p in folder.iterdir()) == sorted(before), "temporary file left"
    assert read_checkpoint(folder / "step-000000090.npz").step == 90


def test_the_wall_time_trigger_writes_checkpoints(tmp_path, monkeypatch):
    folder = tmp_path / "run.nc.checkpoint"
    clock = iter(np.arange(0.0, 1e6, 1.0))  # every call to the clock: one more second
    monkeypatch.setattr("taichi_sph.checkpoint.time.perf_counter", lambda: float(next(clock)))
    schedule = CheckpointConfig(every_steps=0, every_seconds=30.0)
    result = run(TINY, checkpoints=CheckpointPolicy(folder, schedule))
    assert result.completed
    steps = [read_checkpoint(p).step for p in step_files(folder)]
    assert len(steps) == 2 and steps[-1] > 60


def test_a_checkpoint_of_another_version_is_refused():
    # A checkpoint carries the diagnostics recorded so far, and their definitions may
    # change between versions (0.4.0 interpolates the profiles with the kernel, 0.3.1
    # binned them): a real 0.3.1 checkpoint is refused, not continued into a file of
    # two definitions. (The solver itself gives 0.3.1's bits: test_bitwise_golden.)
    checkpoint = read_checkpoint(OLD_CHECKPOINT)
    assert checkpoint.package_version == "0.3.1" and checkpoint.step == 90
    with pytest.raises(ConfigError, match="written by taichi-sph 0.3.1"):
        check_resumable(checkpoint, TINY)


def test_a_folder_that_is_gone_or_a_file_holds_no_checkpoints(tmp_path):
    # a run's start makes and removes its checkpoint folder (the write test): a reader
    # polling it meanwhile finds nothing, and no error
    assert step_files(tmp_path / "gone") == []
    (tmp_path / "a-file").write_text("")
    assert step_files(tmp_path / "a-file") == []
