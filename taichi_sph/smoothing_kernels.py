"""Smoothing functions (SCHEME.md 2, "Kernel" and "Boundary"), each a Taichi
``@ti.func`` with a numpy twin of the same signature for tests and diagnostics.

``h`` is the smoothing length, m; ``r`` a distance, m; support is ``2h``.
"""

import math

import numpy as np
import taichi as ti

WENDLAND_C2_2D = 7.0 / (4.0 * math.pi)
"""Normalisation of the 2D Wendland C2 kernel: ``W = (7/(4 pi h^2)) (1-q/2)^4 (2q+1)``."""

QUINTIC_1D_UNIT_INTEGRAL = 3.0 / 64.0
"""``w0`` making the 1D Wendland quintic integrate to one over ``q`` in [0, 2]."""


@ti.func
def wendland_c2(r, h):
    """2D Wendland C2 kernel ``W(r, h)``, m-2."""
    q = r / h
    value = 0.0
    if q < 2.0:
        a = 1.0 - 0.5 * q
        value = WENDLAND_C2_2D / (h * h) * a * a * a * a * (2.0 * q + 1.0)
    return value


@ti.func
def wendland_c2_derivative(r, h):
    """``dW/dr`` of the 2D Wendland C2 kernel, m-3 (``grad_i W_ij = dW/dr r_ij/|r_ij|``)."""
    q = r / h
    value = 0.0
    if q < 2.0:
        a = 1.0 - 0.5 * q
        value = -5.0 * WENDLAND_C2_2D / (h * h * h) * q * a * a * a
    return value


@ti.func
def wendland_c2_pair(r, inv_h):
    """``W`` (m-2) and ``F = (dW/dr)/r`` (m-4) of the 2D Wendland C2 kernel at once,
    from ``1/h`` (m-1): ``grad_i W_ij = F r_ij``, with no division by ``r``; both
    are exactly zero beyond the support (no branch)."""
    q = r * inv_h
    a = ti.max(1.0 - 0.5 * q, 0.0)
    a3 = a * a * a
    inv_h2 = inv_h * inv_h
    w = WENDLAND_C2_2D * inv_h2 * a3 * a * (2.0 * q + 1.0)
    f = -5.0 * WENDLAND_C2_2D * inv_h2 * inv_h2 * a3
    return w, f


@ti.func
def boundary_quintic(q, w0):
    """1D Wendland quintic ``Wb(q) = w0 (1 + 5q/2 + 2q^2) (2 - q)^5``, dimensionless."""
    value = 0.0
    if q < 2.0:
        b = 2.0 - q
        value = w0 * (1.0 + 2.5 * q + 2.0 * q * q) * b * b * b * b * b
    return value


def wendland_c2_np(r: np.ndarray, h: float | np.ndarray) -> np.ndarray:
    """numpy twin of :func:`wendland_c2`, m-2."""
    q = np.asarray(r) / h
    a = np.clip(1.0 - 0.5 * q, 0.0, None)
    return WENDLAND_C2_2D / np.square(h) * a**4 * (2.0 * q + 1.0)


def wendland_c2_derivative_np(r: np.ndarray, h: float | np.ndarray) -> np.ndarray:
    """numpy twin of :func:`wendland_c2_derivative`, m-3."""
    q = np.asarray(r) / h
    a = np.clip(1.0 - 0.5 * q, 0.0, None)
    return -5.0 * WENDLAND_C2_2D / np.power(h, 3) * q * a**3


def boundary_quintic_np(q: np.ndarray, w0: float) -> np.ndarray:
    """numpy twin of :func:`boundary_quintic`."""
    q = np.asarray(q, dtype=float)
    b = np.clip(2.0 - q, 0.0, None)
    return w0 * (1.0 + 2.5 * q + 2.0 * q * q) * b**5


BOUNDARY_W0 = {"unit-integral": QUINTIC_1D_UNIT_INTEGRAL, "unnormalised": 1.0}
"""``w0`` by ``SchemeConfig.boundary_kernel_normalisation``."""


def boundary_w0(normalisation: str) -> float:
    """``w0`` for a ``SchemeConfig.boundary_kernel_normalisation`` value (KeyError if unknown)."""
    return BOUNDARY_W0[normalisation]
