"""Configuration of the numerical scheme (SCHEME.md section 2) and its presets.

Every default below is the paper's unless marked *(choice)*, in which case SCHEME.md
leaves it open and the value is ours. A preset is data: the fields in which it differs
from the paper (:data:`SCHEME_PRESETS`); :mod:`taichi_sph.scheme` reads what the
fields mean.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from .errors import require as _require

WALL_MODELS = ("repulsive", "dummy")
"""Wall model names: each is a module of :mod:`taichi_sph.walls` (without Taichi here)."""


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
    equal_sound_speeds:
        Give each phase its own ``B_k = rho0_k c0^2 / gamma``, so both have the sound
        speed ``c0`` (off: the paper's one ``B = rho_heavy c0^2 / gamma``, with which the
        light phase's ``c0`` is ``sqrt(1/s)`` times larger). With one ``B`` the dense
        column is compressed more than the light one at the same depth, which adds
        about ``g H / (2 c0^2)`` to the columns' reduced gravity (0.25 % at today's
        ``c0``, 1 % at half of it); with one ``c0`` both are compressed alike and the
        error is of second order, so ``c0`` can be lowered further *(choice)*.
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
    wall_pressure_floor:
        With dummy walls, the least pressure a wall pushes with, in units of
        ``rho_heavy g H``: a wall's pair term on a fluid particle is at least that of
        two particles at this pressure as the momentum sums see it (0: a wall pushes
        but never pulls). Where the pressure the sums see under the lid falls to zero
        (a tank whose mean density drifts down, as with density diffusion and
        particle shifting together), a wall at 0 stops pushing and lets particles
        through the lid; a floor keeps it pushing *(choice)*.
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
    shifting_velocity_correction:
        A shifted particle takes the velocity of the place it moves to, ``v += (grad
        v) . dr`` with ``grad v = sum_j V_j (v_j - v_i) (x) grad W_ij`` over its fluid
        neighbours (Lind et al. 2012; off: the particle keeps its velocity, and a
        shift across a shear layer carries momentum across it) *(choice)*.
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
    balanced_start:
        Start in exact hydrostatic balance: the column weighed with its Tait
        densities, and every particle carrying the volume of its lattice cell,
        ``m = rho dp^2`` for the fluid (at its start density) and ``m_w = rho_w
        dp^2`` for dummy walls (off: the paper's weight with rest densities and
        ``m = rho0 dp^2``, whose SPH volumes ``m/rho`` are smaller than the cells the
        compressed particles sit in, so the pressure sums hold up less than the
        weight: on the lattice a downward push of ``g H/c0^2``-size, 0.002 g at
        ``c0 = 10 v_max`` and 0.02 g at 3 with the split, against g' = 0.024 g at
        s = 0.976, which the column sheds by settling) *(choice)*.
    max_density_deviation:
        A run fails when any ``|rho/rho0 - 1|`` exceeds this (blow-up guard).
    """

    name: str = "paper"
    smoothing_length_factor: float = 1.5
    pair_smoothing_length: str = "mean"
    sound_speed_factor: float = 10.0
    eos_exponent: float = 7.0
    equal_sound_speeds: bool = False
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
    wall_pressure_floor: float = 0.0
    hydrostatic_split: bool = False
    pressure_gradient: str = "monaghan"
    particle_shifting: float = 0.0
    shifting_velocity_correction: bool = False
    xsph_eps: float = 0.5
    shepard_interval: int = 40
    courant_factor: float = 1.0
    force_time_step_factor: float | None = None
    settle_steps: int = 10000
    settle_damping: float = 0.05
    hydrostatic_initial_density: bool = True
    balanced_start: bool = False
    max_density_deviation: float = 0.1

    def __post_init__(self) -> None:
        _require(
            self.name in SCHEME_PRESETS,
            f"unknown scheme {self.name!r}; known schemes: {', '.join(SCHEME_PRESETS)}",
        )
        preset = SCHEME_PRESETS[self.name]
        defaults = {f.name: f.default for f in fields(SchemeConfig)}
        _require(
            not preset or any(getattr(self, key) != defaults[key] for key in preset),
            f"a scheme named {self.name!r} has none of that preset's values (it would run "
            f"the paper's scheme under its name): use scheme_preset({self.name!r}, ...)",
        )
        for name, options in SCHEME_CHOICES.items():
            value = getattr(self, name)
            _require(
                value in options,
                f"{name} must be one of {', '.join(map(repr, options))}, got {value!r}",
            )
        for name, (allowed, rule) in _SCHEME_RANGES.items():
            value = getattr(self, name)
            if value is None and name in _OPTIONAL:
                continue
            _require(value is not None and allowed(value), f"{name} must {rule}, got {value!r}")


