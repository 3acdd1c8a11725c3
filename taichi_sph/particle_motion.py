"""How particles move besides their velocity: the XSPH correction (SCHEME.md 2,
"XSPH") and Fickian particle shifting (Lind et al. 2012), as formulas and term
objects. Lengths in m, velocities in m s-1.
"""

from __future__ import annotations

import taichi as ti

from .kernel_launch import data_oriented

MAX_SHIFT = 0.1
"""Largest particle shift per step, in particle spacings *(choice)*."""


@ti.func
def xsph_correction(mass_j, rho_i, rho_j, v_i, v_j, w):
    """XSPH: ``(m_j / rho_bar_ij) (v_j - v_i) W_ij`` (times ``eps`` by the caller), m s-1."""
    return mass_j / (0.5 * (rho_i + rho_j)) * (v_j - v_i) * w


@ti.func
def particle_shift(coefficient, h, speed, dt, concentration_gradient, max_shift):
    """Fickian shift ``dr = -A h |v| dt grad C`` (Lind et al. 2012), ``grad C = sum_j
    V_j grad W_ij`` over fluid and walls, capped at ``max_shift``; m."""
    shift = -coefficient * h * speed * dt * concentration_gradient
    length = shift.norm()
    if length > max_shift:
        shift *= max_shift / length
    return shift


@ti.func
def velocity_gradient_pair(volume_j, v_i, v_j, grad_w):
    """Pair term of ``grad v_i = sum_j V_j (v_j - v_i) (x) grad_i W_ij`` (entry ``a, b``:
    ``d v_a / d x_b``), s-1."""
    return volume_j * (v_j - v_i).outer_product(grad_w)


@ti.func
def shifted_velocity(v, velocity_gradient, shift):
    """The velocity at the shifted position, ``v + (grad v) . dr`` (the first-order
    Taylor correction of Lind et al. 2012 and Xu et al. 2009), m s-1."""
    return v + velocity_gradient @ shift


@data_oriented
class XSPH:
    """Particles move with ``v + eps xi``, ``xi = sum_j`` :func:`xsph_correction`."""

    def __init__(self, eps: float) -> None:
        self.eps = eps

    @ti.func
    def velocity_correction(self, xsph_sum):
        """``eps xi`` from the XSPH sum ``xi``, m s-1."""
        return self.eps * xsph_sum


@data_oriented
class FickianShifting:
    """Particle shifting with coefficient ``A`` (:func:`particle_shift`), capped at
    :data:`MAX_SHIFT` spacings a step; ``A = 0`` leaves it out (and the concentration
    gradient is then not summed). With ``corrects_velocity`` a shifted particle takes
    the velocity of the place it moves to (:func:`shifted_velocity`)."""

    def __init__(
        self, coefficient: float, particle_spacing: float, corrects_velocity: bool = False
    ) -> None:
        self.coefficient = coefficient
        self.active = coefficient > 0.0
        self.corrects_velocity = self.active and corrects_velocity
        self.max_shift = MAX_SHIFT * particle_spacing

    @ti.func
    def shift(self, h, speed, dt, concentration_gradient):
        """The shift of one particle over a step of ``dt`` s, m."""
        return particle_shift(
            self.coefficient, h, speed, dt, concentration_gradient, self.max_shift
        )
