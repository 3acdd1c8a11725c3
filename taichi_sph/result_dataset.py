"""Result files (``shared/DATASET.md``): one table of names, units and long names,
the dataset built from a run's records, and an atomic netCDF writer."""

from __future__ import annotations

import dataclasses
import errno
import json
import os
import secrets
import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from . import __version__
from .config import ConfigError, SimulationConfig
from .diagnostics import DEPTH_COMMENT, FRONT_COMMENT, PROFILE_COMMENT, SPEED_COMMENT
from .energy_budget import PARTICLE_TERMS, TERM_WORK_COMMENT, TERMS, with_residual
from .parameters import Parameters
from .particle_kinds import FLAG_MEANINGS, FLAG_VALUES
from .walls import unread_scheme_fields

VARIABLES: dict[str, dict[str, str]] = {
    "t_star": {
        "long_name": "dimensionless time t sqrt(g'/H)",
        "units": "1",
        "comment": "a dimensionless coordinate, not a CF time axis: the time in s since "
        "the gate was removed is the auxiliary coordinate 'time'",
    },
    "time": {"long_name": "time since gate removal", "units": "s"},
    "current": {"long_name": "gravity current (dense: along the bed; light: along the top)"},
    "term": {"long_name": "term of the scheme in the energy budget"},
    "term_work": {
        "long_name": "cumulative energy change per unit width caused by each term",
        "units": "J m-1",
        "comment": TERM_WORK_COMMENT,
    },
    "x": {"long_name": "horizontal position of profile cell centre", "units": "m", "axis": "X"},
    "z": {
        "long_name": "height of profile cell centre above the bed",
        "units": "m",
        "positive": "up",
        "axis": "Z",
    },
    "snapshot": {"long_name": "t* of stored particle states", "units": "1"},
    "particle": {"long_name": "particle index within a snapshot", "units": "1"},
    "front_position": {
        "long_name": "distance of the current's nose from the gate",
        "units": "m",
        "comment": FRONT_COMMENT,
    },
    "current_depth": {
        "long_name": "mean thickness of the current behind its head",
        "units": "m",
        "comment": DEPTH_COMMENT,
    },
    "interface_height": {
        "long_name": "thickness of the dense layer in each column",
        "units": "m",
        "comment": "dense-particle volume (m/rho) per column width",
    },
    "pressure": {
        "long_name": "pressure at the profile cell centres",
        "units": "Pa",
        "comment": PROFILE_COMMENT,
    },
    "dense_fraction": {
        "long_name": "dense share of fluid volume at the profile cell centres",
        "units": "1",
        "comment": PROFILE_COMMENT + "; q_j is 1 for a dense particle, 0 for a light one",
    },
    "bed_pressure": {
        "long_name": "pressure on the bed",
        "units": "Pa",
        "comment": "mean of p + rho g z over particles within 2 spacings of the bed",
    },
    "kinetic_energy": {"long_name": "kinetic energy of the fluid per unit width", "units": "J m-1"},
    "potential_energy": {
        "long_name": "potential energy of the fluid above the bed per unit width",
        "units": "J m-1",
    },
    "compression_energy": {
        "long_name": "compression energy of the fluid per unit width",
        "units": "J m-1",
        "comment": (
            "sum of m e(rho), e = integral of p / rho^2 d rho from the rest density (Tait "
            "law, each phase's B): the weakly compressible fluid's elastic energy"
        ),
    },
    "buoyancy_energy": {
        "long_name": "potential energy of the dense fluid's excess weight per unit width",
        "units": "J m-1",
        "comment": (
            "sum of (1 - rho1/rho2) m g z over the dense particles: what the current can "
            "release; kinetic_energy over its drop from t_star = 0 is 1 for a current that "
            "loses no energy (Benjamin's), under 1 when energy is dissipated"
        ),
    },
    "interface_rms_departure": {
        "long_name": "RMS departure of the dense-layer thickness from its initial value",
        "units": "m",
        "comment": "on columns a whole number of particle spacings wide, about 2 cm",
    },
    "crossed_fraction": {
        "long_name": "share of fluid particles on the other phase's side of the initial interface",
        "units": "1",
        "comment": "static case: interface at half depth; lock: z = D",
    },
    "front_speed": {"long_name": "fitted front speed", "units": "m s-1", "comment": SPEED_COMMENT},
    "froude_number": {"long_name": "Froude number front_speed / sqrt(g' H)", "units": "1"},
    "froude_number_lock_depth": {
        "long_name": "Froude number front_speed / sqrt(g' D)",
        "units": "1",
    },
    "particle_x": {"long_name": "particle horizontal position", "units": "m"},
    "particle_z": {"long_name": "particle height", "units": "m"},
    "particle_phase": {
        "long_name": "particle kind",
        "units": "1",
        "flag_values": FLAG_VALUES,
        "flag_meanings": FLAG_MEANINGS,
    },
    "particle_pressure": {"long_name": "particle pressure", "units": "Pa"},
    "particle_speed": {"long_name": "particle speed", "units": "m s-1"},
    "particle_u": {"long_name": "particle velocity, horizontal component", "units": "m s-1"},
    "particle_w": {"long_name": "particle velocity, vertical component", "units": "m s-1"},
    "particle_density": {"long_name": "particle density", "units": "kg m-3"},
    "particle_mass": {
        "long_name": "particle mass per unit width",
        "units": "kg m-1",
        "comment": "NaN for wall particles",
    },
    "particle_smoothing_length": {
        "long_name": "particle smoothing length",
        "units": "m",
        "comment": "NaN for wall particles; W has support 2 h (Wendland C2)",
    },
    # study.nc: the axes and what each point of the study is
    "density_ratio": {"long_name": "density ratio rho1/rho2", "units": "1"},
    "resolution": {"long_name": "particles along the tank (nx)", "units": "1"},
    "depth_ratio": {"long_name": "lock depth ratio D/H", "units": "1"},
    "density_light": {"long_name": "light fluid rest density", "units": "kg m-3"},
    "density_heavy": {"long_name": "heavy fluid rest density", "units": "kg m-3"},
    "lock_depth": {"long_name": "depth D of the heavy fluid in the lock", "units": "m"},
    "status": {
        "long_name": "run status",
        "comment": "completed, failed: <reason>, interrupted, interrupted (not started), "
        "stale: <reason>, or missing (no run file answers the point; where run_id is empty "
        "the combination of coordinates is no point of the study)",
    },
    "run_id": {"long_name": "run file id (runs/<run_id>.nc; empty: not a point of the study)"},
    "package_version": {"long_name": "taichi-sph version that made the run"},
    "git_commit": {"long_name": "commit of taichi-sph's checkout that made the run"},
    "steps": {
        "long_name": "time steps the run took, settling included",
        "units": "1",
        "comment": "NaN where no run file of the point's configuration answers it",
    },
    "wall_time": {
        "long_name": "wall time the run took, resumed parts included",
        "units": "s",
        "comment": "NaN where no run file of the point's configuration answers it",
    },
    "cpu_threads": {
        "long_name": "CPU threads the run's loops used (0: it ran on a GPU)",
        "units": "1",
        "comment": "the last part's, for a resumed run; NaN where no run file of the "
        "point's configuration answers it or the file predates this attribute",
    },
}

