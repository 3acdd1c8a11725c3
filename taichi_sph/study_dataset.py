"""The study dataset: ``study.nc`` combined from a study's run files, and the checks
that say whether a run file answers a point of the study."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from . import __version__
from .config import SimulationConfig
from .result_dataset import PARTICLE_VARIABLES, STUDY_VARIABLES, VARIABLES
from .study_file import Study, StudyPoint, axis_dimension

OTHER_CONFIGURATION = "made with another configuration"


def config_as_run_by_its_version(stored: dict[str, Any]) -> dict[str, Any]:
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
    silently answered with old runs (fields missing from older files:
    :func:`config_as_run_by_its_version`).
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
        wanted = config_as_run_by_its_version(json.loads(config.to_json()))
        if not isinstance(made, dict) or config_as_run_by_its_version(made) != wanted:
            return OTHER_CONFIGURATION
    return None


def run_file_complete(path: Path, config: SimulationConfig | None = None) -> bool:
    """True if ``path`` is a readable, completed run file (of ``config``, if given)."""
    return run_file_problem(path, config) is None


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


STALE = "stale: made with another configuration"
"""Status of a point whose run file is of another configuration than the point's."""


PROVENANCE = ("package_version", "git_commit", "steps", "wall_time", "cpu_threads")
"""Run-file attributes that ``study.nc`` keeps per point, as variables."""


def _point_result(
    path: Path, point: StudyPoint, failures: dict[str, str]
) -> tuple[str, xr.Dataset | None, dict[str, Any]]:
    """A point's status, its data if completed in the point's configuration, and the
    provenance of the run file that answers it (empty if none does).

    What the study run in progress said of a point without a run file (its worker
    failed, or it did not start) ranks above any older file; a file of another
    configuration is reported stale and its data left out; a file that cannot be read
    whole (a checksum fails, it is truncated) is reported with its path.
    """
    if point.run_id in failures:
        return failures[point.run_id], None, {}
    problem = run_file_problem(path, point.config)
    if problem == "missing":
        return "missing", None, {}
    if problem == OTHER_CONFIGURATION:
        return STALE, None, {}
    if problem is not None and problem.startswith("unreadable"):
        return f"failed: {problem}", None, {}
    with xr.open_dataset(path, engine="netcdf4") as ds:
        provenance = {name: ds.attrs[name] for name in PROVENANCE if name in ds.attrs}
        if problem is not None:
            return str(ds.attrs.get("status", "unknown")), None, provenance
        piece = ds.drop_vars([v for v in PARTICLE_VARIABLES if v in ds])
        piece = piece.drop_dims([d for d in ("snapshot", "particle") if d in piece.dims])
        piece = piece.load()
    piece.attrs = {}
    return "completed", piece, provenance


def write_study_dataset(
    study: Study, out_dir: Path, failures: dict[str, str] | None = None
) -> Path:
    """Combine the study's run files into ``out_dir/study.nc`` (missing, failed or stale:
    NaN, with the reason in ``status``); ``failures`` are what the study run in progress
    said of points it left without a run file."""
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
    provenance = {
        "package_version": np.full(shape, "", dtype=object),
        "git_commit": np.full(shape, "", dtype=object),
        "steps": np.full(shape, np.nan),
        "wall_time": np.full(shape, np.nan),
        "cpu_threads": np.full(shape, np.nan),
    }
    pieces = []
    for point in study.points:
        where = where_of[point.run_id]
        index = tuple(coords[d].index(where[d]) for d in dims)
        run_ids[index] = point.run_id
        densities["density_light"][index] = point.config.case.density_light
        densities["density_heavy"][index] = point.config.case.density_heavy
        densities["lock_depth"][index] = point.config.case.lock_depth
        status[index], piece, made = _point_result(runs_dir / f"{point.run_id}.nc", point, failures)
        for name, value in made.items():
            provenance[name][index] = value
        if piece is not None:
            piece = piece.reset_coords("time")  # differs between density ratios
            pieces.append(piece.expand_dims({d: [where[d]] for d in dims}))
    if pieces:
        combined = xr.merge(pieces, join="outer", compat="no_conflicts", combine_attrs="drop")
        combined = combined.reindex({d: coords[d] for d in dims}).set_coords("time")
        for piece in pieces:  # the merge drops every variable's attributes: units, comments
            for name, variable in piece.variables.items():
                if not combined[name].attrs:
                    combined[name].attrs = dict(variable.attrs)
    else:
        combined = xr.Dataset(coords={d: coords[d] for d in dims})
    for name, values in {**densities, **provenance}.items():
        combined[name] = (dims, values.astype(str) if values.dtype == object else values)
    combined["status"] = (dims, status.astype(str))
    combined["run_id"] = (dims, run_ids.astype(str))
    for name in (*STUDY_VARIABLES, *PROVENANCE):
        combined[name].attrs.update(VARIABLES[name])
    for axis in study.extra_axes:
        name = axis_dimension(axis)
        combined[name].attrs.update(long_name=f"swept configuration field {axis}")
        if combined[name].dtype.kind in "fiub":
            combined[name].attrs.update(units="1")
    versions = sorted({str(v) for v in provenance["package_version"].ravel() if v})
    combined.attrs = {
        "Conventions": "CF-1.10",
        "title": f"taichi-sph study {study.name}",
        "source": f"taichi-sph {__version__}; runs by " + (", ".join(versions) or "none"),
        "history": f"taichi-sph {__version__}: study {study.name} combined from its run "
        "files (their provenance in package_version, git_commit, steps, wall_time, "
        "cpu_threads)",
        "study": study.name,
        "case": ",".join(sorted({p.config.case.name for p in study.points})),
        "description": study.description,
        "study_file": study.text,
        "study_file_sha256": study.sha256,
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
