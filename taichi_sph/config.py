"""Typed, frozen configuration: the single source of every parameter.

Every default below is the paper's (``shared/SCHEME.md``) unless marked
*(choice)*, in which case SCHEME.md leaves it open and the value is ours.
All quantities are SI: metres, seconds, kilograms per cubic metre (2D masses
are per metre of width). The scheme's section lives in :mod:`taichi_sph.scheme_config`
and is re-exported here.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field, fields
from typing import Any, get_args, get_origin, get_type_hints

from .cases import CASE_CLASSES
from .errors import ArchUnavailable as ArchUnavailable
from .errors import ConfigError as ConfigError
from .errors import require as _require
from .errors import suggestion
from .scheme_config import SCHEME_CHOICES as SCHEME_CHOICES
from .scheme_config import SCHEME_PRESETS as SCHEME_PRESETS
from .scheme_config import WALL_MODELS as WALL_MODELS
from .scheme_config import SchemeConfig as SchemeConfig
from .scheme_config import scheme_preset as scheme_preset

CASES = tuple(CASE_CLASSES)
"""Case names: one per class of :mod:`taichi_sph.cases`."""
ARCHES = ("cpu", "cuda", "vulkan")
PRECISIONS = ("f32", "f64")
NEIGHBOUR_LAYOUTS = ("auto", "rows", "columns")
MIN_NX = 20
"""Smallest accepted resolution: 20 x 2 particles, enough for a neighbour sum
(a kernel support of 3 particle spacings) but far too coarse for physics."""


@dataclass(frozen=True)
class CaseConfig:
    """The physical case: tank, fluids and initial layout.

    Attributes
    ----------
    name:
        ``"lock-exchange"`` (heavy fluid left of a gate at ``x = L/2``, light
        fluid right), ``"static"`` (heavy bottom half, light top half, at rest:
        the paper's Fig. 11) or ``"tank"`` (one fluid, ``density_heavy``, at rest).
    density_light, density_heavy:
        Rest densities of the two phases, kg m-3 (``rho1``, ``rho2``).
    nx:
        Particles along the tank; ``nz = nx * tank_depth / tank_length``.
    depth_ratio:
        ``D/H``, depth of the heavy fluid in the lock over the tank depth.
    lid:
        Rigid lid of boundary particles on top (the paper's) or a free surface.
    tank_length, tank_depth:
        ``L`` and ``H``, m.
    gravity:
        ``g``, m s-2.
    kinematic_viscosity:
        ``nu`` of both fluids (water), m2 s-1; sets ``alpha`` when not given.
    """

    name: str = "lock-exchange"
    density_light: float = 910.0
    density_heavy: float = 1000.0
    nx: int = 300
    depth_ratio: float = 1.0
    lid: bool = True
    tank_length: float = 2.0
    tank_depth: float = 0.2
    gravity: float = 9.81
    kinematic_viscosity: float = 1.0e-6

    def __post_init__(self) -> None:
        _require(self.name in CASES, f"case must be one of {', '.join(CASES)}, got {self.name!r}")
        _require(
            self.density_light > 0 and self.density_heavy > 0,
            "densities must be positive (kg m-3), got "
            f"light={self.density_light}, heavy={self.density_heavy}",
        )
        _require(
            self.density_light <= self.density_heavy,
            f"density_light ({self.density_light}) must not exceed density_heavy "
            f"({self.density_heavy})",
        )
        _require(self.nx >= MIN_NX, f"nx must be at least {MIN_NX}, got {self.nx}")
        _require(self.tank_length > 0 and self.tank_depth > 0, "tank size must be positive (m)")
        ratio = self.nx * self.tank_depth / self.tank_length
        _require(
            abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 2,
            f"nx * tank_depth / tank_length must be a whole number >= 2 (nz), got {ratio:g}",
        )
        _require(
            self.nx % 2 == 0, f"nx must be even so the gate sits between columns, got {self.nx}"
        )
        _require(
            0 < self.depth_ratio <= 1,
            f"depth_ratio D/H must lie in (0, 1], got {self.depth_ratio}",
        )
        _require(self.gravity > 0, f"gravity must be positive (m s-2), got {self.gravity}")
        _require(self.kinematic_viscosity >= 0, "kinematic_viscosity must be >= 0 (m2 s-1)")

    @property
    def nz(self) -> int:
        """Particles across the depth."""
        return round(self.nx * self.tank_depth / self.tank_length)

    @property
    def particle_spacing(self) -> float:
        """Initial lattice spacing ``dp = L/nx = H/nz``, m."""
        return self.tank_length / self.nx

    @property
    def lock_rows(self) -> int:
        """Rows of heavy fluid in the lock: ``D/H * nz`` rounded to whole rows."""
        return max(1, round(self.depth_ratio * self.nz))

    @property
    def lock_depth(self) -> float:
        """``D`` actually laid out (whole particle rows), m."""
        return self.lock_rows * self.particle_spacing

    @property
    def density_ratio(self) -> float:
        """``s = rho1 / rho2``."""
        return self.density_light / self.density_heavy

    @property
    def reduced_gravity(self) -> float:
        """``g' = g (rho2 - rho1) / rho2`` (heavy density below; SCHEME.md 3), m s-2."""
        return self.gravity * (self.density_heavy - self.density_light) / self.density_heavy

    @property
    def time_scale(self) -> float:
        """``sqrt(H / g')``: one unit of ``t*``, s."""
        g_reduced = self.reduced_gravity
        if g_reduced <= 0:
            raise ConfigError("t* is undefined for equal densities (g' = 0)")
        return math.sqrt(self.tank_depth / g_reduced)

    @property
    def max_speed(self) -> float:
        """``v_max = sqrt(2 g H)``, the largest expected speed, m s-1."""
        return math.sqrt(2.0 * self.gravity * self.tank_depth)


@dataclass(frozen=True)
class RuntimeConfig:
    """Where and how the kernels run.

    Attributes
    ----------
    arch:
        ``"cpu"`` (default), ``"cuda"`` or ``"vulkan"``.
    precision:
        ``"f32"`` (default) or ``"f64"`` for every real field.
    threads:
        CPU threads; ``None``: one per ``runtime.PARTICLES_PER_THREAD`` (2,000) fluid
        particles, at most every core (small runs are faster on fewer threads).
    offline_cache:
        Keep compiled kernels on disk across processes.
    neighbour_layout:
        How the neighbour lists lie in memory (the same lists; results the same to
        round-off, as fast math may regroup a sum over them otherwise):
        ``"rows"`` (a particle's list contiguous, for a CPU thread that walks it),
        ``"columns"`` (the k-th entries of consecutive particles contiguous, so that a
        GPU warp's reads coalesce) or ``"auto"`` (default: rows on the CPU, columns on a
        GPU; ``runtime.neighbour_layout``).
    pin_threads:
        Hold each of Taichi's CPU worker threads to a core of its own (Linux; default
        true), when there are as many threads as cores or more. Unpinned, Linux often
        woke two workers on one core and left the other idle, and a parallel loop ran
        on one thread (``thread_pinning``). Where several multi-thread runs share the
        cores at once, pinned pools wait on each other: leave them free there
        (``runtime.PIN_THREADS_ENV``). Results are the same either way.
    """

    arch: str = "cpu"
    precision: str = "f32"
    threads: int | None = None
    offline_cache: bool = True
    neighbour_layout: str = "auto"
    pin_threads: bool = True

    def __post_init__(self) -> None:
        _require(self.arch in ARCHES, f"arch must be one of {', '.join(ARCHES)}, got {self.arch!r}")
        _require(
            self.precision in PRECISIONS,
            f"precision must be one of {', '.join(PRECISIONS)}, got {self.precision!r}",
        )
        _require(
            self.threads is None or self.threads >= 1, f"threads must be >= 1, got {self.threads}"
        )
        _require(
            self.neighbour_layout in NEIGHBOUR_LAYOUTS,
            f"neighbour_layout must be one of {', '.join(NEIGHBOUR_LAYOUTS)}, "
            f"got {self.neighbour_layout!r}",
        )


MAX_OUTPUT_TIMES = 100_000
"""Most output times a run may have, snapshot times included."""


@dataclass(frozen=True)
class OutputConfig:
    """What a run records.

    Attributes
    ----------
    t_star_end:
        Last output time, in ``t* = t sqrt(g'/H)``.
    output_interval:
        Spacing of the output times, in ``t*``.
    snapshot_t_star:
        ``t*`` at which whole particle states are stored (each must be an
        output time; values past ``t_star_end`` are dropped).
    profile_bin:
        Cell size of the fixed profile grid, m (0.01).
    snapshot_every:
        Also store a particle state every this many ``t*`` from 0 (for movies and
        animations); ``None``: only at ``snapshot_t_star``.
    energy_budget:
        Record ``term_work``, the energy budget per term of the scheme
        (:mod:`~taichi_sph.energy_budget`; True). It costs about a sixth of a step
        (measured at 500 x 50); without it the file has no ``term_work``.

    At most :data:`MAX_OUTPUT_TIMES` output times are allowed.
    """

    t_star_end: float = 8.0
    output_interval: float = 0.05
    snapshot_t_star: tuple[float, ...] = (0.0, 2.55, 4.95, 5.7)
    profile_bin: float = 0.01
    snapshot_every: float | None = None
    energy_budget: bool = True

    def __post_init__(self) -> None:
        _require(self.t_star_end > 0, f"t_star_end must be positive, got {self.t_star_end}")
        _require(
            0 < self.output_interval <= self.t_star_end,
            f"output_interval must lie in (0, t_star_end], got {self.output_interval}",
        )
        _require(all(t >= 0 for t in self.snapshot_t_star), "snapshot times must be >= 0 (t*)")
        _require(self.profile_bin > 0, "profile_bin must be positive (m)")
        _require(
            self.snapshot_every is None
            or self.t_star_end / MAX_OUTPUT_TIMES < self.snapshot_every <= self.t_star_end,
            f"snapshot_every must lie in (t_star_end / {MAX_OUTPUT_TIMES}, t_star_end], "
            f"got {self.snapshot_every}",
        )
        _require(
            self.t_star_end / self.output_interval < MAX_OUTPUT_TIMES,
            f"t_star_end / output_interval must be below {MAX_OUTPUT_TIMES} (output times), "
            f"got {self.t_star_end / self.output_interval:g}",
        )
        _require(
            len(self.snapshot_t_star) <= MAX_OUTPUT_TIMES
            and len(self.output_times()) <= MAX_OUTPUT_TIMES,
            f"at most {MAX_OUTPUT_TIMES} output times, snapshot times included, got "
            f"{len(self.snapshot_t_star)} snapshot times besides the "
            f"{self.t_star_end / self.output_interval:g} output intervals",
        )

    def output_times(self) -> list[float]:
        """Output times in t*, from 0 to ``t_star_end`` inclusive, plus snapshot times."""
        count = math.floor(self.t_star_end / self.output_interval + 1e-9)
        times = {round(k * self.output_interval, 10) for k in range(count + 1)}
        times.add(round(self.t_star_end, 10))
        times.update(self.snapshot_times())
        return sorted(times)

    def snapshot_times(self) -> list[float]:
        """Snapshot times within the run, in t*: ``snapshot_t_star`` and the multiples of
        ``snapshot_every``."""
        times = {round(t, 10) for t in self.snapshot_t_star if t <= self.t_star_end}
        if self.snapshot_every is not None:
            count = math.floor(self.t_star_end / self.snapshot_every + 1e-9)
            times.update(round(k * self.snapshot_every, 10) for k in range(count + 1))
        return sorted(times)


@dataclass(frozen=True)
class CheckpointConfig:
    """How often a run writes checkpoints. Not part of :class:`SimulationConfig`:
    checkpoints never change results, so a run may resume with other settings.

    Attributes
    ----------
    every_steps:
        Steps between periodic checkpoints, at step counts that are multiples of
        it (1000: well under 1 % of the run time to write); 0: none (a stop
        signal still writes one).
    every_seconds:
        Wall seconds between periodic checkpoints, whichever comes first (600);
        ``None``: no time trigger.
    keep:
        Periodic checkpoints kept, the newest (2: one survives if the last is
        damaged).
    """

    every_steps: int = 1000
    every_seconds: float | None = 600.0
    keep: int = 2

    def __post_init__(self) -> None:
        _require(
            self.every_steps >= 0, f"checkpoint interval must be >= 0 steps, got {self.every_steps}"
        )
        _require(
            self.every_seconds is None or 0 < self.every_seconds < math.inf,
            f"checkpoint wall-time interval must be positive and finite (s), "
            f"got {self.every_seconds}",
        )
        _require(self.keep >= 1, f"checkpoints kept must be >= 1, got {self.keep}")


@dataclass(frozen=True)
class SimulationConfig:
    """Everything a run needs; written into every result file."""

    case: CaseConfig = field(default_factory=CaseConfig)
    scheme: SchemeConfig = field(default_factory=SchemeConfig)
    runtime: RuntimeConfig = field(default_factory=RuntimeConfig)
    output: OutputConfig = field(default_factory=OutputConfig)

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict (JSON-ready)."""
        return dataclasses.asdict(self)

    def to_json(self) -> str:
        """The configuration as a JSON string, keys sorted."""
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SimulationConfig:
        """Build from a nested dict, rejecting unknown keys and wrong types."""
        sections = {f.name: f for f in fields(cls)}
        unknown = set(data) - set(sections)
        _require(not unknown, f"unknown configuration section(s): {', '.join(sorted(unknown))}")
        hints = get_type_hints(cls)
        return cls(**{name: _section_from_dict(hints[name], data[name], name) for name in data})

    def replace(self, **sections: Any) -> SimulationConfig:
        """Copy with some fields of some sections changed, e.g. ``case={"nx": 200}``; a
        scheme ``name`` starts the scheme from that preset (``scheme={"name":
        "improved"}`` is the improved preset, with any other fields given on top)."""
        changed = {}
        for name, updates in sections.items():
            current = getattr(self, name)
            if name == "scheme" and "name" in updates:
                changed[name] = scheme_preset(**updates)
            else:
                changed[name] = dataclasses.replace(current, **updates)
        return dataclasses.replace(self, **changed)


def _section_from_dict(section_type: type, data: Any, section: str) -> Any:
    _require(isinstance(data, dict), f"configuration section {section!r} must be a table")
    known = {f.name for f in fields(section_type)}
    unknown = set(data) - known
    _require(
        not unknown,
        f"unknown key(s) in {section!r}: "
        + ", ".join(f"{key}{suggestion(key, known)}" for key in sorted(unknown)),
    )
    hints = get_type_hints(section_type)
    values = {key: _coerce(value, hints[key], f"{section}.{key}") for key, value in data.items()}
    if section_type is SchemeConfig:
        return scheme_preset(values.pop("name", "paper"), **values)
    return section_type(**values)


def _coerce(value: Any, hint: Any, key: str) -> Any:
    """Check ``value`` against a simple type hint; ints are accepted for floats."""
    options = (hint,) if get_origin(hint) is tuple else (get_args(hint) or (hint,))
    if value is None:
        _require(type(None) in options, f"{key} must not be empty")
        return None
    for option in options:
        if option is bool and isinstance(value, bool):
            return value
        if option is int and isinstance(value, int) and not isinstance(value, bool):
            return value
        if option is float and isinstance(value, (int, float)) and not isinstance(value, bool):
            _require(
                isinstance(value, float) or abs(value) < 2**1023,
                f"{key} is too large, got {value!r}",
            )
            _require(math.isfinite(value), f"{key} must be a finite number, got {value!r}")
            return float(value)
        if option is str and isinstance(value, str):
            return value
        if get_origin(option) is tuple and isinstance(value, (list, tuple)):
            return tuple(_coerce(v, float, key) for v in value)
    expected = " or ".join(getattr(o, "__name__", str(o)) for o in options)
    raise ConfigError(f"{key} must be {expected}, got {value!r}")
