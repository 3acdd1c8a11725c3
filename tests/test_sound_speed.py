"""One sound speed for both phases (``equal_sound_speeds``): the weakly-compressible
columns keep the reduced gravity that drives the current, whatever ``c0``."""

import numpy as np
import pytest
import taichi as ti

from taichi_sph.config import CaseConfig, SimulationConfig, scheme_preset
from taichi_sph.diagnostics import reduced_gravity_of_columns
from taichi_sph.equation_of_state import TaitEquationOfState, pressure_np
from taichi_sph.initial_conditions import build_initial_state
from taichi_sph.parameters import derive
from taichi_sph.particle_kinds import ParticleKind


def lock(factor: float, equal: bool) -> SimulationConfig:
    """The s = 0.976 lock at 100 x 10 with ``c0 = factor sqrt(2 g H)``."""
    return SimulationConfig(
        case=CaseConfig(nx=100, density_light=976.0),
        scheme=scheme_preset("improved", sound_speed_factor=factor, equal_sound_speeds=equal),
    )


def reduced_gravity_error(config: SimulationConfig) -> float:
    """``g'`` of the initial dense and light columns (from their mean hydrostatic
    densities) over ``g (1 - s)``, less one."""
    state = build_initial_state(config)
    g_reduced = reduced_gravity_of_columns(state.density, state.phase == ParticleKind.DENSE)
    return g_reduced / (1.0 - config.case.density_ratio) - 1.0


@pytest.mark.parametrize("factor", [10.0, 4.0])
def test_one_sound_speed_keeps_the_columns_reduced_gravity(factor):
    # With one B the dense column is compressed more than the light one at the same
    # depth: g' of the columns is too large by s g H / (2 c0^2) to first order (0.244 %
    # at c0 = 10 sqrt(2 g H), 1.53 % at 4; measured 0.239 % and 1.342 %, the Tait
    # law's curvature taking 2 % and 12 % off, hence the 15 % bound). With one c0
    # both columns are compressed by the same factor at every depth, so their
    # density ratio stays s: the error vanishes up to round-off (bound 1e-9).
    common, equal = lock(factor, False), lock(factor, True)
    case = common.case
    expected = (
        case.density_ratio * case.gravity * case.tank_depth / (2 * derive(common).sound_speed ** 2)
    )
    assert reduced_gravity_error(common) == pytest.approx(expected, rel=0.15)
    assert abs(reduced_gravity_error(equal)) < 1e-9


def test_one_sound_speed_gives_the_light_phase_the_dense_phases_c0():
    parameters = derive(lock(5.0, True))
    assert parameters.sound_speed_of(976.0) == pytest.approx(parameters.sound_speed, rel=1e-12)
    assert parameters.sound_speed_of(1000.0) == pytest.approx(parameters.sound_speed, rel=1e-12)
    common = derive(lock(5.0, False))
    assert common.sound_speed_of(976.0) == pytest.approx(
        common.sound_speed * np.sqrt(1000.0 / 976.0), rel=1e-12
    )


def test_taichi_eos_takes_each_phases_reference_pressure(taichi_f64):
    # The kernels' Tait law: the light phase's pressure and sound speed from
    # B_l = B rho_l / rho_h, the dense phase's from B (the numpy twin's values).
    parameters = derive(lock(5.0, True))
    b = parameters.reference_pressure
    eos = TaitEquationOfState(b, 7.0, 1000.0, True)
    out = ti.field(ti.f64, (2, 3))

    @ti.kernel
    def evaluate():
        for k in ti.static(range(2)):
            rest = (976.0, 1000.0)[k]
            out[k, 0] = eos.pressure(1.002 * rest, rest)
            out[k, 1] = eos.sound_speed(rest, rest)
            out[k, 2] = eos.density(out[k, 0], rest)

    evaluate()
    for k, rest in enumerate((976.0, 1000.0)):
        expected = pressure_np(1.002 * rest, rest, b * rest / 1000.0, 7.0)
        assert out[k, 0] == pytest.approx(expected, rel=1e-12)
        assert out[k, 1] == pytest.approx(parameters.sound_speed, rel=1e-12)
        assert out[k, 2] == pytest.approx(1.002 * rest, rel=1e-12)
