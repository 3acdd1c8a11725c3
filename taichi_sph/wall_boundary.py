"""Wall models: the paper's repulsive boundary particles and dummy wall particles.

**Repulsive** (Monaghan & Kajtar 2009, SCHEME.md 2, "Boundary").

A boundary particle ``b`` pushes fluid particle ``i`` along ``r_ib``:

    f_ib = (K / beta) * (r_ib / |r_ib|^2) * Wb(|r_ib| / h) * 2 m_b / (m_i + m_b)

(``"inverse-distance"`` form) or with ``r_ib / (|r_ib| (|r_ib| - db))``
(``"gap-corrected"``), ``Wb`` the 1D Wendland quintic.

**Dummy** (Adami, Hu & Adams 2012, their eq. 27 with a fixed wall ``a_w = 0``).
Wall particle ``w`` takes the pressure the fluid around it implies,

    p_w = sum_f (p_f + rho_f g (z_f - z_w)) W_wf / sum_f W_wf,

and enters the continuity and pressure sums of fluid particle ``i`` as a
particle of ``i``'s phase at rest (``v_w = 0``) with mass ``m_w = rho0_i dp^2``
and density ``rho_w = rho0_i (1 + p_w/B)^(1/gamma)``, so a particle beside a
wall sees a whole kernel and feels the full pressure gradient along the wall.
"""

import taichi as ti

from .smoothing_kernels import boundary_quintic

INVERSE_DISTANCE = 0
GAP_CORRECTED = 1
FORCE_FORMS = {"inverse-distance": INVERSE_DISTANCE, "gap-corrected": GAP_CORRECTED}


@ti.func
def boundary_force(
    r_ib, r, h, stiffness_over_beta, w0, mass_i, mass_b, spacing, form: ti.template()
):
    """Acceleration of fluid particle ``i`` from boundary particle ``b``, m s-2.

    ``stiffness_over_beta`` is ``K/beta`` (m2 s-2), ``spacing`` the boundary
    spacing ``db`` (m), ``h`` the fluid particle's smoothing length (m).
    """
    mass_factor = 2.0 * mass_b / (mass_i + mass_b)
    distance_factor = 1.0 / (r * r)
    if ti.static(form == GAP_CORRECTED):
        distance_factor = 1.0 / (r * ti.max(r - spacing, 0.01 * spacing))
    return stiffness_over_beta * distance_factor * boundary_quintic(r / h, w0) * mass_factor * r_ib


@ti.func
def dummy_pressure_weights(p_f, rho_f, gravity, height_above_wall, w):
    """Fluid particle ``f``'s share of the numerator and denominator of ``p_w``:
    ``(p_f + rho_f g (z_f - z_w)) W_wf`` (Pa m-2) and ``W_wf`` (m-2)."""
    return (p_f + rho_f * gravity * height_above_wall) * w, w
