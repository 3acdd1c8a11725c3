"""Progress of runs and studies: a live display (``rich``) sized to the terminal or
drawn in a notebook, or plain log lines when the output is neither (a log file, a
pipe)."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from typing import Any, TextIO

from rich.console import Console
from rich.progress import (
    BarColumn,
    Progress,
    SpinnerColumn,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from .diagnostics import FIT_WINDOW


def froude_line(froude: float) -> str:
    """The dense front's Froude number (lock exchange) for a run's last line, or why
    there is none."""
    if math.isfinite(froude):
        return f"Fr dense {froude:.3f}"
    lo, hi = FIT_WINDOW
    return f"Fr dense not measured (the front spent fewer than 3 outputs {lo:g}-{hi:g} H out)"


def _console(stream: TextIO | None) -> Console:
    return Console(file=stream if stream is not None else sys.stderr, highlight=False, emoji=False)


def _live(console: Console) -> bool:
    return console.is_terminal or console.is_jupyter


class RunProgress:
    """``progress(stage, done, total, steps)`` of :func:`taichi_sph.run`: settling in
    steps, then the run in t*, with steps per second and the time left. Use it as a
    context manager (the live display ends with it) or call :meth:`close`."""

    def __init__(self, stream: TextIO | None = None) -> None:
        self.console = _console(stream)
        self.live = _live(self.console)
        self.stage = ""
        self._stage_start = time.perf_counter()
        self._stage_steps = 0
        self._last_decile = -1
        self._bar: Progress | None = None
        self._task: TaskID | None = None

    def __enter__(self) -> RunProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """End the live display (the last state stays on screen)."""
        if self._bar is not None:
            self._bar.stop()
            self._bar = None

    def __call__(self, stage: str, done: float, total: float, steps: int) -> None:
        now = time.perf_counter()
        if stage != self.stage:
            self.close()
            self.stage, self._stage_start, self._stage_steps = stage, now, steps
            self._last_decile = -1
        elapsed = now - self._stage_start
        rate = (steps - self._stage_steps) / elapsed if elapsed > 0 else 0.0
        what = (
            f"step {int(done)}/{int(total)}"
            if stage == "settling"
            else f"t* {done:.2f}/{total:.2f}"
        )
        if self.live:
            self._draw(stage, done, total, f"{what}  {rate:.0f} steps/s")
            return
        share = done / total if total else 1.0
        decile = int(10 * share)
        if decile > self._last_decile:
            self._last_decile = decile
            eta = f"{elapsed * (1 - share) / share:.1f} s" if share > 0 else "--"
            self.console.print(
                f"{stage:>8}: {what}  {rate:7.1f} steps/s  elapsed {elapsed:6.1f} s  ETA {eta}",
                markup=False,
                soft_wrap=True,
            )

    def _draw(self, stage: str, done: float, total: float, detail: str) -> None:
        if self._bar is None:
            self._bar = Progress(
                TextColumn("{task.description:>8}"),
                BarColumn(),
                TextColumn("{task.fields[detail]}"),
                TimeElapsedColumn(),
                TimeRemainingColumn(),
                console=self.console,
                transient=False,
            )
            self._bar.start()
            self._task = self._bar.add_task(stage, total=total, detail=detail)
        self._bar.update(self._task, completed=done, detail=detail)


def time_to_finish(in_flight: list[float], queued: list[float], workers: int) -> float:
    """Seconds until the last run ends, when the runs in flight need ``in_flight``
    seconds more and the ``queued`` ones (in the order they start) take their seconds
    each, on ``workers`` that each start the next run as they free up."""
    free = sorted([*in_flight, *[0.0] * max(0, workers - len(in_flight))])
    for seconds in queued:
        free[0] += seconds
        free.sort()
    return max(free, default=0.0)


class StudyProgress:
    """A study's progress: one bar for the runs done out of all, one line for each run
    in flight (live display), and one log line per run as it ends, with the time left:
    from the runs' estimated costs once :meth:`plan` has them (the seconds a
    particle-step took in the runs done so far), else from their count."""

    def __init__(
        self,
        total: int,
        stream: TextIO | Any | None = None,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.total = total
        self.done = 0
        self.clock = clock
        self.start = clock()
        self._costs: dict[str, float] = {}
        self._workers = 1
        self._started: dict[str, float] = {}
        self._ended: set[str] = set()
        self._measured: list[tuple[float, float]] = []
        self.console = _console(stream)
        self.live = _live(self.console)
        self._bar: Progress | None = None
        self._overall: TaskID | None = None
        self._running: dict[str, TaskID] = {}
        if self.live:
            self._bar = Progress(
                SpinnerColumn(),
                TextColumn("{task.description}"),
                BarColumn(),
                TextColumn("{task.completed:.0f}/{task.total:.0f}"),
                TimeElapsedColumn(),
                console=self.console,
            )
            self._bar.start()
            self._overall = self._bar.add_task("study", total=total)

    def close(self) -> None:
        """End the live display."""
        if self._bar is not None:
            self._bar.stop()
            self._bar = None

    def plan(self, costs: dict[str, float], workers: int) -> None:
        """The runs to do, in the order they start, with their estimated particle-steps
        (:func:`~taichi_sph.parameters.estimated_particle_steps`), ``workers`` at once."""
        self._costs = dict(costs)
        self._workers = workers

    def started(self, run_id: str) -> None:
        """A run has started (shown while it runs)."""
        self._started[run_id] = self.clock()
        if self._bar is not None:
            self._running[run_id] = self._bar.add_task(f"  {run_id}", total=None)

    def finished(self, outcome: Any) -> None:
        """A run ended: its status, cost and dense-front Froude number (if measured)."""
        now = self.clock()
        elapsed = now - self.start
        self._ended.add(outcome.run_id)
        cost = self._costs.get(outcome.run_id)
        if cost and outcome.status == "completed" and outcome.resumed_from is None:
            # from its start here, as the runs in flight are timed (a worker's start-up in)
            began = self._started.get(outcome.run_id)
            seconds = outcome.wall_seconds if began is None else now - began
            self._measured.append((seconds, cost))
        resumed = (
            f" (resumed from step {outcome.resumed_from})"
            if outcome.resumed_from is not None
            else ""
        )
        # a static tank, or a failed run, has no front speed: nothing said of it
        froude = froude_line(outcome.froude_dense) if math.isfinite(outcome.froude_dense) else ""
        self._count(
            outcome.run_id,
            f"{outcome.run_id}: {outcome.status}{resumed}, {outcome.wall_seconds:.1f} s"
            + (f", {froude}" if froude else ""),
            elapsed,
        )

    def skipped(self, run_id: str) -> None:
        """A run was done before and is kept."""
        self._count(run_id, f"{run_id}: done before, skipped", self.clock() - self.start, False)

    def note(self, message: str) -> None:
        """A message above the display."""
        self.console.print(message, markup=False, soft_wrap=True)

    def _time_left(self, elapsed: float) -> float | None:
        """Seconds until the study ends (None: not known yet)."""
        if not self._costs:  # by count, of the runs this study ran
            ran = len(self._ended)
            return elapsed / ran * (self.total - self.done) if ran else None
        if not self._measured:
            return None
        per_particle_step = sum(w for w, _ in self._measured) / sum(c for _, c in self._measured)
        now = self.clock()
        left = [run for run in self._costs if run not in self._ended]
        in_flight = [
            max(0.0, per_particle_step * self._costs[run] - (now - self._started[run]))
            for run in left
            if run in self._started
        ]
        queued = [per_particle_step * self._costs[run] for run in left if run not in self._started]
        return time_to_finish(in_flight, queued, self._workers)

    def _count(self, run_id: str, message: str, elapsed: float, ran: bool = True) -> None:
        self.done += 1
        left = self._time_left(elapsed) if ran else None
        eta = "" if left is None else f", ETA {left:.0f} s"
        self.console.print(
            f"[{self.done}/{self.total}] {message}  (elapsed {elapsed:.0f} s{eta})",
            markup=False,
            soft_wrap=True,
        )
        if self._bar is not None:
            task = self._running.pop(run_id, None)
            if task is not None:
                self._bar.remove_task(task)
            self._bar.update(self._overall, completed=self.done)
