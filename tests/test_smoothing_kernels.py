"""Kernel moments, partition of unity, gradient antisymmetry, and Taichi/numpy twins."""

import numpy as np
import pytest
import taichi as ti

from taichi_sph.smoothing_kernels import (
    boundary_quintic,
    boundary_quintic_np,
    boundary_w0,
    wendland_c2,
    wendland_c2_derivative,
    wendland_c2_derivative_np,
    wendland_c2_np,
    wendland_c2_pair,
)

H = 0.015


def test_wendland_integrates_to_one():
    # Radial quadrature of a polynomial with 20,001 points: error far below 1e-8.
    r = np.linspace(0.0, 2 * H, 20001)
    integral = np.trapezoid(2 * np.pi * r * wendland_c2_np(r, H), r)
    assert integral == pytest.approx(1.0, abs=1e-6)


def test_wendland_lattice_sum_is_one_in_the_interior():
    # h = 1.5 dp on a square lattice: the Wendland C2 sum deviates from one by
    # about 1e-3 (a discretisation error, not round-off); 1 % bounds it safely.
    dp = H / 1.5
    offsets = np.arange(-5, 6) * dp
    x, z = np.meshgrid(offsets, offsets)
    for shift in ((0.0, 0.0), (0.3 * dp, 0.1 * dp)):
        r = np.hypot(x - shift[0], z - shift[1])
        assert np.sum(wendland_c2_np(r, H)) * dp * dp == pytest.approx(1.0, rel=1e-2)


def test_derivative_matches_finite_difference():
    r = np.linspace(0.05 * H, 1.95 * H, 50)
    step = 1e-7 * H
    numeric = (wendland_c2_np(r + step, H) - wendland_c2_np(r - step, H)) / (2 * step)
    np.testing.assert_allclose(wendland_c2_derivative_np(r, H), numeric, rtol=1e-5)


def test_gradient_is_antisymmetric():
    # grad_i W_ij = dW/dr r_ij / r; swapping i and j flips r_ij and nothing else.
    rng = np.random.default_rng(1)
    r_ij = rng.uniform(-H, H, size=(100, 2))
    r = np.hypot(r_ij[:, 0], r_ij[:, 1])
    grad_ij = (wendland_c2_derivative_np(r, H) / r)[:, None] * r_ij
    grad_ji = (wendland_c2_derivative_np(r, H) / r)[:, None] * (-r_ij)
    np.testing.assert_array_equal(grad_ij, -grad_ji)


def test_boundary_quintic_normalisation():
    q = np.linspace(0.0, 2.0, 20001)
    w0 = boundary_w0("unit-integral")
    assert np.trapezoid(boundary_quintic_np(q, w0), q) == pytest.approx(1.0, abs=1e-6)
    assert boundary_quintic_np(0.0, w0) == pytest.approx(1.5)
    assert boundary_quintic_np(0.0, boundary_w0("unnormalised")) == pytest.approx(32.0)
    assert boundary_quintic_np(2.5, w0) == 0.0


def test_taichi_functions_equal_numpy_twins(taichi_f64):
    r = np.linspace(0.0, 2.2 * H, 64)
    out = ti.field(ti.f64, (5, len(r)))
    r_field = ti.field(ti.f64, len(r))
    r_field.from_numpy(r)

    @ti.kernel
    def evaluate():
        for k in r_field:
            out[0, k] = wendland_c2(r_field[k], H)
            out[1, k] = wendland_c2_derivative(r_field[k], H)
            out[2, k] = boundary_quintic(r_field[k] / H, 3.0 / 64.0)
            out[3, k], out[4, k] = wendland_c2_pair(r_field[k], 1.0 / H)

    evaluate()
    values = out.to_numpy()
    np.testing.assert_allclose(values[0], wendland_c2_np(r, H), rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(values[1], wendland_c2_derivative_np(r, H), rtol=1e-12, atol=1e-6)
    np.testing.assert_allclose(values[2], boundary_quintic_np(r / H, 3 / 64), rtol=1e-12)
    # the fused pair form: W itself and (dW/dr)/r, the factor of r_ij in grad W
    np.testing.assert_allclose(values[3], values[0], rtol=1e-12, atol=1e-9)
    inside = r > 0
    np.testing.assert_allclose(
        values[4][inside], (values[1] / np.where(inside, r, 1))[inside], rtol=1e-12
    )
    assert values[4][0] == pytest.approx(-5 * 7 / (4 * np.pi) / H**4)
