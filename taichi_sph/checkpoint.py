"""Checkpoints: a run's complete state in one checksummed ``.npz`` file.

A run writing ``OUT.nc`` keeps its checkpoints in the folder ``OUT.nc.checkpoint/``:
``step-<step count>.npz`` (the last :attr:`CheckpointPolicy.keep` of them) and,
after a blow-up, ``last-good.npz`` (the state at the last passed health check,
for inspection). Each file holds :meth:`Solver.save_state` (particles in their
slot order, smoothing lengths, densities, velocities, the rates carried between
steps, cell starts, boundary, time and step counters), the diagnostic
:class:`RunRecord` so far, the configuration as JSON, the package version, the
wall time spent and a SHA-256 of all of it, so a truncated or corrupt file is
detected and never resumed from. Files are written to a temporary name and
renamed, and older checkpoints are deleted only after a newer one is in place.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import re
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__
from .config import CheckpointConfig, ConfigError, SimulationConfig
from .health import HEALTH_CHECK_INTERVAL
from .result_dataset import RunRecord, write_bytes_atomic

FORMAT = "taichi-sph-checkpoint-1"
LAST_GOOD = "last-good.npz"
_STEP_FILE = re.compile(r"^step-(\d+)\.npz$")
_STATIC_RECORD_FIELDS = ("t_star", "x", "z", "snapshot_t_star")
_IGNORED_RUNTIME = ("threads", "offline_cache")
"""Runtime settings a run may resume with changed (they do not change results on CPU)."""


class CheckpointError(RuntimeError):
    """A checkpoint file is unreadable, truncated or corrupt; the message names it."""


@dataclass(frozen=True)
class CheckpointPolicy:
    """Where (``folder``, see :func:`folder_for`) and how often a run checkpoints."""

    folder: Path
    schedule: CheckpointConfig = field(default_factory=CheckpointConfig)


@dataclass
class Checkpoint:
    """A checkpoint read back: solver state, diagnostics so far and provenance."""

    path: Path
    config_json: str
    package_version: str
    solver_state: dict[str, np.ndarray]
    record: RunRecord
    wall_seconds: float

    @property
    def step(self) -> int:
        """Steps taken (settling included) when it was written."""
        return int(self.solver_state["counters"][0])

    @property
    def config(self) -> SimulationConfig:
        """The configuration of the checkpointed run."""
        return SimulationConfig.from_dict(json.loads(self.config_json))


def folder_for(run_file: str | Path) -> Path:
    """The checkpoint folder of the run file ``run_file``: ``<run_file>.checkpoint``."""
    run_file = Path(run_file)
    return run_file.with_name(run_file.name + ".checkpoint")


def step_path(folder: Path, step: int) -> Path:
    """Path of the periodic checkpoint at ``step``."""
    return folder / f"step-{step:09d}.npz"


def step_files(folder: Path) -> list[Path]:
    """Periodic checkpoint files in ``folder``, oldest first (none if there is no such
    folder, also one that another process removed while it was being read: a run's
    start makes and removes it to test that it can write there)."""
    try:
        entries = list(folder.iterdir())
    except (FileNotFoundError, NotADirectoryError):
        return []
    found = [
        (int(m.group(1)), p) for p in entries if (m := _STEP_FILE.match(p.name)) and p.is_file()
    ]
    return [p for _, p in sorted(found)]


# ------------------------------------------------------------------ record
def _record_arrays(record: RunRecord, count: int) -> dict[str, np.ndarray]:
    """``record`` truncated to its first ``count`` output times, as arrays."""
    arrays: dict[str, np.ndarray] = {}
    for item in dataclasses.fields(RunRecord):
        values = getattr(record, item.name)
        if item.name in _STATIC_RECORD_FIELDS:
            arrays[item.name] = np.asarray(values, dtype=float)
        elif item.name != "snapshots":
            arrays[item.name] = np.asarray(values[:count], dtype=float)
    kept = sorted(t for t in record.snapshots if t in set(record.t_star[:count]))
    arrays["snapshot_keys"] = np.asarray(kept, dtype=float)
    for k, t in enumerate(kept):
        for name, values in record.snapshots[t].items():
            arrays[f"snapshot/{k}/{name}"] = np.asarray(values)
    return arrays


def _record_from_arrays(arrays: dict[str, np.ndarray]) -> RunRecord:
    values: dict = {}
    for item in dataclasses.fields(RunRecord):
        if item.name == "snapshots":
            continue
        if item.name not in arrays and item.default_factory is list:
            values[item.name] = []  # a diagnostic newer than the checkpoint's version
            continue
        stored = arrays[item.name]
        if item.name in ("x", "z"):
            values[item.name] = stored
        elif stored.ndim == 1:
            values[item.name] = [float(v) for v in stored]
        else:
            values[item.name] = list(stored)
    snapshots = {}
    for k, t in enumerate(arrays["snapshot_keys"]):
        prefix = f"snapshot/{k}/"
        snapshots[float(t)] = {
            key[len(prefix) :]: value for key, value in arrays.items() if key.startswith(prefix)
        }
    return RunRecord(**values, snapshots=snapshots)


# ------------------------------------------------------------ read, write
def _digest(arrays: dict[str, np.ndarray]) -> str:
    sha = hashlib.sha256()
    for key in sorted(arrays):
        value = np.ascontiguousarray(arrays[key])
        sha.update(f"{key}|{value.dtype.str}|{value.shape}|".encode())
        sha.update(value.tobytes())
    return sha.hexdigest()


def write_checkpoint(
    path: Path,
    config: SimulationConfig,
    solver_state: dict[str, np.ndarray],
    record: RunRecord,
    recorded: int,
    wall_seconds: float,
) -> Path:
    """Write one checkpoint atomically; ``recorded``: output times of ``record`` to keep.

    Raises ``OSError`` (e.g. a full disk) with every earlier file intact.
    """
    arrays = {f"solver/{k}": np.asarray(v) for k, v in solver_state.items()}
    arrays.update({f"record/{k}": v for k, v in _record_arrays(record, recorded).items()})
    arrays["format"] = np.array(FORMAT)
    arrays["config_json"] = np.array(config.to_json())
    arrays["package_version"] = np.array(__version__)
    arrays["wall_seconds"] = np.array(float(wall_seconds))
    arrays["sha256"] = np.array(_digest(arrays))
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return write_bytes_atomic(buffer.getvalue(), path, "checkpoint ")


def read_checkpoint(path: str | Path) -> Checkpoint:
    """Read and verify a checkpoint (raises :class:`CheckpointError` naming ``path``)."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {key: npz[key] for key in npz.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as error:
        raise CheckpointError(f"{path}: unreadable checkpoint ({error})") from error
    if str(arrays.get("format", "")) != FORMAT:
        raise CheckpointError(f"{path}: not a {FORMAT} file")
    stored = str(arrays.pop("sha256", ""))
    if stored != _digest(arrays):
        raise CheckpointError(f"{path}: corrupt checkpoint (checksum mismatch)")
    try:
        solver = {k[7:]: v for k, v in arrays.items() if k.startswith("solver/")}
        record = _record_from_arrays(
            {k[7:]: v for k, v in arrays.items() if k.startswith("record/")}
        )
        return Checkpoint(
            path=path,
            config_json=str(arrays["config_json"]),
            package_version=str(arrays["package_version"]),
            solver_state=solver,
            record=record,
            wall_seconds=float(arrays["wall_seconds"]),
        )
    except (KeyError, TypeError, ValueError) as error:
        raise CheckpointError(f"{path}: incomplete checkpoint ({error})") from error


