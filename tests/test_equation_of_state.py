"""Tait EOS: round trip, one reference pressure, per-phase sound speeds."""

import numpy as np
import pytest
import taichi as ti

from taichi_sph.equation_of_state import (
    density_from_pressure_np,
    density_jump,
    density_jump_np,
    pressure,
    pressure_np,
    reference_pressure,
    sound_speed,
    sound_speed_np,
)

GAMMA = 7.0
C0 = 10 * np.sqrt(2 * 9.81 * 0.2)
B = reference_pressure(1000.0, C0, GAMMA)


def test_round_trip():
    rest = np.array([910.0, 1000.0])
    p = np.linspace(-500.0, 5000.0, 23)[:, None]
    rho = density_from_pressure_np(p, rest, B, GAMMA)
    np.testing.assert_allclose(pressure_np(rho, rest, B, GAMMA), p * np.ones(2), atol=1e-8)


def test_each_phase_is_unstressed_at_its_own_rest_density():
    np.testing.assert_array_equal(
        pressure_np(np.array([910.0, 1000.0]), np.array([910.0, 1000.0]), B, GAMMA), [0.0, 0.0]
    )


def test_per_phase_sound_speeds_share_one_reference_pressure():
    # c0_k = sqrt(gamma B / rho0_k): the dense phase has c0 = 10 v_max exactly,
    # the light one is faster by sqrt(rho_dense / rho_light).
    c = sound_speed_np(np.array([910.0, 1000.0]), np.array([910.0, 1000.0]), B, GAMMA)
    assert c[1] == pytest.approx(C0, rel=1e-12)
    assert c[0] == pytest.approx(C0 * np.sqrt(1000.0 / 910.0), rel=1e-12)


def test_density_jump_matches_the_tait_law_over_a_kernel_width():
    # The second-order series against the exact Tait law, for a parcel at the
    # bed and at the lid moved up or down by two smoothing lengths (0.015 m at
    # 200 x 20, the widest a pair gets): dp = rho g dz, x = dp / (B + p) < 0.003.
    # Bound: relative error below x^2 / 3 (the series' next term), i.e. < 3e-6.
    rest = 1000.0
    rho = np.array([1000.0, 1001.0, 1001.0, 1000.0])
    p = pressure_np(rho, rest, B, GAMMA)
    dp = np.array([1.0, -1.0, 1.0, -1.0]) * rest * 9.81 * 0.015
    exact = density_from_pressure_np(p + dp, rest, B, GAMMA) - rho
    x = dp / (B + p)
    assert np.all(np.abs(x) < 0.003)
    np.testing.assert_array_less(
        np.abs(density_jump_np(rho, p, B, GAMMA, dp) / exact - 1.0), x * x / 3.0
    )


def test_taichi_twins(taichi_f64):
    out = ti.field(ti.f64, 3)

    @ti.kernel
    def evaluate(rho: ti.f64, rest: ti.f64):
        out[0] = pressure(rho, rest, B, GAMMA)
        out[1] = sound_speed(rho, rest, B, GAMMA)
        out[2] = density_jump(rho, out[0], B, GAMMA, 30.0)

    evaluate(1003.0, 1000.0)
    p = pressure_np(1003.0, 1000.0, B, GAMMA)
    assert out[0] == pytest.approx(p, rel=1e-12)
    assert out[1] == pytest.approx(sound_speed_np(1003.0, 1000.0, B, GAMMA), rel=1e-12)
    assert out[2] == pytest.approx(density_jump_np(1003.0, p, B, GAMMA, 30.0), rel=1e-12)