PARTICLE_VARIABLES = (
    "particle_x",
    "particle_z",
    "particle_phase",
    "particle_pressure",
    "particle_speed",
    "particle_u",
    "particle_w",
    "particle_density",
    "particle_mass",
    "particle_smoothing_length",
)
"""The per-particle snapshot variables (dimensions snapshot, particle)."""

STUDY_VARIABLES = (
    "density_ratio",
    "resolution",
    "depth_ratio",
    "density_light",
    "density_heavy",
    "lock_depth",
    "status",
    "run_id",
)
"""The variables ``study.nc`` adds to the runs' (dimensions and what each point is)."""

BIG_FIELDS = ("pressure", "dense_fraction") + tuple(
    name for name in PARTICLE_VARIABLES if name != "particle_phase"
)
"""Stored as float32 with zlib."""


@dataclass
class RunRecord:
    """Diagnostics gathered at each output time, and particle snapshots."""

    t_star: list[float]
    x: np.ndarray
    z: np.ndarray
    front_position: list[tuple[float, float]] = field(default_factory=list)
    current_depth: list[tuple[float, float]] = field(default_factory=list)
    interface_height: list[np.ndarray] = field(default_factory=list)
    pressure: list[np.ndarray] = field(default_factory=list)
    dense_fraction: list[np.ndarray] = field(default_factory=list)
    bed_pressure: list[np.ndarray] = field(default_factory=list)
    kinetic_energy: list[float] = field(default_factory=list)
    potential_energy: list[float] = field(default_factory=list)
    compression_energy: list[float] = field(default_factory=list)
    buoyancy_energy: list[float] = field(default_factory=list)
    term_work: list[np.ndarray] = field(default_factory=list)
    interface_rms_departure: list[float] = field(default_factory=list)
    crossed_fraction: list[float] = field(default_factory=list)
    snapshot_t_star: list[float] = field(default_factory=list)
    snapshots: dict[float, dict[str, np.ndarray]] = field(default_factory=dict)

    @property
    def recorded(self) -> int:
        """Output times recorded so far."""
        return len(self.kinetic_energy)


