"""Running a study: every point in a fresh Python process, from a local pool or on a
dask.distributed cluster, with stop signals forwarded and results placed as they come."""

from __future__ import annotations

import io
import json
import math
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import xarray as xr

from .checkpoint import discard, folder_for
from .errors import ConfigError
from .interruption import INTERRUPTED, StopRequest
from .locking import exclusive
from .parameters import estimated_particle_steps
from .preflight import (
    available_memory,
    check_writable_folder,
    cores,
    remove_stale_temporaries,
    runs_at_a_time,
)
from .progress import StudyProgress
from .study_dataset import OTHER_CONFIGURATION, run_file_problem, write_study_dataset
from .study_file import Study, StudyPoint, load_study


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
    file: str | None = None
    """The run file the worker wrote beside its target (local runs; then no bytes)."""


class Launcher:
    """Starts local worker processes unless a stop was requested, and forwards stop
    signals (SIGINT, SIGTERM) to the running ones so they checkpoint and exit."""

    def __init__(self, stop: StopRequest | None = None) -> None:
        self.stop = stop
        self._lock = threading.RLock()
        self._children: set[subprocess.Popen] = set()
        self._halted = False
        if stop is not None:
            stop.add_listener(self.forward)

    @property
    def stopping(self) -> bool:
        """True once a stop was requested, or the study halted."""
        return self._halted or (self.stop is not None and self.stop.requested)

    def halt(self) -> None:
        """Start no more runs (those running finish)."""
        with self._lock:
            self._halted = True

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
    out: str | None = None,
) -> RunOutcome:
    """Run one point in a fresh Python process.

    Used by both executors (the local one and dask workers, even multi-threaded
    ones), so every run has its own Taichi runtime. A child that crashes or is killed
    makes a failed outcome with the reason, not a lost study; it dies with the process
    that started it. ``checkpoint`` is the folder the worker checkpoints into (and,
    with ``resume``, continues from); ``launcher`` (local runs) starts the process, or
    not once a study is stopping. ``out`` (local runs) is where the worker writes its
    run file, beside the file's target, to be renamed into place; without it (dask
    workers need no shared disk) the file comes back as bytes.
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
    if out is not None:
        return _run_worker(run_id, request, Path(out), launcher, keep_file=True)
    with tempfile.TemporaryDirectory(prefix="taichi-sph-run-") as folder:
        return _run_worker(run_id, request, Path(folder) / f"{run_id}.nc", launcher, False)


TAICHI_LOG_RECORD = re.compile(r"^\[[TDIWEC] \d\d/\d\d/\d\d \d\d:\d\d:\d\d\.\d+ \d+\] ")
"""The start of a line of Taichi's own log (``[W 12/22/26 03:47:28.145 22901] ...``)."""


def failure_reason(stderr: str) -> str:
    """The line of a failed worker's standard error that says why: its last line that
    is not one of Taichi's log records (which Taichi may print after the error, as its
    runtime stops), else its last line, else "no output"."""
    lines = stderr.strip().splitlines()
    reasons = [line for line in lines if not TAICHI_LOG_RECORD.match(line)]
    return (reasons or lines or ["no output"])[-1]


def _run_worker(
    run_id: str, request: str, out: Path, launcher: Launcher, keep_file: bool
) -> RunOutcome:
    command = [sys.executable, "-m", "taichi_sph.worker", str(out), str(os.getpid())]
    child = launcher.start(command)
    if child is None:
        return RunOutcome(run_id, f"{INTERRUPTED} (not started)", 0.0, math.nan, b"")
    try:
        stdout, stderr = child.communicate(request)
    finally:
        launcher.finished(child)
    lines = stdout.strip().splitlines()
    stopped = child.returncode in (128 + signal.SIGINT, 128 + signal.SIGTERM)
    if (child.returncode != 0 and not stopped) or not lines or not out.is_file():
        out.unlink(missing_ok=True)
        if launcher.stopping:
            return RunOutcome(run_id, INTERRUPTED, 0.0, math.nan, b"")
        error = failure_reason(stderr)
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
        b"" if keep_file else out.read_bytes(),
        summary.get("resumed_from"),
        str(out) if keep_file else None,
    )