def latest_checkpoint(folder: Path, problems: list[str] | None = None) -> Checkpoint | None:
    """The newest readable periodic checkpoint in ``folder``, or ``None``.

    Unreadable ones are skipped; their messages (with paths) go to ``problems``.
    """
    for path in reversed(step_files(folder)):
        try:
            return read_checkpoint(path)
        except CheckpointError as error:
            if problems is not None:
                problems.append(str(error))
    return None


def _comparable(config_json: str) -> dict:
    data = json.loads(config_json)
    for key in _IGNORED_RUNTIME:
        data["runtime"].pop(key, None)
    return data


def check_resumable(checkpoint: Checkpoint, config: SimulationConfig) -> None:
    """Raise :class:`ConfigError` unless ``checkpoint`` continues exactly ``config``."""
    if checkpoint.package_version != __version__:
        raise ConfigError(
            f"{checkpoint.path} was written by taichi-sph {checkpoint.package_version}, "
            f"this is {__version__}; it cannot be resumed (the diagnostics it carries may "
            "be defined otherwise)"
        )
    old, new = _comparable(checkpoint.config_json), _comparable(config.to_json())
    if old != new:
        changed = sorted(
            f"{section}.{key}"
            for section in new
            for key in set(old.get(section, {})) | set(new[section])
            if old.get(section, {}).get(key) != new[section].get(key)
        )
        raise ConfigError(
            f"{checkpoint.path} is of a different configuration ({', '.join(changed)} "
            "differ); rerun with the same arguments, or delete the checkpoint folder"
        )


