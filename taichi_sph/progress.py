"""Progress of runs and studies: a live display (``rich``) sized to the terminal or
drawn in a notebook, or plain log lines when the output is neither (a log file, a
pipe)."""

from __future__ import annotations

import math
import sys
import time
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


class StudyProgress:
    """A study's progress: one bar for the runs done out of all, one line for each run
    in flight (live display), and one log line per run as it ends."""

    def __init__(self, total: int, stream: TextIO | Any | None = None) -> None:
        self.total = total
        self.done = 0
        self.start = time.perf_counter()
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

    def started(self, run_id: str) -> None:
        """A run has started (shown while it runs)."""
        if self._bar is not None:
            self._running[run_id] = self._bar.add_task(f"  {run_id}", total=None)

    def finished(self, outcome: Any) -> None:
        """A run ended: its status, cost and dense-front Froude number (if measured)."""
        elapsed = time.perf_counter() - self.start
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
        self._count(run_id, f"{run_id}: done before, skipped", time.perf_counter() - self.start)

    def note(self, message: str) -> None:
        """A message above the display."""
        self.console.print(message, markup=False, soft_wrap=True)

    def _count(self, run_id: str, message: str, elapsed: float) -> None:
        self.done += 1
        eta = elapsed / self.done * (self.total - self.done)
        self.console.print(
            f"[{self.done}/{self.total}] {message}  (elapsed {elapsed:.0f} s, ETA {eta:.0f} s)",
            markup=False,
            soft_wrap=True,
        )
        if self._bar is not None:
            task = self._running.pop(run_id, None)
            if task is not None:
                self._bar.remove_task(task)
            self._bar.update(self._overall, completed=self.done)