def _submit_all(
    points: Iterable[StudyPoint],
    workers: int,
    threads: int,
    client,
    on_outcome: Callable[[RunOutcome], None],
    runs_dir: Path,
    resume: bool,
    launcher: Launcher,
    reporter: StudyProgress,
) -> None:
    points = list(points)
    if not points:
        return
    if client is not None:
        from dask.distributed import as_completed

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
        for future in as_completed(futures, loop=client.loop):
            on_outcome(future.result())
            if launcher.stopping:
                client.cancel([f for f in futures if not f.done()])
                break
        return

    def run_and_place(point: StudyPoint) -> None:
        # in the pool's thread, so that a run's result is placed (or the study halted)
        # before that thread starts the next run
        reporter.started(point.run_id)
        try:
            outcome = execute_point(
                point.run_id,
                point.config.to_json(),
                threads,
                str(folder_for(_run_file(runs_dir, point.run_id)).resolve()),
                resume,
                launcher,
                str(_partial_file(runs_dir, point.run_id)),
            )
        except Exception as error:  # e.g. the child could not be started
            outcome = RunOutcome(point.run_id, f"failed: {error}", 0.0, math.nan, b"")
        on_outcome(outcome)

    with ThreadPoolExecutor(max_workers=workers) as pool:  # each task spawns its own process
        for future in [pool.submit(run_and_place, p) for p in points]:
            future.result()


STUDY_LOCK = ".taichi-sph-study.lock"
"""The lock file in a study folder, held by the one study that writes into it."""


def _run_file(runs_dir: Path, run_id: str) -> Path:
    return runs_dir / f"{run_id}.nc"


def _partial_file(runs_dir: Path, run_id: str) -> Path:
    """Where a local worker writes its run file, beside the target (renamed into place)."""
    return runs_dir / f".{run_id}.nc.partial"


def _dask_client(scheduler: str):
    from dask.distributed import Client

    try:
        # not the process's default scheduler: xarray would then take its file locks
        # from the cluster (and from a client that failed to connect, fail to write)
        return Client(scheduler, timeout="20s", set_as_default=False)
    except (OSError, ValueError, TypeError) as error:
        raise ConfigError(f"--scheduler {scheduler!r}: cannot reach it ({error})") from error


