"""Physical and numerical parameters derived from a configuration, once, in one place.

The configuration holds what a user chooses (factors, flags); :func:`derive` turns it
into the numbers the scheme uses (SI units), read by the initial conditions, the
scheme terms, the wall models and the result files alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .cases import Case, case_of
from .config import SimulationConfig
from .equation_of_state import reference_pressure, reference_pressure_of_phase
from .smoothing_kernels import boundary_w0

SMOOTHING_LENGTH_HEADROOM = 1.15
"""Neighbour cells are ``2 h0 * headroom`` wide; a run fails if any ``h`` grows past it."""


@dataclass(frozen=True)
class Parameters:
    """The derived numbers of one run."""

    case: Case
    particle_spacing: float
    """``dp``, m."""
    smoothing_length: float
    """``h0 = eta dp``, the smoothing length at rest density, m."""
    max_smoothing_length: float
    """Largest ``h`` the neighbour search allows, ``h0 * SMOOTHING_LENGTH_HEADROOM``, m."""
    sound_speed: float
    """Reference sound speed of the dense phase ``c0 = factor * sqrt(2 g H)``, m s-1."""
    reference_pressure: float
    """Tait ``B = rho_heavy c0^2 / gamma`` of the dense phase, Pa."""
    equal_sound_speeds: bool
    """Each phase has ``B_k = B rho0_k / rho_heavy`` (one ``c0``); else all share ``B``."""
    density_heavy: float
    """Rest density of the dense phase, kg m-3."""
    eos_exponent: float
    """Tait ``gamma``."""
    alpha: float
    """Artificial-viscosity coefficient (given, or from ``nu = alpha h0 c0 / 8``)."""
    boundary_stiffness: float
    """Repulsive-wall ``K = factor g H``, m2 s-2."""
    boundary_spacing: float
    """Spacing of the repulsive boundary particles ``db = dp / beta``, m."""
    boundary_mass: float
    """Mass of a repulsive boundary particle ``rho_heavy dp^2``, kg m-1."""
    boundary_w0: float
    """``w0`` of the 1D Wendland quintic of the repulsive walls."""
    background_pressure: float
    """``p_b`` added in the momentum equation, Pa."""
    wall_pressure_floor: float
    """The least pressure a dummy wall pushes with, as the momentum sums see it, Pa."""
    split_density: float
    """Density whose hydrostatic pressure the split removes, ``rho1``, kg m-3."""
    split_top: float
    """Height where that hydrostatic pressure is zero, ``H``, m."""

    @property
    def reduced_gravity(self) -> float:
        """The gravity that drives the flow (``g'``; ``g`` for one fluid), m s-2."""
        return self.case.reduced_gravity

    @property
    def time_scale(self) -> float:
        """Seconds per unit of ``t*`` (ConfigError where it is undefined)."""
        return self.case.time_scale

    def reference_pressure_of(self, rest_density):
        """Tait ``B_k`` of the phase of rest density ``rest_density`` (a number or an
        array, kg m-3), Pa."""
        return reference_pressure_of_phase(
            self.reference_pressure, self.density_heavy, self.equal_sound_speeds, rest_density
        )

    def sound_speed_of(self, rest_density: float) -> float:
        """Reference sound speed of the phase of rest density ``rest_density``, m s-1."""
        return math.sqrt(
            self.eos_exponent * self.reference_pressure_of(rest_density) / rest_density
        )


def derive(config: SimulationConfig) -> Parameters:
    """The :class:`Parameters` of ``config``."""
    case, scheme = config.case, config.scheme
    dp = case.particle_spacing
    h0 = scheme.smoothing_length_factor * dp
    c0 = scheme.sound_speed_factor * case.max_speed
    return Parameters(
        case=case_of(case),
        particle_spacing=dp,
        smoothing_length=h0,
        max_smoothing_length=h0 * SMOOTHING_LENGTH_HEADROOM,
        sound_speed=c0,
        reference_pressure=reference_pressure(case.density_heavy, c0, scheme.eos_exponent),
        equal_sound_speeds=scheme.equal_sound_speeds,
        density_heavy=case.density_heavy,
        eos_exponent=scheme.eos_exponent,
        alpha=(
            scheme.alpha if scheme.alpha is not None else 8.0 * case.kinematic_viscosity / (h0 * c0)
        ),
        boundary_stiffness=scheme.boundary_stiffness_factor * case.gravity * case.tank_depth,
        boundary_spacing=dp / scheme.boundary_beta,
        boundary_mass=case.density_heavy * dp * dp,
        boundary_w0=boundary_w0(scheme.boundary_kernel_normalisation),
        background_pressure=(
            scheme.background_pressure * case.density_heavy * case.gravity * case.tank_depth
        ),
        wall_pressure_floor=(
            scheme.wall_pressure_floor * case.density_heavy * case.gravity * case.tank_depth
        ),
        split_density=case.density_light,
        split_top=case.tank_depth,
    )


def estimated_particle_steps(config: SimulationConfig) -> float:
    """About how many particle-steps a run of ``config`` takes: its fluid particles
    times its settling steps and ``t*_end`` over the Courant step of a particle at rest
    (``courant_factor h0 / (2 c0)``). The flow's own steps are a little shorter, so
    this ranks runs by cost (a study starts its longest first) rather than timing one."""
    parameters = derive(config)
    time_step = (
        config.scheme.courant_factor * parameters.smoothing_length / (2.0 * parameters.sound_speed)
    )
    duration = config.output.t_star_end * parameters.time_scale
    return config.case.nx * config.case.nz * (config.scheme.settle_steps + duration / time_step)