def _padded(values: list, shape: tuple[int, ...], count: int) -> np.ndarray:
    """Stack ``values`` and pad with NaN to ``count`` entries along the first axis."""
    out = np.full((count, *shape), np.nan)
    if values:
        out[: len(values)] = np.asarray(values, dtype=float).reshape(len(values), *shape)
    return out


def git_commit() -> str:
    """Commit of the package's own git checkout, with ``+dirty`` if it has uncommitted
    changes; ``"unknown"`` for an installed package (even one installed into a
    virtual environment inside some other git repository)."""
    package = Path(__file__).resolve().parent

    def git(*argv: str) -> str:
        out = subprocess.run(
            ["git", *argv], cwd=package, capture_output=True, text=True, timeout=5, check=True
        )
        return out.stdout.strip()

    try:
        if Path(git("rev-parse", "--show-toplevel")).resolve() != package.parent:
            return "unknown"
        dirty = git("status", "--porcelain", "--untracked-files=no", "--", ".")
        return git("rev-parse", "HEAD") + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


DERIVED_ATTRIBUTES = (
    "smoothing_length",
    "alpha",
    "reference_pressure",
    "sound_speed",
    "boundary_stiffness",
    "reduced_gravity",
    "time_scale",
)
""":class:`~taichi_sph.parameters.Parameters` written as attributes (SI units)."""
CASE_PROPERTIES = ("density_ratio", "lock_depth", "nz", "particle_spacing")
"""Derived :class:`~taichi_sph.config.CaseConfig` properties written as attributes."""


def config_attributes(config: SimulationConfig, parameters: Parameters) -> dict:
    """Global attributes: the whole configuration as JSON (``run_config_json``), every
    scalar field of every section by name (the names of case and scheme as ``case``
    and ``scheme``; booleans as 0/1; ``threads`` 0 where the run chose them,
    :func:`~taichi_sph.runtime.default_threads`: the count it got is the run's
    ``cpu_threads``), but the wall knobs that the run's
    walls do not read, then :data:`CASE_PROPERTIES` and
    :data:`DERIVED_ATTRIBUTES`. Fields that are ``None`` or lists are in the JSON only.
    """
    attrs: dict = {
        "Conventions": "CF-1.10",
        "title": f"taichi-sph {config.case.name} run",
        "source": f"taichi-sph {__version__} (two-phase WCSPH, Taichi)",
        "history": f"taichi-sph {__version__}: {config.case.name} run; configuration in "
        "run_config_json (no time stamp, so identical runs give identical files)",
        "references": "Shin, Dalziel & Linden (2004), J. Fluid Mech. 521, 1-34; "
        "Benjamin (1968), J. Fluid Mech. 31, 209-248",
        "run_config_json": config.to_json(),
    }
    unread = unread_scheme_fields(config)
    for section in dataclasses.fields(config):
        values = getattr(config, section.name)
        for item in dataclasses.fields(values):
            value = getattr(values, item.name)
            if section.name == "scheme" and item.name in unread:
                continue
            if item.name == "threads" and value is None:
                value = 0
            if value is None or isinstance(value, tuple):
                continue
            attrs[section.name if item.name == "name" else item.name] = (
                int(value) if isinstance(value, bool) else value
            )
    attrs.update({name: getattr(config.case, name) for name in CASE_PROPERTIES})
    attrs.update({name: getattr(parameters, name) for name in DERIVED_ATTRIBUTES})
    attrs.update(package_version=__version__, git_commit=git_commit())
    return attrs


