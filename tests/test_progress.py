"""A study's time left: from the runs' estimated costs and the pace of those done."""

import io

import pytest

from taichi_sph.progress import StudyProgress, time_to_finish
from taichi_sph.study_runner import RunOutcome


def test_time_to_finish_schedules_the_queue_on_the_first_free_worker():
    assert time_to_finish([], [], 2) == 0.0
    assert time_to_finish([30.0], [], 2) == 30.0
    # one worker free now, one in 10 s: 40 and 20 go to them in turn, then 5 to the first free
    assert time_to_finish([10.0], [40.0, 20.0, 5.0], 2) == pytest.approx(40.0)
    assert time_to_finish([], [40.0, 20.0, 5.0], 1) == pytest.approx(65.0)


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def outcome(run_id: str, seconds: float) -> RunOutcome:
    return RunOutcome(run_id, "completed", seconds, 0.4, b"")


def test_the_eta_follows_the_runs_costs_not_their_count():
    # three runs of 4, 2 and 1 units on two workers; a unit takes 10 s. When the 2-unit
    # run ends at 20 s, the 4-unit one has 20 s to go and the 1-unit one, starting, 10:
    # 20 s left, where counting runs would say 40 s (20 s a run, two left)
    clock, out = Clock(), io.StringIO()
    progress = StudyProgress(3, out, clock=clock)
    progress.plan({"big": 4.0, "middle": 2.0, "small": 1.0}, workers=2)
    progress.started("big")
    progress.started("middle")
    clock.now = 20.0
    progress.finished(outcome("middle", 20.0))
    progress.started("small")
    assert out.getvalue().strip().endswith("(elapsed 20 s, ETA 20 s)")
    clock.now = 30.0
    progress.finished(outcome("small", 10.0))
    assert out.getvalue().strip().endswith("(elapsed 30 s, ETA 10 s)")
    clock.now = 40.0
    progress.finished(outcome("big", 40.0))
    assert out.getvalue().strip().endswith("(elapsed 40 s, ETA 0 s)")


def test_skipped_runs_and_resumed_ones_do_not_set_the_pace():
    # a skipped run took no time, and a resumed one did part of its work: neither says
    # how long a particle-step takes, so until a whole run ends no ETA is printed
    clock, out = Clock(), io.StringIO()
    progress = StudyProgress(3, out, clock=clock)
    progress.skipped("done")
    progress.plan({"resumed": 1.0, "fresh": 1.0}, workers=1)
    progress.started("resumed")
    clock.now = 5.0
    progress.finished(RunOutcome("resumed", "completed", 5.0, 0.4, b"", resumed_from=900))
    progress.started("fresh")
    lines = out.getvalue().strip().splitlines()
    assert lines[0].endswith("(elapsed 0 s)") and lines[1].endswith("(elapsed 5 s)")
    clock.now = 25.0
    progress.finished(outcome("fresh", 20.0))
    assert out.getvalue().strip().endswith("(elapsed 25 s, ETA 0 s)")