def resume_or_start(
    folder: Path, config: SimulationConfig, resume: bool, strict: bool
) -> tuple[Checkpoint | None, list[str]]:
    """The checkpoint a run of ``config`` in ``folder`` continues from (``None``: start
    from the beginning), and notes on what was passed over.

    With ``resume``, the newest readable checkpoint is taken if it continues ``config``
    exactly. ``strict`` (the command line) refuses what does not fit with a
    :class:`ConfigError`: a checkpoint of another configuration, or checkpoints left
    when ``resume`` was not asked for. Otherwise (a study's worker) such checkpoints
    are set aside and deleted, so that stale ones never outrank the new run's.
    """
    notes: list[str] = []
    if not resume:
        if strict and step_files(folder):
            raise ConfigError(
                f"{folder} holds checkpoints of an earlier run: add --resume to continue "
                "it, or delete the folder"
            )
        if not strict:
            discard(folder)
        return None, notes
    problems: list[str] = []
    found = latest_checkpoint(folder, problems)
    notes += [f"skipped {problem}" for problem in problems]
    if found is not None:
        try:
            check_resumable(found, config)
        except ConfigError as error:
            if strict:
                raise
            notes.append(f"not resumed: {error}")
            found = None
    if found is None and not strict:
        discard(folder)
    return found, notes


def prune(folder: Path, keep: int) -> None:
    """Delete all but the newest ``keep`` periodic checkpoints."""
    for path in step_files(folder)[:-keep]:
        path.unlink(missing_ok=True)


def discard(folder: Path, keep_last_good: bool = False) -> None:
    """Remove the periodic checkpoints (a run that finished needs none), temporary
    leftovers and, unless ``keep_last_good``, the last good state; then the folder
    if it is empty."""
    if not folder.is_dir():
        return
    for path in step_files(folder):
        path.unlink(missing_ok=True)
    for path in folder.glob(".*.tmp"):
        path.unlink(missing_ok=True)
    if not keep_last_good:
        (folder / LAST_GOOD).unlink(missing_ok=True)
    if not any(folder.iterdir()):
        folder.rmdir()


class Checkpointer:
    """What a run does between two steps: honour a stop request, write periodic
    checkpoints, and keep a copy of the state at the last passed health check.

    Called as ``between_steps()`` by :meth:`Solver.settle` and
    :meth:`Solver.advance_to`, after the solver's own health check of that step
    (at multiples of :data:`~taichi_sph.health.HEALTH_CHECK_INTERVAL`); raises
    :class:`~taichi_sph.interruption.Interrupted` when ``stop`` was requested.
    """

    def __init__(
        self,
        solver,
        record: RunRecord,
        policy: CheckpointPolicy | None,
        stop=None,
        wall_seconds: float = 0.0,
    ) -> None:
        self.solver = solver
        self.record = record
        self.policy = policy
        self.stop = stop
        self._wall_before = wall_seconds
        self._start = time.perf_counter()
        self._last_write = self._start
        self._good: tuple[dict[str, np.ndarray], int] | None = None
        self.keep_good()

    @property
    def wall_seconds(self) -> float:
        """Wall time of the run so far, resumed parts included, s."""
        return self._wall_before + time.perf_counter() - self._start

    def __call__(self) -> None:
        if self.stop is not None:
            self.stop.check()
        step = self.solver.step_count
        if self.policy is not None:
            schedule = self.policy.schedule
            due = schedule.every_steps and step % schedule.every_steps == 0
            late = schedule.every_seconds and time.perf_counter() - self._last_write >= (
                schedule.every_seconds
            )
            if due or late:
                self.write()
        if step % HEALTH_CHECK_INTERVAL == 0:
            self.keep_good()  # the solver has just passed its health check of this step

    def keep_good(self) -> None:
        """Remember the current state as the last good one (``save_state`` copies)."""
        self._good = (self.solver.save_state(), self.record.recorded)

    def write(self) -> Path | None:
        """Write a periodic checkpoint now and prune old ones (``None`` without a policy)."""
        if self.policy is None:
            return None
        path = write_checkpoint(
            step_path(self.policy.folder, self.solver.step_count),
            self.solver.config,
            self.solver.save_state(),
            self.record,
            self.record.recorded,
            self.wall_seconds,
        )
        prune(self.policy.folder, self.policy.schedule.keep)
        self._last_write = time.perf_counter()
        return path

    def write_last_good(self) -> Path | None:
        """Save the last good state as ``last-good.npz`` (``None`` without a policy)."""
        if self.policy is None or self._good is None:
            return None
        state, recorded = self._good
        return write_checkpoint(
            self.policy.folder / LAST_GOOD,
            self.solver.config,
            state,
            self.record,
            recorded,
            self.wall_seconds,
        )