SCHEME_CHOICES: dict[str, tuple[str, ...]] = {
    "pair_smoothing_length": ("mean", "max"),
    "boundary_kernel_normalisation": ("unit-integral", "unnormalised"),
    "boundary_force_form": ("inverse-distance", "gap-corrected"),
    "wall_model": WALL_MODELS,
    "pressure_gradient": ("monaghan", "multiphase"),
}
"""The options of each string-valued :class:`SchemeConfig` field (the Taichi modules'
tables of the same options are checked against these by the tests)."""

_SCHEME_RANGES: dict[str, tuple[Any, str]] = {
    "smoothing_length_factor": (lambda v: v > 0, "be positive"),
    "sound_speed_factor": (lambda v: v > 0, "be positive"),
    "eos_exponent": (lambda v: v >= 1, "be >= 1"),
    "alpha": (lambda v: v >= 0, "be >= 0 or None"),
    "tensile_coefficient": (lambda v: v >= 0, "be >= 0"),
    "tensile_exponent": (lambda v: v >= 1, "be >= 1"),
    "boundary_beta": (lambda v: v >= 1, "be an integer >= 1"),
    "boundary_stiffness_factor": (lambda v: v > 0, "be positive"),
    "density_diffusion": (lambda v: 0 <= v <= 1, "lie in [0, 1]"),
    "background_pressure": (lambda v: v >= 0, "be >= 0 (rho g H)"),
    "wall_pressure_floor": (lambda v: v >= 0, "be >= 0 (rho g H)"),
    "particle_shifting": (lambda v: v >= 0, "be >= 0"),
    "wall_gap": (lambda v: 0 < v <= 3, "lie in (0, 3] dp"),
    "xsph_eps": (lambda v: 0 <= v <= 1, "lie in [0, 1]"),
    "shepard_interval": (lambda v: v >= 0, "be >= 0"),
    "courant_factor": (lambda v: 0 < v <= 1, "be in (0, 1]"),
    "force_time_step_factor": (lambda v: v > 0, "be positive or None"),
    "settle_steps": (lambda v: v >= 0, "be >= 0"),
    "settle_damping": (lambda v: 0 <= v < 1, "lie in [0, 1)"),
    "max_density_deviation": (lambda v: v > 0, "be positive"),
}
"""What each numeric :class:`SchemeConfig` field must satisfy."""
_OPTIONAL = ("alpha", "force_time_step_factor")
"""The fields that may be ``None`` (derived or off)."""


_IMPROVED_0_6: dict[str, Any] = {
    "wall_model": "dummy",
    "background_pressure": 0.2,
    "hydrostatic_split": True,
    "pressure_gradient": "multiphase",
    "particle_shifting": 2.0,
    "settle_steps": 0,
}

SCHEME_PRESETS: dict[str, dict[str, Any]] = {
    "paper": {},
    "improved": {
        **_IMPROVED_0_6,
        "sound_speed_factor": 5.0,
        "density_diffusion": 0.1,
        "wall_pressure_floor": 0.05,
    },
    "improved-0.6": _IMPROVED_0_6,
}
"""Named schemes: the fields in which each differs from :class:`SchemeConfig`'s
defaults (the paper's), chosen by measurement (``docs/validation.md``).

``improved-0.6`` (the ``improved`` preset of versions 0.3 to 0.6): dummy walls remove
the wall layers' half kernel, the multiphase pressure form removes the spurious
interface force, the hydrostatic split keeps the pair sums' pressure (and so their
disorder error) of the buoyancy scale at every depth, a small background pressure
keeps the pressure under the lid positive, particle shifting keeps the sheared layers
evenly spread, and a hydrostatic lattice against dummy walls needs no settling.

``improved`` (from 0.7) adds, measured one at a time (docs/validation.md 4.9, 4.10):
half the sound speed (``c0 = 5 sqrt(2 g H)``: less pressure noise, 0.9 % error in the
reduced gravity, half the steps), density diffusion 0.1 (with the Shepard filter
kept) and a pressure floor under which the dummy walls never stop pushing, which
keeps diffusion from opening the lid."""


def scheme_preset(name: str, **overrides: Any) -> SchemeConfig:
    """The preset ``name`` (see :data:`SCHEME_PRESETS`), with some fields overridden."""
    _require(
        name in SCHEME_PRESETS,
        f"unknown scheme {name!r}; known schemes: {', '.join(SCHEME_PRESETS)}",
    )
    return SchemeConfig(**{**SCHEME_PRESETS[name], "name": name, **overrides})