def _refuse_another_study(out_dir: Path, study: Study, force: bool) -> None:
    """A folder holds one study: refuse another's (by name) unless ``force``."""
    existing = out_dir / "study.nc"
    if force or not existing.is_file():
        return
    try:
        with xr.open_dataset(existing, engine="netcdf4") as ds:
            other = ds.attrs.get("study")
    except (OSError, ValueError, RuntimeError):
        return  # unreadable: it is replaced
    if other is not None and other != study.name:
        raise ConfigError(
            f"{out_dir} holds the results of study {other!r}, not {study.name!r}: give "
            "another --out, or --force to replace them"
        )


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

    ``workers`` local runs go at a time, each with the cores shared out among them as
    threads; by default (``None``) one per core, as many as there are runs to do and as
    the memory holds (:func:`~taichi_sph.preflight.runs_at_a_time`); with a
    ``scheduler``, 1 (the cluster sets the pace) unless given.

    Completed run files of the same configuration are kept (resume) unless ``force``;
    other runs continue from their checkpoints in ``OUT/runs/<run_id>.nc.checkpoint/``
    (local runs only: dask workers need no shared disk, so they do not checkpoint).
    One study at a time writes into a folder (:data:`STUDY_LOCK`; a second is refused
    with :class:`~taichi_sph.locking.Busy`), and not into another study's folder. Once
    ``stop`` is requested no run is started and running ones are sent the signal, so
    they checkpoint and end ``interrupted``. A result that cannot be placed stops the
    study from starting more runs; ``study.nc`` is written for what it has and an
    ``OSError`` says which. Returns the path of ``study.nc``.
    """
    study = load_study(name_or_path)
    out_dir = Path(out) if out is not None else Path("results") / study.name
    runs_dir = out_dir / "runs"
    try:
        runs_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ConfigError(f"cannot write to {runs_dir}: {error.strerror or error}") from error
    check_writable_folder(runs_dir, "--out")
    reporter = StudyProgress(len(study.points), sys.stderr if progress else io.StringIO())
    try:
        return _run_study_locked(
            study, out_dir, runs_dir, workers, scheduler, force, stop, reporter
        )
    finally:
        reporter.close()


def _run_study_locked(
    study: Study,
    out_dir: Path,
    runs_dir: Path,
    workers: int | None,
    scheduler: str | None,
    force: bool,
    stop: StopRequest | None,
    reporter: StudyProgress,
) -> Path:
    with exclusive(out_dir / STUDY_LOCK, f"study folder {out_dir}") as takeover:
        if takeover is not None:
            reporter.note(takeover)
        _refuse_another_study(out_dir, study, force)
        for point in study.points:
            remove_stale_temporaries(_run_file(runs_dir, point.run_id))
            remove_stale_temporaries(_partial_file(runs_dir, point.run_id))
            _partial_file(runs_dir, point.run_id).unlink(missing_ok=True)
        remove_stale_temporaries(out_dir / "study.nc")
        client = _dask_client(scheduler) if scheduler is not None else None
        try:
            todo = longest_first(_points_to_run(study, runs_dir, force, reporter))
            chosen = _workers_for(todo, workers, scheduler)
            threads = max(1, cores() // chosen)
            if todo:
                pace = f"on {scheduler}" if client is not None else f"{chosen} at a time"
                reporter.note(f"{len(todo)} run(s) to do, {pace}, {threads} thread(s) each")
                if client is None:  # a cluster's runs start where and when it decides
                    costs = {p.run_id: estimated_particle_steps(p.config) for p in todo}
                    reporter.plan(costs, chosen)
            failures, unplaced = _run_points(
                todo, chosen, threads, client, runs_dir, not force, stop, reporter
            )
        finally:
            if client is not None:
                client.close()
        path = write_study_dataset(study, out_dir, failures)
    if unplaced is not None:
        raise unplaced
    return path


def longest_first(points: list[StudyPoint]) -> list[StudyPoint]:
    """``points`` in the order a study starts them: the costliest first
    (:func:`~taichi_sph.parameters.estimated_particle_steps`; ties in study order), so
    that no long run is left to finish alone while the other workers idle."""
    return sorted(points, key=lambda point: -estimated_particle_steps(point.config))


def _workers_for(todo: list[StudyPoint], workers: int | None, scheduler: str | None) -> int:
    """Runs at a time: ``workers`` (at most one per run), or by default one per core as
    the memory allows (:func:`~taichi_sph.preflight.runs_at_a_time`), 1 with a scheduler."""
    if workers is not None:
        return max(1, min(workers, len(todo)))
    if scheduler is not None:
        return 1
    return runs_at_a_time([p.config for p in todo], cores(), available_memory())


def _points_to_run(
    study: Study, runs_dir: Path, force: bool, reporter: StudyProgress
) -> list[StudyPoint]:
    todo = []
    for point in study.points:
        problem = (
            None if force else run_file_problem(_run_file(runs_dir, point.run_id), point.config)
        )
        if force or problem is not None:
            if problem is not None and (
                problem.startswith("unreadable") or problem == OTHER_CONFIGURATION
            ):
                reporter.note(f"{point.run_id}: {problem}; it is run again")
            todo.append(point)
        else:
            reporter.skipped(point.run_id)
    return todo


def _run_points(
    todo: list[StudyPoint],
    workers: int,
    threads: int,
    client,
    runs_dir: Path,
    resume: bool,
    stop: StopRequest | None,
    reporter: StudyProgress,
) -> tuple[dict[str, str], OSError | None]:
    """Run ``todo`` and place each result as it comes; returns the failures that left no
    run file (by run id) and the error of a result that could not be placed."""
    from .result_dataset import write_bytes_atomic

    failures: dict[str, str] = {}
    unplaced: list[OSError] = []
    launcher = Launcher(stop)
    placing = threading.Lock()

    def on_outcome(outcome: RunOutcome) -> None:
        with placing:
            place(outcome)

    def place(outcome: RunOutcome) -> None:
        target = _run_file(runs_dir, outcome.run_id)
        try:
            if outcome.file is not None:
                os.replace(outcome.file, target)
            elif outcome.netcdf:
                write_bytes_atomic(outcome.netcdf, target)
        except OSError as error:
            if outcome.file is not None:
                Path(outcome.file).unlink(missing_ok=True)
            failures[outcome.run_id] = f"failed: cannot place the run file ({error})"
            unplaced.append(
                OSError(
                    error.errno,
                    f"cannot place the result of {outcome.run_id} at {target} "
                    f"({error.strerror or error}); no further run was started, and "
                    "study.nc holds what the study has",
                )
            )
            launcher.halt()
            reporter.finished(outcome)
            return
        if outcome.file is not None or outcome.netcdf:
            folder = folder_for(target)
            if outcome.status == "completed":
                discard(folder)
            elif outcome.status != INTERRUPTED:
                discard(folder, keep_last_good=True)
        else:
            failures[outcome.run_id] = outcome.status
        reporter.finished(outcome)

    _submit_all(todo, workers, threads, client, on_outcome, runs_dir, resume, launcher, reporter)
    return failures, (unplaced[0] if unplaced else None)
