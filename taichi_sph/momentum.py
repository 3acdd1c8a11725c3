"""Momentum equation (SCHEME.md 2): the pair terms as formulas (one ``@ti.func``
each) and as term objects that carry their coefficients.

``r_ij = x_i - x_j`` (m), ``v_ij = v_i - v_j`` (m s-1). A pair term has the units
m5 kg-1 s-2: times ``m_j grad_i W_ij`` it is an acceleration. The solver's force pass
sums ``-m_j (pressure + viscosity + tensile) F_ij r_ij`` over the neighbours.
"""

import taichi as ti

from .kernel_launch import data_oriented
from .smoothing_kernels import wendland_c2_pair


@ti.func
def monaghan_pressure_term(p_i, volume_i, p_j, volume_j):
    """``p_i/rho_i^2 + p_j/rho_j^2`` from pressures (Pa) and specific volumes ``1/rho``
    (m3 kg-1) (SCHEME.md "momentum")."""
    return p_i * volume_i * volume_i + p_j * volume_j * volume_j


@ti.func
def multiphase_pressure_term(p_i, volume_i, p_j, volume_j):
    """``(p_i + p_j)/(rho_i rho_j)`` (Colagrossi & Landrini 2003), which exerts no force
    from a uniform pressure across a density jump."""
    return (p_i + p_j) * volume_i * volume_j


@ti.func
def artificial_viscosity(alpha, signal_speed, v_ij, r_ij, r, rho_mean):
    """Monaghan (2005) ``Pi_ij = -alpha v_sig (v_ij . r_ij) / (rho_bar |r_ij|)`` when
    approaching, else 0 (SCHEME.md "artificial viscosity"): ``v_ij . r_ij`` capped at
    zero, with no branch. Whether a pair approaches is a coin toss once the flow is
    stirred; a branch there (or a select, which the compiler turns back into one around
    the division) was mispredicted so often that the force pass took 1.3-1.4 times as
    long late in a lock exchange (docs/performance.md, version 0.7.8)."""
    vr = ti.min(v_ij.dot(r_ij), 0.0)
    return -alpha * signal_speed * vr / (rho_mean * r)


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
    """``(R_i + R_j) (W_ij / W(dp))^n`` (Monaghan 2000)."""
    return (r_i + r_j) * ti.pow(w_ratio, exponent)


@data_oriented
class MonaghanPressure:
    """The paper's pressure pair term, :func:`monaghan_pressure_term`."""

    @ti.func
    def pair(self, p_i, volume_i, p_j, volume_j):
        return monaghan_pressure_term(p_i, volume_i, p_j, volume_j)


@data_oriented
class MultiphasePressure:
    """The multiphase pressure pair term, :func:`multiphase_pressure_term`."""

    @ti.func
    def pair(self, p_i, volume_i, p_j, volume_j):
        return multiphase_pressure_term(p_i, volume_i, p_j, volume_j)


PRESSURE_FORMS = {"monaghan": MonaghanPressure, "multiphase": MultiphasePressure}
"""Pressure pair terms by ``SchemeConfig.pressure_gradient``."""


@data_oriented
class MomentumPressure:
    """The pressure the momentum pair sums see, and the body force that goes with it.

    ``seen(p, z) = p + p_b`` and, with the hydrostatic split, less the light fluid's
    hydrostatic pressure ``rho1 g (H - z)``; the body force is then
    ``-g (1 - rho1/rho_i)`` instead of ``-g``: the momentum equation rewritten, not
    approximated (``-grad p / rho - g = -grad(p - p1) / rho - g (1 - rho1 / rho)``).
    """

    def __init__(
        self,
        background_pressure: float,
        split: bool,
        split_density: float,
        split_top: float,
        gravity: float,
    ) -> None:
        self.background_pressure = background_pressure
        self.split = split
        self.split_density = split_density
        self.split_top = split_top
        self.gravity = gravity

    @ti.func
    def seen(self, p, z):
        """The pressure ``p`` (Pa) of a particle at height ``z`` (m) as the pair sums see it."""
        value = p + self.background_pressure
        if ti.static(self.split):
            value -= self.split_density * self.gravity * (self.split_top - z)
        return value

    @ti.func
    def body_acceleration(self, rho_i):
        """Gravity on a particle of density ``rho_i``, m s-2 (``-g z^``, or its split form)."""
        acc = ti.Vector([0.0, -self.gravity])
        if ti.static(self.split):
            acc.y += self.gravity * self.split_density / rho_i
        return acc


@data_oriented
class ArtificialViscosity:
    """Monaghan's artificial viscosity with coefficient ``alpha`` (and, if ``relative``,
    the relative velocity in the signal speed)."""

    def __init__(self, alpha: float, relative: bool) -> None:
        self.alpha = alpha
        self.relative = relative

    @ti.func
    def signal_speed(self, c_i, c_j, v_ij, r_ij, r):
        """``v_sig`` of a pair (:func:`signal_velocity`), m s-1."""
        return signal_velocity(c_i, c_j, v_ij, r_ij, r, self.relative)

    @ti.func
    def pair(self, signal_speed, v_ij, r_ij, r, rho_mean):
        """``Pi_ij`` (:func:`artificial_viscosity`)."""
        return artificial_viscosity(self.alpha, signal_speed, v_ij, r_ij, r, rho_mean)


@data_oriented
class TensileCorrection:
    """Monaghan's (2000) tensile-instability correction where pressures are negative;
    ``active = False`` leaves it out of the force pass."""

    def __init__(self, active: bool, coefficient: float, exponent: int, spacing: float) -> None:
        self.active = active
        self.coefficient = coefficient
        self.exponent = exponent
        self.spacing = spacing

    @ti.func
    def particle_coefficient(self, p, rho):
        """``R_k`` of a particle (:func:`tensile_coefficient`)."""
        return tensile_coefficient(p, rho, self.coefficient)

    @ti.func
    def pair(self, r_i, r_j, w, inv_h):
        """The pair term ``(R_i + R_j) (W_ij / W(dp))^n`` for the pair's ``W`` and ``1/h``."""
        w_dp, _ = wendland_c2_pair(self.spacing, inv_h)
        return tensile_term(r_i, r_j, w / w_dp, self.exponent)
