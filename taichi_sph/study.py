"""Studies: a base configuration swept over axes into a grid of runs, run as
isolated processes (a local pool or a dask.distributed cluster), combined into
one ``study.nc`` (DATASET.md, "One study").

A study file is TOML::

    description = "one line"
    cost = "rough cost, e.g. 3 min on 2 cores"

    [base]                      # any SimulationConfig sections and fields
    case = { nx = 100 }
    scheme = { settle_steps = 2000 }
    output = { t_star_end = 6.0 }

    [axes]                      # the grid is the product of the axes
    density = [[1000.0, 1025.0], [910.0, 1000.0]]   # (light, heavy) pairs
    "case.nx" = [100, 200]                        # any "section.field"

    [[extra]]                   # points added to the grid (optional)
    density = [910.0, 1000.0]
    "case.depth_ratio" = 0.5
"""

from __future__ import annotations

import io
import itertools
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
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from .checkpoint import discard, folder_for
from .config import ConfigError, SimulationConfig
from .interruption import INTERRUPTED, StopRequest
from .result_dataset import PARTICLE_VARIABLES

STUDY_KEYS = {"description", "cost", "base", "axes", "extra"}
STUDY_DIMS = ("density_ratio", "resolution", "depth_ratio")
BUILT_IN_AXES = (
    "density",
    "case.density_light",
    "case.density_heavy",
    "case.nx",
    "case.depth_ratio",
)
AXIS_DIMENSIONS = {"scheme.name": "scheme"}
"""study.nc dimension names of swept fields other than their own field name."""


def axis_dimension(axis: str) -> str:
    """The study.nc dimension of a swept ``section.field``: its field name, or
    :data:`AXIS_DIMENSIONS` (``scheme.name`` becomes ``scheme``)."""
    return AXIS_DIMENSIONS.get(axis, axis.split(".")[-1])


@dataclass(frozen=True)
class StudyPoint:
    """One run of a study: its id, the swept values and the full configuration."""

    run_id: str
    values: dict[str, Any]
    config: SimulationConfig


@dataclass(frozen=True)
class Study:
    """A validated study file."""

    name: str
    path: Path
    description: str
    cost: str
    points: tuple[StudyPoint, ...]
    extra_axes: tuple[str, ...] = ()
    """Swept ``section.field`` names beyond density, nx and D/H: extra dimensions."""

    @property
    def dims(self) -> tuple[str, ...]:
        """Dimensions of ``study.nc`` that index runs."""
        return STUDY_DIMS + tuple(axis_dimension(axis) for axis in self.extra_axes)

    @property
    def largest_particle_count(self) -> int:
        """Fluid particles of the largest run."""
        return max(p.config.case.nx * p.config.case.nz for p in self.points)


def _checkout_studies() -> Path:
    return Path(__file__).resolve().parent.parent / "studies"


def study_files() -> dict[str, Path]:
    """Predefined studies by name: from the checkout's ``studies/``, else the wheel."""
    found: dict[str, Path] = {}
    checkout = _checkout_studies()
    if (checkout.parent / "pyproject.toml").is_file() and (checkout / "quick.toml").is_file():
        found.update({p.stem: p for p in sorted(checkout.glob("*.toml"))})
    if not found:
        try:
            package = resources.files("taichi_sph.studies")
            found.update(
                {
                    Path(p.name).stem: Path(str(p))
                    for p in package.iterdir()
                    if p.name.endswith(".toml")
                }
            )
        except ModuleNotFoundError:
            pass
    return dict(sorted(found.items()))


def resolve_study(name_or_path: str | os.PathLike) -> Path:
    """Path of a predefined study name or of a TOML file (ConfigError if neither)."""
    candidate = Path(name_or_path)
    if candidate.suffix == ".toml" or candidate.is_file():
        if not candidate.is_file():
            raise ConfigError(f"study file {candidate} does not exist")
        return candidate
    known = study_files()
    if str(name_or_path) not in known:
        raise ConfigError(
            f"unknown study {str(name_or_path)!r}; known studies: {', '.join(known) or 'none'}"
        )
    return known[str(name_or_path)]


