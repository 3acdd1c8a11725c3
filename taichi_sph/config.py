"""Typed, frozen configuration: the single source of every parameter.

Every default below is the paper's (``shared/SCHEME.md``) unless marked
*(choice)*, in which case SCHEME.md leaves it open and the value is ours.
All quantities are SI: metres, seconds, kilograms per cubic metre (2D masses
are per metre of width).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field, fields
from typing import Any, get_args, get_origin, get_type_hints

from .cases import CASE_CLASSES
from .errors import ArchUnavailable, ConfigError

__all__ = ["ArchUnavailable", "ConfigError"]

CASES = tuple(CASE_CLASSES)
"""Case names: one per class of :mod:`taichi_sph.cases`."""
ARCHES = ("cpu", "cuda", "vulkan")
PRECISIONS = ("f32", "f64")
WALL_MODELS = ("repulsive", "dummy")
"""Wall model names: each is a module of :mod:`taichi_sph.walls` (without Taichi here)."""
MIN_NX = 20
"""Smallest accepted resolution: 20 x 2 particles, enough for a neighbour sum
(a kernel support of 3 particle spacings) but far too coarse for physics."""


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise ConfigError(message)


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
class SchemeConfig:
    """The numerical scheme (SCHEME.md section 2). Preset ``paper`` is the default.

    Attributes
    ----------
    name:
        Preset name recorded in results (``scheme`` attribute). A configuration
        read from a dict or file starts from that preset's values
        (:data:`SCHEME_PRESETS`); build one in Python with :func:`scheme_preset`.
    smoothing_length_factor:
        ``eta`` in ``h = eta sqrt(m / rho)``, i.e. ``h = eta dp`` at rest density
        (1.5, Monaghan & Kajtar 2009). ``h`` then evolves with the density
        (SCHEME.md "Time integration") and is reset to ``eta sqrt(m/rho)`` after
        each Shepard step, so the two never drift apart *(choice)*.
    pair_smoothing_length:
        ``"mean"``: ``h_ij = (h_i + h_j)/2`` *(choice)*; ``"max"``: ``max(h_i, h_j)``.
    sound_speed_factor:
        ``c0 = factor * v_max`` for the dense phase *(choice: 10, Mach 0.1)*.
    eos_exponent:
        Tait ``gamma`` (7).
    alpha:
        Artificial-viscosity coefficient; ``None`` derives it from
        ``nu = alpha h c0 / 8`` with the case's kinematic viscosity.
    signal_velocity_relative:
        Include ``- v_ij . r_ij / |r_ij|`` in ``v_sig`` (the paper drops it).
    tensile_correction, tensile_coefficient, tensile_exponent:
        Monaghan (2000) correction where pressure is negative (on, 0.01, n = 4)
        *(choice: on)*.
    boundary_beta:
        Fluid spacing over boundary-particle spacing *(choice: 3)*.
    boundary_stiffness_factor:
        ``K = factor * g * H`` (2: ``K = v_max^2``).
    boundary_kernel_normalisation:
        ``"unit-integral"``: the 1D Wendland quintic integrates to one
        (``w0 = 3/64``, ``Wb(0) = 1.5``, the paper's); ``"unnormalised"``: ``w0 = 1``
        (``Wb(0) = 32``).
    boundary_force_form:
        ``"inverse-distance"``: ``r/|r|^2`` (Monaghan & Kajtar 2009);
        ``"gap-corrected"``: ``r/(|r| (|r| - db))`` with ``db = dp/beta``.
    boundary_viscosity:
        Add ``- m_b Pi_ib grad W_ib`` on walls (off: frictionless bed) *(choice)*.
    wall_model:
        ``"repulsive"``: the paper's lines of Monaghan-Kajtar boundary particles;
        ``"dummy"``: fixed layers of dummy wall particles on the fluid lattice,
        covering the kernel support, whose pressure is extrapolated from the
        fluid with the hydrostatic correction (Adami, Hu & Adams 2012; module
        :mod:`taichi_sph.wall_boundary`). Dummy walls join the continuity and
        pressure sums (free slip: no viscosity or XSPH with them), so a particle
        beside a wall sees a whole kernel. The gate stays a repulsive line.
    wall_gap:
        Distance from each repulsive outer wall line to the nearest particle row
        at start, in units of ``dp`` *(choice, calibrated: 1.75)*. With dummy
        walls the wall plane is half a spacing outside the outermost rows (the
        paper's lattice) and ``wall_gap`` is unused. The paper's lattice
        starts 0.5 dp from the walls; with this wall force that squeezes a
        closed tank until its pressure is about 5 rho g H everywhere, lets
        particles leak through the bed at 100 x 10, and slows the current to
        Fr = 0.07; at 1.75 dp the settled tank is hydrostatic (bed pressure
        1.0 rho g H). Measurements: ``docs/wall-calibration.md``.
    density_diffusion:
        ``delta`` of the delta-SPH density diffusion term
        ``delta h c0 sum_j psi_ij . grad W_ij V_j`` (Molteni & Colagrossi 2009,
        with the hydrostatic part of the density difference removed, Fourtakas
        et al. 2019), restricted to same-phase pairs so the density jump across
        the interface is not diffused; 0 (the paper's) turns it off, 0.1 is usual.
    background_pressure:
        ``p_b`` added to every pressure in the momentum equation, in units of
        ``rho_heavy g H`` (0: the paper's). It leaves the pressure gradient
        unchanged but keeps the pressure positive under a lid, where the Tait
        pressure fluctuates about zero: a negative dummy-wall pressure would pull
        particles into the wall. Reported pressures exclude it.
    hydrostatic_split:
        The momentum equation takes ``p - rho1 g (H - z)``, the pressure less the
        light fluid's hydrostatic pressure, and gravity becomes
        ``-g (1 - rho1/rho_i)``: the same force in the continuum, but the pair sums
        see a pressure of order the buoyancy scale instead of ``rho g H`` (off:
        the paper's).
    pressure_gradient:
        Pair form of the pressure force: ``"monaghan"``, ``p_i/rho_i^2 +
        p_j/rho_j^2`` (the paper's), or ``"multiphase"``, ``(p_i + p_j)/(rho_i
        rho_j)`` (Colagrossi & Landrini 2003). Across the interface the first
        turns a uniform pressure into a spurious force on the rows beside it,
        proportional to ``(1 - s) p`` (measured 0.08 g at ``p = rho g H``,
        s = 0.91, on a lattice: as large as g'); the second exerts none.
    particle_shifting:
        ``A`` of the Fickian particle shift ``dr = -A h |v| dt grad C`` applied
        each step (Lind et al. 2012; at most 0.1 dp a step), which keeps the
        particles of a sheared flow evenly spread; 0 (the paper's) turns it off,
        2 is Lind's value. Meant for a lid: at a free surface it would push
        particles outwards.
    xsph_eps:
        XSPH coefficient ``eps`` (0.5).
    shepard_interval:
        Steps between Shepard density re-initialisations (40); 0 disables.
    courant_factor:
        ``dt = courant_factor * min_i h_i / (2 c_i)`` (1: the paper's rule).
    force_time_step_factor:
        If set, also ``dt <= factor * min_i sqrt(h_i / |F_i|)``; ``None``: off.
    settle_steps:
        Damped steps with the gate in place before ``t = 0`` (10,000).
    settle_damping:
        Fraction of velocity removed per settling step at its start; it
        decays to zero by the end of settling (cosine ramp) *(choice)*.
    hydrostatic_initial_density:
        Start from the hydrostatic density (the paper's), else rest density.
    max_density_deviation:
        A run fails when any ``|rho/rho0 - 1|`` exceeds this (blow-up guard).
    """

    name: str = "paper"
    smoothing_length_factor: float = 1.5
    pair_smoothing_length: str = "mean"
    sound_speed_factor: float = 10.0
    eos_exponent: float = 7.0
    alpha: float | None = None
    signal_velocity_relative: bool = False
    tensile_correction: bool = True
    tensile_coefficient: float = 0.01
    tensile_exponent: int = 4
    boundary_beta: int = 3
    boundary_stiffness_factor: float = 2.0
    boundary_kernel_normalisation: str = "unit-integral"
    boundary_force_form: str = "inverse-distance"
    boundary_viscosity: bool = False
    wall_model: str = "repulsive"
    wall_gap: float = 1.75
    density_diffusion: float = 0.0
    background_pressure: float = 0.0
    hydrostatic_split: bool = False
    pressure_gradient: str = "monaghan"
    particle_shifting: float = 0.0
    xsph_eps: float = 0.5
    shepard_interval: int = 40
    courant_factor: float = 1.0
    force_time_step_factor: float | None = None
    settle_steps: int = 10000
    settle_damping: float = 0.05
    hydrostatic_initial_density: bool = True
    max_density_deviation: float = 0.1

    def __post_init__(self) -> None:
        _require(
            self.name in SCHEME_PRESETS,
            f"unknown scheme {self.name!r}; known schemes: {', '.join(SCHEME_PRESETS)}",
        )
        _require(self.smoothing_length_factor > 0, "smoothing_length_factor must be positive")
        _require(
            self.pair_smoothing_length in ("mean", "max"),
            f"pair_smoothing_length must be 'mean' or 'max', got {self.pair_smoothing_length!r}",
        )
        _require(self.sound_speed_factor > 0, "sound_speed_factor must be positive")
        _require(self.eos_exponent >= 1, "eos_exponent must be >= 1")
        _require(self.alpha is None or self.alpha >= 0, "alpha must be >= 0 or None")
        _require(self.tensile_coefficient >= 0, "tensile_coefficient must be >= 0")
        _require(self.tensile_exponent >= 1, "tensile_exponent must be >= 1")
        _require(self.boundary_beta >= 1, "boundary_beta must be an integer >= 1")
        _require(self.boundary_stiffness_factor > 0, "boundary_stiffness_factor must be positive")
        _require(
            self.boundary_kernel_normalisation in ("unit-integral", "unnormalised"),
            "boundary_kernel_normalisation must be 'unit-integral' or 'unnormalised', got "
            f"{self.boundary_kernel_normalisation!r}",
        )
        _require(
            self.boundary_force_form in ("inverse-distance", "gap-corrected"),
            "boundary_force_form must be 'inverse-distance' or 'gap-corrected', got "
            f"{self.boundary_force_form!r}",
        )
        _require(
            self.wall_model in WALL_MODELS,
            f"wall_model must be one of {', '.join(WALL_MODELS)}, got {self.wall_model!r}",
        )
        _require(
            0 <= self.density_diffusion <= 1,
            f"density_diffusion must lie in [0, 1], got {self.density_diffusion}",
        )
        _require(
            self.background_pressure >= 0,
            f"background_pressure must be >= 0 (rho g H), got {self.background_pressure}",
        )
        _require(
            self.pressure_gradient in ("monaghan", "multiphase"),
            f"pressure_gradient must be 'monaghan' or 'multiphase', got {self.pressure_gradient!r}",
        )
        _require(
            self.particle_shifting >= 0,
            f"particle_shifting must be >= 0, got {self.particle_shifting}",
        )
        _require(0 < self.wall_gap <= 3, f"wall_gap must lie in (0, 3] dp, got {self.wall_gap}")
        _require(0 <= self.xsph_eps <= 1, f"xsph_eps must lie in [0, 1], got {self.xsph_eps}")
        _require(self.shepard_interval >= 0, "shepard_interval must be >= 0")
        _require(
            0 < self.courant_factor <= 1,
            f"courant_factor must be in (0, 1], got {self.courant_factor}",
        )
        _require(
            self.force_time_step_factor is None or self.force_time_step_factor > 0,
            "force_time_step_factor must be positive or None",
        )
        _require(self.settle_steps >= 0, "settle_steps must be >= 0")
        _require(0 <= self.settle_damping < 1, "settle_damping must lie in [0, 1)")
        _require(self.max_density_deviation > 0, "max_density_deviation must be positive")


SCHEME_PRESETS: dict[str, dict[str, Any]] = {
    "paper": {},
    "improved": {
        "wall_model": "dummy",
        "background_pressure": 0.2,
        "hydrostatic_split": True,
        "pressure_gradient": "multiphase",
        "particle_shifting": 2.0,
        "settle_steps": 0,
    },
}
"""Named schemes: the fields in which each differs from :class:`SchemeConfig`'s
defaults (the paper's). ``improved`` is chosen by measurement (``docs/validation.md``):
dummy walls remove the wall layers' half kernel, the multiphase pressure form
removes the spurious interface force, the hydrostatic split keeps the pair
sums' pressure (and so their disorder error) of the buoyancy scale at every
depth, a small background pressure keeps the pressure under the lid positive,
particle shifting keeps the sheared layers evenly spread, and a hydrostatic
lattice against dummy walls needs no settling."""


def scheme_preset(name: str, **overrides: Any) -> SchemeConfig:
    """The preset ``name`` (see :data:`SCHEME_PRESETS`), with some fields overridden."""
    _require(
        name in SCHEME_PRESETS,
        f"unknown scheme {name!r}; known schemes: {', '.join(SCHEME_PRESETS)}",
    )
    return SchemeConfig(**{**SCHEME_PRESETS[name], "name": name, **overrides})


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
        CPU threads; ``None`` uses every core.
    offline_cache:
        Keep compiled kernels on disk across processes.
    """

    arch: str = "cpu"
    precision: str = "f32"
    threads: int | None = None
    offline_cache: bool = True

    def __post_init__(self) -> None:
        _require(self.arch in ARCHES, f"arch must be one of {', '.join(ARCHES)}, got {self.arch!r}")
        _require(
            self.precision in PRECISIONS,
            f"precision must be one of {', '.join(PRECISIONS)}, got {self.precision!r}",
        )
        _require(
            self.threads is None or self.threads >= 1, f"threads must be >= 1, got {self.threads}"
        )


MAX_OUTPUT_TIMES = 100_000
"""Most output times a run may have (``t_star_end / output_interval``)."""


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

    At most :data:`MAX_OUTPUT_TIMES` output times are allowed.
    """

    t_star_end: float = 8.0
    output_interval: float = 0.05
    snapshot_t_star: tuple[float, ...] = (0.0, 2.55, 4.95, 5.7)
    profile_bin: float = 0.01

    def __post_init__(self) -> None:
        _require(self.t_star_end > 0, f"t_star_end must be positive, got {self.t_star_end}")
        _require(
            0 < self.output_interval <= self.t_star_end,
            f"output_interval must lie in (0, t_star_end], got {self.output_interval}",
        )
        _require(all(t >= 0 for t in self.snapshot_t_star), "snapshot times must be >= 0 (t*)")
        _require(self.profile_bin > 0, "profile_bin must be positive (m)")
        _require(
            self.t_star_end / self.output_interval <= MAX_OUTPUT_TIMES,
            f"t_star_end / output_interval must be at most {MAX_OUTPUT_TIMES} output times, "
            f"got {self.t_star_end / self.output_interval:g}",
        )

    def output_times(self) -> list[float]:
        """Output times in t*, from 0 to ``t_star_end`` inclusive, plus snapshot times."""
        count = math.floor(self.t_star_end / self.output_interval + 1e-9)
        times = {round(k * self.output_interval, 10) for k in range(count + 1)}
        times.add(round(self.t_star_end, 10))
        times.update(round(t, 10) for t in self.snapshot_t_star if t <= self.t_star_end)
        return sorted(times)

    def snapshot_times(self) -> list[float]:
        """Snapshot times within the run, in t*."""
        return sorted({round(t, 10) for t in self.snapshot_t_star if t <= self.t_star_end})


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
        """Copy with some fields of some sections changed, e.g. ``case={"nx": 200}``."""
        changed = {}
        for name, updates in sections.items():
            current = getattr(self, name)
            changed[name] = dataclasses.replace(current, **updates)
        return dataclasses.replace(self, **changed)


def _section_from_dict(section_type: type, data: Any, section: str) -> Any:
    _require(isinstance(data, dict), f"configuration section {section!r} must be a table")
    known = {f.name for f in fields(section_type)}
    unknown = set(data) - known
    _require(
        not unknown,
        f"unknown key(s) in {section!r}: {', '.join(sorted(unknown))} "
        f"(known: {', '.join(sorted(known))})",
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
