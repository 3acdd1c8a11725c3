"""Pair terms of the fluid equations (SCHEME.md 2), one ``@ti.func`` each.

``r_ij = x_i - x_j`` (m), ``v_ij = v_i - v_j`` (m s-1), ``grad_w`` is
``grad_i W_ij`` (m-3). Each function returns one pair's contribution.
"""

import taichi as ti


@ti.func
def density_rate(mass_j, v_ij, grad_w):
    """Continuity: ``m_j v_ij . grad_i W_ij`` (SCHEME.md eq. "continuity"), kg m-3 s-1."""
    return mass_j * v_ij.dot(grad_w)


MONAGHAN = 0
MULTIPHASE = 1
PRESSURE_GRADIENTS = {"monaghan": MONAGHAN, "multiphase": MULTIPHASE}


@ti.func
def pressure_term(p_i, volume_i, p_j, volume_j, form: ti.template()):
    """Pressure part of the momentum pair term, m5 kg-1 s-2, from pressures (Pa) and
    specific volumes ``1/rho`` (m3 kg-1): ``p_i/rho_i^2 + p_j/rho_j^2``
    (``MONAGHAN``, the paper's) or ``(p_i + p_j)/(rho_i rho_j)`` (``MULTIPHASE``,
    Colagrossi & Landrini 2003), which exerts no force from a uniform pressure
    across a density jump."""
    value = p_i * volume_i * volume_i + p_j * volume_j * volume_j
    if ti.static(form == MULTIPHASE):
        value = (p_i + p_j) * volume_i * volume_j
    return value


@ti.func
def artificial_viscosity(alpha, signal_speed, v_ij, r_ij, r, rho_mean):
    """Monaghan (2005) ``Pi_ij = -alpha v_sig (v_ij . r_ij) / (rho_bar |r_ij|)`` when
    approaching, else 0; same units as :func:`pressure_term`."""
    vr = v_ij.dot(r_ij)
    value = 0.0
    if vr < 0.0:
        value = -alpha * signal_speed * vr / (rho_mean * r)
    return value


@ti.func
def signal_velocity(c_i, c_j, v_ij, r_ij, r, relative: ti.template()):
    """``v_sig = (c_i + c_j)/2 [- v_ij . r_ij/|r_ij|]``, m s-1."""
    v_sig = 0.5 * (c_i + c_j)
    if ti.static(relative):
        v_sig -= ti.min(v_ij.dot(r_ij) / r, 0.0)
    return v_sig


@ti.func
def tensile_coefficient(p, rho, coefficient):
    """``R_k = coefficient |p_k| / rho_k^2`` where ``p_k < 0``, else 0 (Monaghan 2000)."""
    value = 0.0
    if p < 0.0:
        value = coefficient * (-p) / (rho * rho)
    return value


@ti.func
def tensile_term(r_i, r_j, w_ratio, exponent: ti.template()):
    """``(R_i + R_j) (W_ij / W(dp))^n``, same units as :func:`pressure_term`."""
    return (r_i + r_j) * ti.pow(w_ratio, exponent)


@ti.func
def xsph_correction(mass_j, rho_i, rho_j, v_i, v_j, w):
    """XSPH: ``(m_j / rho_bar_ij) (v_j - v_i) W_ij`` (times ``eps`` by the caller), m s-1."""
    return mass_j / (0.5 * (rho_i + rho_j)) * (v_j - v_i) * w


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


MAX_SHIFT = 0.1
"""Largest particle shift per step, in particle spacings *(choice)*."""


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
def shepard_weights(mass_j, rho_j, w):
    """Shepard numerator and denominator terms ``rho_j W V_j = m_j W``, ``W V_j``."""
    return mass_j * w, mass_j / rho_j * w