def _set(data: dict, dotted: str, value: Any, where: str) -> None:
    section, _, key = dotted.partition(".")
    if not key or "." in key:
        raise ConfigError(f"{where}: axis {dotted!r} must be 'section.field' or 'density'")
    data.setdefault(section, {})
    if not isinstance(data[section], dict):
        raise ConfigError(f"{where}: section {section!r} must be a table")
    data[section][key] = value


def _apply(base: dict, values: dict[str, Any], where: str) -> dict:
    data = {k: dict(v) if isinstance(v, dict) else v for k, v in base.items()}
    for axis, value in values.items():
        if axis == "density":
            if not (isinstance(value, (list, tuple)) and len(value) == 2):
                raise ConfigError(
                    f"{where}: density values must be [light, heavy] pairs, got {value!r}"
                )
            _set(data, "case.density_light", value[0], where)
            _set(data, "case.density_heavy", value[1], where)
        else:
            _set(data, axis, value, where)
    return data


def _format(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        return "-".join(_format(v) for v in value)
    return str(value)


def run_id(config: SimulationConfig, values: dict[str, Any]) -> str:
    """Stable, readable id: case, density ratio, resolution, depth ratio, then any other
    swept field, e.g. ``lock-exchange_s0.910_nx300_dh1.00``."""
    case = config.case
    parts = [case.name, f"s{case.density_ratio:.3f}", f"nx{case.nx}", f"dh{case.depth_ratio:.2f}"]
    for axis in sorted(values):
        if axis not in BUILT_IN_AXES:
            value = values[axis]
            separator = "-" if isinstance(value, str) else ""
            parts.append(f"{axis_dimension(axis)}{separator}{_format(value)}")
    return "_".join(parts).replace(" ", "")


def load_study(name_or_path: str | os.PathLike) -> Study:
    """Read and validate a study (every point's configuration is built and checked)."""
    path = resolve_study(name_or_path)
    try:
        data = tomllib.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError as error:
        raise ConfigError(
            f"{path}: not UTF-8 text ({error.reason} at byte {error.start})"
        ) from error
    except OSError as error:
        raise ConfigError(f"{path}: cannot be read ({error.strerror or error})") from error
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{path}: malformed TOML: {error}") from error
    unknown = set(data) - STUDY_KEYS
    if unknown:
        raise ConfigError(
            f"{path}: unknown key(s) {', '.join(sorted(unknown))} "
            f"(known: {', '.join(sorted(STUDY_KEYS))})"
        )
    for key in ("description", "cost"):
        if not isinstance(data.get(key, ""), str):
            raise ConfigError(f"{path}: {key} must be a string")
    base = data.get("base", {})
    axes = data.get("axes", {})
    extra = data.get("extra", [])
    if not isinstance(base, dict) or not isinstance(axes, dict):
        raise ConfigError(f"{path}: [base] and [axes] must be tables")
    if not isinstance(extra, list) or not all(isinstance(e, dict) for e in extra):
        raise ConfigError(f"{path}: [[extra]] must be an array of tables")
    for axis, values in axes.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{path}: axis {axis!r} must be a non-empty array")
    combos = [dict(zip(axes, combo, strict=True)) for combo in itertools.product(*axes.values())]
    combos += [dict(e) for e in extra]
    points, seen = [], set()
    for values in combos:
        try:
            config = SimulationConfig.from_dict(_apply(base, values, str(path)))
        except ConfigError as error:
            raise ConfigError(f"{path}: {error}") from error
        rid = run_id(config, values)
        if rid not in seen:
            seen.add(rid)
            points.append(StudyPoint(run_id=rid, values=values, config=config))
    if not points:
        raise ConfigError(f"{path}: the study has no runs")
    extra_axes = sorted({axis for values in combos for axis in values} - set(BUILT_IN_AXES))
    return Study(
        name=path.stem,
        path=path,
        description=data.get("description", ""),
        cost=data.get("cost", ""),
        points=tuple(points),
        extra_axes=tuple(extra_axes),
    )


# ------------------------------------------------------------------ execution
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
    run_id_: str,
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
        out = Path(folder) / f"{run_id_}.nc"
        child = launcher.start([sys.executable, "-m", "taichi_sph.worker", str(out)])
        if child is None:
            return RunOutcome(run_id_, f"{INTERRUPTED} (not started)", 0.0, math.nan, b"")
        try:
            stdout, stderr = child.communicate(request)
        finally:
            launcher.finished(child)
        lines = stdout.strip().splitlines()
        stopped = child.returncode in (128 + signal.SIGINT, 128 + signal.SIGTERM)
        if (child.returncode != 0 and not stopped) or not lines or not out.is_file():
            if launcher.stopping:
                return RunOutcome(run_id_, INTERRUPTED, 0.0, math.nan, b"")
            error = (stderr.strip().splitlines() or ["no output"])[-1]
            how = (
                f"killed by signal {-child.returncode}"
                if child.returncode < 0
                else f"exit code {child.returncode}"
            )
            return RunOutcome(run_id_, f"failed: worker {how}: {error}", 0.0, math.nan, b"")
        summary = json.loads(lines[-1])
        return RunOutcome(
            run_id_,
            summary["status"],
            summary["wall_seconds"],
            summary["froude_dense"],
            out.read_bytes(),
            summary.get("resumed_from"),
        )


OTHER_CONFIGURATION = "made with another configuration"


def _as_made(stored: dict[str, Any]) -> dict[str, Any]:
    """A stored configuration dict as the version that wrote it ran it, runtime aside.

    A field added later is missing from older files; its dataclass default (not a
    preset's value) is what those versions did, since a new field's default keeps
    the behaviour from before it existed. Rebuilding the file's configuration with
    ``from_dict`` would instead fill in today's preset value, and an improved-preset
    file of 0.2.0 would pass for the 0.3.0 preset.
    """
    defaults = SimulationConfig().to_dict()
    made = {key: value for key, value in stored.items() if key not in defaults}
    for section, values in defaults.items():
        if section != "runtime":
            made[section] = {**values, **stored.get(section, {})}
    return made


def run_file_problem(path: Path, config: SimulationConfig | None = None) -> str | None:
    """Why ``path`` is not a complete run file (of ``config``, if given; ``None`` if it is).

    The whole file is read, so a truncated or corrupt file is caught even when
    its header survived. With ``config``, a completed file whose stored
    configuration differs from it in anything but the runtime settings (threads,
    precision, arch: how, not what, was computed) is reported as
    :data:`OTHER_CONFIGURATION`: a study file or a preset that changed is not
    silently answered with old runs (fields missing from older files: :func:`_as_made`).
    """
    if not path.is_file():
        return "missing"
    try:
        with xr.open_dataset(path, engine="netcdf4") as ds:
            ds.load()
            status = ds.attrs.get("status")
            stored = ds.attrs.get("run_config_json")
    except (OSError, ValueError, RuntimeError, KeyError) as error:
        return f"unreadable run file {path} ({error})"
    if status != "completed":
        return f"status {status!r}"
    if config is not None:
        try:
            made = json.loads(stored)
        except (TypeError, ValueError):
            return OTHER_CONFIGURATION
        if not isinstance(made, dict) or _as_made(made) != _as_made(json.loads(config.to_json())):
            return OTHER_CONFIGURATION
    return None


def run_file_complete(path: Path, config: SimulationConfig | None = None) -> bool:
    """True if ``path`` is a readable, completed run file (of ``config``, if given)."""
    return run_file_problem(path, config) is None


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

    def skipped(self, run_id_: str) -> None:
        self.done += 1
        self.stream.write(f"[{self.done}/{self.total}] {run_id_}: done before, skipped\n")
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


def _study_coordinates(study: Study, point: StudyPoint) -> dict[str, Any]:
    case = point.config.case
    where: dict[str, Any] = {
        "density_ratio": round(case.density_ratio, 3),
        "resolution": case.nx,
        "depth_ratio": round(case.depth_ratio, 3),
    }
    for axis in study.extra_axes:
        section, name = axis.split(".")
        value = getattr(getattr(point.config, section), name)
        where[axis_dimension(axis)] = int(value) if isinstance(value, bool) else value
    return where


def write_study_dataset(
    study: Study, out_dir: Path, failures: dict[str, str] | None = None
) -> Path:
    """Combine the study's run files into ``out_dir/study.nc`` (missing or failed: NaN)."""
    from .result_dataset import write_dataset

    failures = failures or {}
    runs_dir = out_dir / "runs"
    dims = study.dims
    where_of = {p.run_id: _study_coordinates(study, p) for p in study.points}
    coords = {dim: sorted({where_of[p.run_id][dim] for p in study.points}) for dim in dims}
    shape = tuple(len(coords[d]) for d in dims)
    status = np.full(shape, "missing", dtype=object)
    run_ids = np.full(shape, "", dtype=object)
    densities = {
        name: np.full(shape, np.nan) for name in ("density_light", "density_heavy", "lock_depth")
    }
    pieces = []
    for point in study.points:
        where = where_of[point.run_id]
        index = tuple(coords[d].index(where[d]) for d in dims)
        run_ids[index] = point.run_id
        densities["density_light"][index] = point.config.case.density_light
        densities["density_heavy"][index] = point.config.case.density_heavy
        densities["lock_depth"][index] = point.config.case.lock_depth
        path = runs_dir / f"{point.run_id}.nc"
        if path.is_file():
            try:
                with xr.open_dataset(path, engine="netcdf4") as ds:
                    status[index] = ds.attrs.get("status", "unknown")
                    piece = ds.drop_vars([v for v in PARTICLE_VARIABLES if v in ds])
                    piece = piece.drop_dims(
                        [d for d in ("snapshot", "particle") if d in piece.dims]
                    )
                    piece = piece.load()
            except (OSError, ValueError, RuntimeError) as error:
                status[index] = f"failed: unreadable run file ({error})"
                continue
            if status[index] != "completed":
                continue
            piece.attrs = {}
            piece = piece.reset_coords("time")  # differs between density ratios
            pieces.append(piece.expand_dims({d: [where[d]] for d in dims}))
        elif point.run_id in failures:
            status[index] = failures[point.run_id]
    if pieces:
        combined = xr.merge(pieces, join="outer", compat="no_conflicts", combine_attrs="drop")
        combined = combined.reindex({d: coords[d] for d in dims}).set_coords("time")
        for piece in pieces:  # the merge drops every variable's attributes: units, comments
            for name, variable in piece.variables.items():
                if not combined[name].attrs:
                    combined[name].attrs = dict(variable.attrs)
    else:
        combined = xr.Dataset(coords={d: coords[d] for d in dims})
    for name, values in densities.items():
        combined[name] = (dims, values)
    combined["density_light"].attrs.update(long_name="light fluid rest density", units="kg m-3")
    combined["density_heavy"].attrs.update(long_name="heavy fluid rest density", units="kg m-3")
    combined["lock_depth"].attrs.update(
        long_name="depth D of the heavy fluid in the lock", units="m"
    )
    combined["status"] = (dims, status.astype(str))
    combined["run_id"] = (dims, run_ids.astype(str))
    combined["density_ratio"].attrs.update(long_name="density ratio rho1/rho2", units="1")
    combined["resolution"].attrs.update(long_name="particles along the tank (nx)", units="1")
    combined["depth_ratio"].attrs.update(long_name="lock depth ratio D/H", units="1")
    for axis in study.extra_axes:
        name = axis_dimension(axis)
        combined[name].attrs.update(long_name=f"swept configuration field {axis}", units="1")
    combined["status"].attrs.update(long_name="run status", units="1")
    combined["run_id"].attrs.update(long_name="run file id (runs/<run_id>.nc)", units="1")
    combined.attrs = {
        "Conventions": "CF-1.10",
        "title": f"taichi-sph study {study.name}",
        "study": study.name,
        "case": ",".join(sorted({p.config.case.name for p in study.points})),
        "description": study.description,
        "study_file": study.path.read_text(),
        "runs": len(study.points),
        "completed": int(np.sum(status == "completed")),
    }
    return write_dataset(combined, out_dir / "study.nc")


def open_study(path: str | os.PathLike) -> xr.Dataset:
    """Open a ``study.nc`` (or the directory holding it)."""
    path = Path(path)
    if path.is_dir():
        path = path / "study.nc"
    return xr.open_dataset(path, engine="netcdf4")