def build_run_dataset(
    config: SimulationConfig,
    record: RunRecord,
    attrs: dict,
    front_speed: np.ndarray,
    time_scale: float,
    reduced_gravity: float,
) -> xr.Dataset:
    """The DATASET.md "One run" dataset from a run's record (missing outputs are NaN)."""
    n_t = len(record.t_star)
    nx, nz = len(record.x), len(record.z)
    t_star = np.asarray(record.t_star)
    data = {
        "front_position": (("current", "t_star"), _padded(record.front_position, (2,), n_t).T),
        "current_depth": (("current", "t_star"), _padded(record.current_depth, (2,), n_t).T),
        "interface_height": (("t_star", "x"), _padded(record.interface_height, (nx,), n_t)),
        "pressure": (("t_star", "z", "x"), _padded(record.pressure, (nz, nx), n_t)),
        "dense_fraction": (("t_star", "z", "x"), _padded(record.dense_fraction, (nz, nx), n_t)),
        "bed_pressure": (("t_star", "x"), _padded(record.bed_pressure, (nx,), n_t)),
        "kinetic_energy": (("t_star",), _padded(record.kinetic_energy, (), n_t)),
        "potential_energy": (("t_star",), _padded(record.potential_energy, (), n_t)),
        "compression_energy": (("t_star",), _padded(record.compression_energy, (), n_t)),
        "buoyancy_energy": (("t_star",), _padded(record.buoyancy_energy, (), n_t)),
        "interface_rms_departure": (("t_star",), _padded(record.interface_rms_departure, (), n_t)),
        "crossed_fraction": (("t_star",), _padded(record.crossed_fraction, (), n_t)),
        "front_speed": (("current",), front_speed),
        "froude_number": (
            ("current",),
            front_speed / np.sqrt(reduced_gravity * config.case.tank_depth),
        ),
        "froude_number_lock_depth": (
            ("current",),
            front_speed / np.sqrt(reduced_gravity * config.case.lock_depth),
        ),
    }
    if config.output.energy_budget:
        data["term_work"] = (
            ("term", "t_star"),
            with_residual(
                _padded(record.term_work, (len(PARTICLE_TERMS),), n_t).T,
                _padded(record.kinetic_energy, (), n_t),
                _padded(record.potential_energy, (), n_t),
                _padded(record.compression_energy, (), n_t),
            ),
        )
    snapshot_times = np.asarray(record.snapshot_t_star, dtype=float)
    if snapshot_times.size:
        n_particles = max((len(s["particle_x"]) for s in record.snapshots.values()), default=0)
        for name in PARTICLE_VARIABLES:
            if name == "particle_phase":
                values = np.full((snapshot_times.size, n_particles), -1, dtype=np.int8)
            else:
                values = np.full((snapshot_times.size, n_particles), np.nan)
            for k, t in enumerate(snapshot_times):
                if t in record.snapshots:
                    values[k] = record.snapshots[t][name]
            data[name] = (("snapshot", "particle"), values)
    coords = {
        "t_star": ("t_star", t_star),
        "time": ("t_star", t_star * time_scale),
        "current": ("current", np.array(["dense", "light"])),
        "z": ("z", np.asarray(record.z)),
        "x": ("x", np.asarray(record.x)),
    }
    if snapshot_times.size:
        coords["snapshot"] = ("snapshot", snapshot_times)
    if config.output.energy_budget:
        coords["term"] = ("term", np.array(TERMS))
    ds = xr.Dataset(data, coords=coords, attrs=attrs)
    for name in list(ds.variables):
        ds[name].attrs.update(VARIABLES.get(name, {}))
    return ds


