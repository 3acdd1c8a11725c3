"""Continuity equation and density filtering (SCHEME.md 2): the formulas (one
``@ti.func`` each) and the term objects that carry their coefficients.

``r_ij = x_i - x_j`` (m), ``v_ij = v_i - v_j`` (m s-1), ``grad_w`` is ``grad_i W_ij``
(m-3) and ``f`` is ``F_ij = (dW/dr)/r`` (m-4, ``grad_i W_ij = F_ij r_ij``).
"""

import taichi as ti

from .equation_of_state import TaitEquationOfState
from .kernel_launch import data_oriented
from .neighbour_grid import PAIR_LOOP_BLOCK
from .runtime import serial_loops
from .smoothing_kernels import wendland_c2


@ti.func
def density_rate(mass_j, v_ij, grad_w):
    """Continuity: ``m_j v_ij . grad_i W_ij`` (SCHEME.md eq. "continuity"), kg m-3 s-1."""
    return mass_j * v_ij.dot(grad_w)


@ti.func
def density_diffusion(delta, h, c0, rho_i, rho_j, hydrostatic_jump, volume_j, f):
    """delta-SPH diffusion ``2 delta h c0 (rho_j - rho_i - drho^H_ji) (r_ji . grad_i W_ij)
    V_j / |r_ij|^2`` (Molteni & Colagrossi 2009) with the hydrostatic part of the
    difference removed (Fourtakas et al. 2019): ``drho^H_ji`` is the Tait density
    jump of ``i``'s phase over ``z_i - z_j`` under hydrostatic pressure, from the
    caller (its linearisation ``rho0 g dz / c0^2`` is 3 % off at the bed when
    c0 = 10 v_max). With ``grad_i W_ij = F r_ij`` the geometric factor
    ``r_ji . grad_i W_ij / |r_ij|^2`` is ``-F`` (``f``, m-4); kg m-3 s-1."""
    return -2.0 * delta * h * c0 * (rho_j - rho_i - hydrostatic_jump) * f * volume_j


@ti.func
def shepard_weights(mass_j, rho_j, w):
    """Shepard numerator and denominator terms ``rho_j W V_j = m_j W``, ``W V_j``."""
    return mass_j * w, mass_j / rho_j * w


@data_oriented
class SamePhaseDensityDiffusion:
    """delta-SPH density diffusion between particles of one phase, with the hydrostatic
    density jump removed (:func:`density_diffusion`); ``delta = 0`` leaves it out."""

    def __init__(self, delta: float, eos: TaitEquationOfState, gravity: float) -> None:
        self.delta = delta
        self.active = delta > 0.0
        self.eos = eos
        self.gravity = gravity

    @ti.func
    def hydrostatic_jump(self, rho_i, rest_i, p_i, rho_j, height_above_j):
        """``rho^H_j - rho_i``: the Tait density of ``i``'s phase under the hydrostatic
        pressure ``p_i + rho_bar g (z_i - z_j)``, less ``rho_i`` (second order in
        ``z_i - z_j``), kg m-3."""
        dp = 0.5 * (rho_i + rho_j) * self.gravity * height_above_j
        return self.eos.density_jump(rho_i, rest_i, p_i, dp)

    @ti.func
    def pair(self, h_ij, c0_i, rho_i, rest_i, p_i, rho_j, height_above_j, volume_j, f):
        """The diffusive density rate of ``i`` from a same-phase neighbour ``j``."""
        return density_diffusion(
            self.delta,
            h_ij,
            c0_i,
            rho_i,
            rho_j,
            self.hydrostatic_jump(rho_i, rest_i, p_i, rho_j, height_above_j),
            volume_j,
            f,
        )


@data_oriented
class ShepardFilter:
    """Shepard density re-initialisation every ``interval`` steps (0: never), over
    same-phase neighbours, ``i`` included (SCHEME.md "Density re-initialisation"):
    ``rho_i = sum m_j W_ij / sum (m_j/rho_j) W_ij``; the smoothing length follows the
    filtered density, ``h = eta sqrt(m / rho)``. A neighbour pass of its own."""

    def __init__(self, interval: int, smoothing_length_factor: float, pair_smoothing_length):
        self.interval = interval
        self.smoothing_length_factor = smoothing_length_factor
        self.pair_smoothing_length = pair_smoothing_length

    def due(self, step_count: int) -> bool:
        """True before the step that follows ``step_count`` steps, if it is filtered."""
        return bool(self.interval) and step_count > 0 and step_count % self.interval == 0

    @ti.kernel
    def reinitialise(self, fluid: ti.template(), lists: ti.template()):
        """Filter the densities of ``fluid`` over its neighbour ``lists``."""
        ti.loop_config(serialize=ti.static(serial_loops()), block_dim=PAIR_LOOP_BLOCK)
        for i in range(fluid.n):
            x_i, h_i, phase_i = fluid.position[i], fluid.smoothing_length[i], fluid.phase[i]
            # i itself first, then its listed neighbours of the same phase
            numerator, denominator = shepard_weights(
                fluid.mass[i], fluid.density[i], wendland_c2(0.0, h_i)
            )
            for k in range(lists.count[i]):
                j = lists.neighbours[i, k]
                if fluid.phase[j] == phase_i:
                    r = (x_i - fluid.position[j]).norm()
                    h_ij = self.pair_smoothing_length.of(h_i, fluid.smoothing_length[j])
                    num, den = shepard_weights(
                        fluid.mass[j], fluid.density[j], wendland_c2(r, h_ij)
                    )
                    numerator += num
                    denominator += den
            fluid.scratch_density[i] = numerator / denominator
        ti.loop_config(serialize=ti.static(serial_loops()))
        for i in range(fluid.n):
            rho = fluid.scratch_density[i]
            fluid.density[i] = rho
            fluid.smoothing_length[i] = self.smoothing_length_factor * ti.sqrt(fluid.mass[i] / rho)
