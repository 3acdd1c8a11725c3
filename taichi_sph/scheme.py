"""The scheme as objects: :func:`build_scheme` is the one place where the flags of
:class:`~taichi_sph.config.SchemeConfig` become the terms the solver's passes sum
(PySPH's ``Scheme.get_equations``). A preset is data (``config.SCHEME_PRESETS``); what
it means is read here.

Each term is a ``@ti.data_oriented`` object whose ``@ti.func`` methods the solver's
kernels call: which object sits in an attribute is fixed when a kernel compiles, so a
choice of term costs nothing at run time, and a term that is off (``active = False``)
emits no arithmetic.
"""

from dataclasses import dataclass

import taichi as ti

from .config import SchemeConfig
from .continuity import SamePhaseDensityDiffusion, ShepardFilter
from .equation_of_state import TaitEquationOfState
from .kernel_launch import data_oriented
from .momentum import (
    PRESSURE_FORMS,
    ArtificialViscosity,
    MomentumPressure,
    MonaghanPressure,
    MultiphasePressure,
    TensileCorrection,
)
from .parameters import Parameters
from .particle_motion import XSPH, FickianShifting
from .time_integration import StableTimeStep


@data_oriented
class PairSmoothingLength:
    """``h_ij`` of a pair: the mean ``(h_i + h_j)/2`` or the larger of the two, m."""

    def __init__(self, mean: bool) -> None:
        self.mean = mean

    @ti.func
    def of(self, h_i, h_j):
        h = 0.0
        if ti.static(self.mean):  # noqa: SIM108 (a compile-time branch)
            h = 0.5 * (h_i + h_j)
        else:
            h = ti.max(h_i, h_j)
        return h


@data_oriented
@dataclass(frozen=True)
class SchemeTerms:
    """Every term of one scheme (built by :func:`build_scheme`), and the per-particle
    quantities they share."""

    eos: TaitEquationOfState
    pair_smoothing_length: PairSmoothingLength
    pressure_form: MonaghanPressure | MultiphasePressure
    momentum_pressure: MomentumPressure
    viscosity: ArtificialViscosity
    wall_viscosity: bool
    """Walls exert the artificial viscosity too (off: free slip)."""
    tensile: TensileCorrection
    density_diffusion: SamePhaseDensityDiffusion
    xsph: XSPH
    shifting: FickianShifting
    shepard: ShepardFilter
    time_step: StableTimeStep

    @ti.func
    def update_particle(self, fluid: ti.template(), i):
        """Tait EOS per phase (SCHEME.md "Equation of state"), and
        the per-particle factors of the pair terms, from particle ``i``'s density."""
        rho, rest = fluid.density[i], fluid.rest_density[i]
        p = self.eos.pressure(rho, rest)
        fluid.pressure[i] = p
        fluid.sound_speed[i] = self.eos.sound_speed(rho, rest)
        fluid.specific_volume[i] = 1.0 / rho
        fluid.tensile_stress[i] = self.tensile.particle_coefficient(p, rho)


def build_scheme(scheme: SchemeConfig, parameters: Parameters, gravity: float) -> SchemeTerms:
    """The terms of ``scheme``, with the coefficients of ``parameters`` and gravity
    ``gravity`` (m s-2)."""
    dp = parameters.particle_spacing
    eos = TaitEquationOfState(
        parameters.reference_pressure,
        scheme.eos_exponent,
        parameters.density_heavy,
        parameters.equal_sound_speeds,
    )
    pair_smoothing_length = PairSmoothingLength(scheme.pair_smoothing_length == "mean")
    return SchemeTerms(
        eos=eos,
        pair_smoothing_length=pair_smoothing_length,
        pressure_form=PRESSURE_FORMS[scheme.pressure_gradient](),
        momentum_pressure=MomentumPressure(
            parameters.background_pressure,
            scheme.hydrostatic_split,
            parameters.split_density,
            parameters.split_top,
            gravity,
        ),
        viscosity=ArtificialViscosity(parameters.alpha, scheme.signal_velocity_relative),
        wall_viscosity=scheme.boundary_viscosity,
        tensile=TensileCorrection(
            scheme.tensile_correction, scheme.tensile_coefficient, scheme.tensile_exponent, dp
        ),
        density_diffusion=SamePhaseDensityDiffusion(scheme.density_diffusion, eos, gravity),
        xsph=XSPH(scheme.xsph_eps),
        shifting=FickianShifting(scheme.particle_shifting, dp, scheme.shifting_velocity_correction),
        shepard=ShepardFilter(
            scheme.shepard_interval, scheme.smoothing_length_factor, pair_smoothing_length
        ),
        time_step=StableTimeStep(scheme.courant_factor, scheme.force_time_step_factor, eos),
    )