def encoding_for(ds: xr.Dataset) -> dict:
    """netCDF encoding: float32 + zlib for the big fields, int8 phases, a Fletcher-32
    checksum on every numeric variable (so that a damaged file fails when it is read),
    strings as CF character arrays and no fill value on coordinates."""
    encoding: dict = {}
    for name, variable in ds.variables.items():
        if variable.dtype.kind in "fiub":
            encoding[name] = {"fletcher32": True}
        elif variable.dtype.kind in "OUS":
            encoding[name] = {"dtype": "S1"}
        if name in ds.coords:
            encoding.setdefault(name, {})["_FillValue"] = None
    for name in ds.data_vars:
        if name in BIG_FIELDS:
            encoding[name].update(dtype="float32", zlib=True, complevel=4)
        if name == "particle_phase":
            encoding[name].update(dtype="int8", zlib=True, _FillValue=-1)
    return encoding


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _atomic(path: Path, write, what: str = "") -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``path`` (mode from the umask),
    flush it to disk and rename it into place (flushing the folder too). A failed
    write (a full disk, a quota, a file-size limit) raises ``OSError`` naming ``path``
    (after ``what``, e.g. ``"checkpoint "``) and leaves whatever was at ``path`` before."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
    try:
        write(tmp)
        _fsync(tmp)
        os.replace(tmp, path)
        _fsync(path.parent)
    except RuntimeError as error:  # netCDF/HDF5 report a failed write so
        tmp.unlink(missing_ok=True)
        free = shutil.disk_usage(path.parent).free
        raise OSError(
            errno.EIO,
            f"cannot write {what}{path}: {error} ({free / 1e6:.0f} MB free on its disk; or a "
            "quota or a file-size limit)",
        ) from error
    except OSError as error:
        tmp.unlink(missing_ok=True)
        raise OSError(
            error.errno, f"cannot write {what}{path}: {error.strerror or error}"
        ) from error
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def write_dataset(ds: xr.Dataset, path: str | os.PathLike) -> Path:
    """Write ``ds`` as netCDF-4 to a temporary file beside ``path``, then rename it
    into place, so a crash never leaves a half-written file."""
    return _atomic(
        Path(path), lambda tmp: ds.to_netcdf(tmp, engine="netcdf4", encoding=encoding_for(ds))
    )


def write_bytes_atomic(data: bytes, path: str | os.PathLike, what: str = "") -> Path:
    """Write a file's bytes atomically (temporary file, then rename; ``what`` names the
    file in an error, e.g. ``"checkpoint "``)."""
    return _atomic(Path(path), lambda tmp: Path(tmp).write_bytes(data), what)


TIME_TOLERANCE = 1e-6
"""Largest difference (in t*) between a requested time and the stored time it is read
at: output and snapshot times are stored to 10 decimals."""


class TimeNotStored(ConfigError):
    """A requested time is none of the stored times."""


def stored_time(available: np.ndarray, wanted: float, what: str) -> float:
    """The stored time (t*) within :data:`TIME_TOLERANCE` of ``wanted``; otherwise
    :class:`TimeNotStored` naming the times there are (``what``: e.g. "snapshot")."""
    times = np.asarray(available, dtype=float)
    if times.size:
        nearest = float(times[np.argmin(np.abs(times - wanted))])
        if abs(nearest - wanted) <= TIME_TOLERANCE:
            return nearest
    shown = [f"{t:g}" for t in times]
    if len(shown) > 12:
        shown = shown[:6] + ["..."] + shown[-3:]
    raise TimeNotStored(
        f"no {what} at t* = {wanted:g}; stored at t* = {', '.join(shown) or 'none'}"
    )


def reached_snapshots(ds: xr.Dataset) -> list[float]:
    """The t* of the particle snapshots a run file holds: those its run reached (one
    that failed or was interrupted keeps its later snapshots as NaN)."""
    if "snapshot" not in ds.dims or "particle_x" not in ds:
        return []
    reached = np.isfinite(ds.particle_x).any([d for d in ds.particle_x.dims if d != "snapshot"])
    return [float(t) for t, ok in zip(ds.snapshot.values, reached.values, strict=True) if ok]


def snapshot_time(ds: xr.Dataset, wanted: float) -> float:
    """The reached snapshot (t*) within :data:`TIME_TOLERANCE` of ``wanted``; otherwise
    :class:`TimeNotStored` naming those there are (and how the run ended, if it did not
    complete)."""
    try:
        return stored_time(reached_snapshots(ds), wanted, "snapshot")
    except TimeNotStored as error:
        status = str(ds.attrs.get("status", "completed"))
        if status == "completed":
            raise
        raise TimeNotStored(f"{error}; the run ended {status.split(';')[0]}") from None


def read_config(ds: xr.Dataset) -> SimulationConfig:
    """The configuration stored in a result file."""
    return SimulationConfig.from_dict(json.loads(ds.attrs["run_config_json"]))
