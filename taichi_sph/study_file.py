"""Study files: a base configuration swept over axes into a grid of runs (the file
format is described in :mod:`taichi_sph.study`)."""

from __future__ import annotations

import hashlib
import itertools
import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from .cases import case_of
from .config import ConfigError, SimulationConfig
from .errors import suggestion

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
    text: str = ""
    """The study file as it was read (what ``study.nc`` records, whatever happens to the
    file later)."""

    @property
    def sha256(self) -> str:
        """SHA-256 of :attr:`text`, hex."""
        return hashlib.sha256(self.text.encode()).hexdigest()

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
        name = str(name_or_path)
        raise ConfigError(
            f"unknown study {name!r}{suggestion(name, known)}; 'taichi-sph study list' shows "
            f"the {len(known)} predefined ones"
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


def apply_values(base: dict, values: dict[str, Any], where: str) -> dict:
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


def make_run_id(config: SimulationConfig, values: dict[str, Any]) -> str:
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
        text = path.read_bytes().decode("utf-8")
        data = tomllib.loads(text)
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
    points: list[StudyPoint] = []
    seen: dict[str, StudyPoint] = {}
    for values in combos:
        _refuse_list_values(values, path)
        point_data = apply_values(base, values, str(path))  # its errors name the path
        try:
            config = SimulationConfig.from_dict(point_data)
            case_of(config.case).check_densities()
        except ConfigError as error:
            raise ConfigError(f"{path}: {error}") from error
        point = StudyPoint(run_id=make_run_id(config, values), values=values, config=config)
        earlier = seen.get(point.run_id)
        if earlier is None:
            seen[point.run_id] = point
            points.append(point)
        elif earlier.config != config:
            raise ConfigError(
                f"{path}: the points {_format_values(earlier.values)} and "
                f"{_format_values(values)} differ but both make run {point.run_id} (its id "
                "and study.nc keep the density ratio to 3 decimals and D/H to 2)"
            )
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
        text=text,
    )


def _refuse_list_values(values: dict[str, Any], path: Path) -> None:
    """A swept field takes one value per point (``density``: one pair)."""
    for axis, value in values.items():
        if axis != "density" and isinstance(value, (list, dict)):
            raise ConfigError(
                f"{path}: axis {axis!r} takes one number, string or boolean per point, "
                f"got {value!r}"
            )


def _format_values(values: dict[str, Any]) -> str:
    return "{" + ", ".join(f"{axis} = {value!r}" for axis, value in values.items()) + "}"
