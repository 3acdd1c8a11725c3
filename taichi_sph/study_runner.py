"""Running a study: every point in a fresh Python process, from a local pool or on a
dask.distributed cluster, with stop signals forwarded and results placed as they come."""

from __future__ import annotations

import io
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .checkpoint import discard, folder_for
from .interruption import INTERRUPTED, StopRequest
from .study_dataset import OTHER_CONFIGURATION, run_file_problem, write_study_dataset
from .study_file import StudyPoint, load_study


@dataclass(frozen=True)
class RunOutcome:
    """What a worker sends back: the run file's bytes and a summary."""

    run_id: str
    status: str
    wall_seconds: float
    froude_dense: float
    netcdf: bytes
    resumed_from: int | None = None
    """Step of the checkpoint the run continued from, if any."""


class Launcher:
    """Starts local worker processes unless a stop was requested, and forwards stop
    signals (SIGINT, SIGTERM) to the running ones so they checkpoint and exit."""

    def __init__(self, stop: StopRequest | None = None) -> None:
        self.stop = stop
        self._lock = threading.RLock()
        self._children: set[subprocess.Popen] = set()
        if stop is not None:
            stop.add_listener(self.forward)

    @property
    def stopping(self) -> bool:
        """True once a stop was requested."""
        return self.stop is not None and self.stop.requested

    def start(self, command: list[str]) -> subprocess.Popen | None:
        """Start ``command`` with piped standard streams; ``None`` when stopping."""
        with self._lock:
            if self.stopping:
                return None
            child = subprocess.Popen(
                command,
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
            self._children.add(child)
            return child

    def finished(self, child: subprocess.Popen) -> None:
        """Forget a child that has exited."""
        with self._lock:
            self._children.discard(child)

    def forward(self, signum: int) -> None:
        """Send ``signum`` to every running child."""
        with self._lock:
            for child in self._children:
                if child.returncode is None:
                    child.send_signal(signum)


def execute_point(
    run_id: str,
    config_json: str,
    threads: int,
    checkpoint: str | None = None,
    resume: bool = True,
    launcher: Launcher | None = None,
) -> RunOutcome:
    """Run one point in a fresh Python process and return its netCDF file as bytes.

    Used by both executors (the local one and dask workers, even multi-threaded
    ones), so every run has its own Taichi runtime and workers need no shared
    disk: the caller writes the file. A child that crashes or is killed makes a
    failed outcome with the reason, not a lost study. ``checkpoint`` is the
    folder the worker checkpoints into (and, with ``resume``, continues from);
    ``launcher`` (local runs) starts the process, or not once a study is stopping.
    """
    launcher = launcher if launcher is not None else Launcher()
    request = json.dumps(
        {
            "config": json.loads(config_json),
            "threads": threads,
            "checkpoint": checkpoint,
            "resume": resume,
        }
    )
    with tempfile.TemporaryDirectory(prefix="taichi-sph-run-") as folder:
        out = Path(folder) / f"{run_id}.nc"
        child = launcher.start([sys.executable, "-m", "taichi_sph.worker", str(out)])
        if child is None:
            return RunOutcome(run_id, f"{INTERRUPTED} (not started)", 0.0, math.nan, b"")
        try:
            stdout, stderr = child.communicate(request)
        finally:
            launcher.finished(child)
        lines = stdout.strip().splitlines()
        stopped = child.returncode in (128 + signal.SIGINT, 128 + signal.SIGTERM)
        if (child.returncode != 0 and not stopped) or not lines or not out.is_file():
            if launcher.stopping:
                return RunOutcome(run_id, INTERRUPTED, 0.0, math.nan, b"")
            error = (stderr.strip().splitlines() or ["no output"])[-1]
            how = (
                f"killed by signal {-child.returncode}"
                if child.returncode < 0
                else f"exit code {child.returncode}"
            )
            return RunOutcome(run_id, f"failed: worker {how}: {error}", 0.0, math.nan, b"")
        summary = json.loads(lines[-1])
        return RunOutcome(
            run_id,
            summary["status"],
            summary["wall_seconds"],
            summary["froude_dense"],
            out.read_bytes(),
            summary.get("resumed_from"),
        )


@dataclass
class StudyProgress:
    """Overall bar on a terminal (runs done / total, elapsed, ETA), one line per run."""

    total: int
    stream: Any = sys.stderr
    done: int = 0
    start: float = field(default_factory=time.perf_counter)

    def finished(self, outcome: RunOutcome) -> None:
        self.done += 1
        elapsed = time.perf_counter() - self.start
        eta = elapsed / self.done * (self.total - self.done)
        resumed = (
            f" (resumed from step {outcome.resumed_from})"
            if outcome.resumed_from is not None
            else ""
        )
        self.stream.write(
            f"[{self.done}/{self.total}] {outcome.run_id}: {outcome.status}{resumed}, "
            f"{outcome.wall_seconds:.1f} s, Fr dense {outcome.froude_dense:.3f}  "
            f"(elapsed {elapsed:.0f} s, ETA {eta:.0f} s)\n"
        )
        self.stream.flush()

    def skipped(self, run_id: str) -> None:
        self.done += 1
        self.stream.write(f"[{self.done}/{self.total}] {run_id}: done before, skipped\n")
        self.stream.flush()

    def note(self, message: str) -> None:
        self.stream.write(f"{message}\n")
        self.stream.flush()


def _submit_all(
    points: Iterable[StudyPoint],
    workers: int,
    threads: int,
    scheduler: str | None,
    on_outcome: Callable[[RunOutcome], None],
    checkpoints: Callable[[StudyPoint], str | None],
    resume: bool,
    stop: StopRequest | None,
) -> None:
    points = list(points)
    if not points:
        return
    if scheduler is not None:
        from dask.distributed import Client, as_completed

        with Client(scheduler) as client:
            futures = [
                client.submit(
                    execute_point,
                    p.run_id,
                    p.config.to_json(),
                    threads,
                    key=f"taichi-sph-{p.run_id}",
                    pure=False,
                )
                for p in points
            ]
            for future in as_completed(futures):
                on_outcome(future.result())
                if stop is not None and stop.requested:
                    client.cancel([f for f in futures if not f.done()])
                    break
        return
    launcher = Launcher(stop)
    with ThreadPoolExecutor(max_workers=workers) as pool:  # each task spawns its own process
        ids = {
            pool.submit(
                execute_point,
                p.run_id,
                p.config.to_json(),
                threads,
                checkpoints(p),
                resume,
                launcher,
            ): p.run_id
            for p in points
        }
        pending: set[Future] = set(ids)
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                try:
                    outcome = future.result()
                except Exception as error:  # e.g. the child could not be started
                    outcome = RunOutcome(ids[future], f"failed: {error}", 0.0, math.nan, b"")
                on_outcome(outcome)


def run_study(
    name_or_path: str | os.PathLike,
    out: str | os.PathLike | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    force: bool = False,
    progress: bool = True,
    stop: StopRequest | None = None,
) -> Path:
    """Run every point of a study and write ``OUT/runs/<run_id>.nc`` and ``OUT/study.nc``.

    Completed run files are kept (resume) unless ``force``; other runs continue
    from their checkpoints in ``OUT/runs/<run_id>.nc.checkpoint/`` (local runs
    only: dask workers need no shared disk, so they do not checkpoint). Once
    ``stop`` is requested no run is started and running ones are sent the
    signal, so they checkpoint and end ``interrupted``. Returns the path of
    ``study.nc``.
    """
    from .result_dataset import write_bytes_atomic

    study = load_study(name_or_path)
    out_dir = Path(out) if out is not None else Path("results") / study.name
    cores = os.cpu_count() or 1
    workers = max(1, min(workers or 1, len(study.points)))
    threads = max(1, cores // workers)
    runs_dir = out_dir / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    reporter = StudyProgress(
        total=len(study.points), stream=sys.stderr if progress else io.StringIO()
    )
    todo = []
    for point in study.points:
        problem = None if force else run_file_problem(runs_dir / f"{point.run_id}.nc", point.config)
        if force or problem is not None:
            if problem is not None and (
                problem.startswith("unreadable") or problem == OTHER_CONFIGURATION
            ):
                reporter.note(f"{point.run_id}: {problem}; it is run again")
            todo.append(point)
        else:
            reporter.skipped(point.run_id)
    failures: dict[str, str] = {}

    def on_outcome(outcome: RunOutcome) -> None:
        if outcome.netcdf:
            write_bytes_atomic(outcome.netcdf, runs_dir / f"{outcome.run_id}.nc")
            folder = folder_for(runs_dir / f"{outcome.run_id}.nc")
            if outcome.status == "completed":
                discard(folder)
            elif outcome.status != INTERRUPTED:
                discard(folder, keep_last_good=True)
        else:
            failures[outcome.run_id] = outcome.status
        reporter.finished(outcome)

    def checkpoint_folder(point: StudyPoint) -> str:
        return str(folder_for(runs_dir / f"{point.run_id}.nc").resolve())

    _submit_all(todo, workers, threads, scheduler, on_outcome, checkpoint_folder, not force, stop)
    return write_study_dataset(study, out_dir, failures)
