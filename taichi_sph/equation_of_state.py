"""Tait equation of state per phase (SCHEME.md 2, "Equation of state").

``p = B_k ((rho/rho0_k)^gamma - 1)``. The paper's: one ``B`` for both phases, so each
phase has its own reference sound speed ``c0_k = sqrt(gamma B / rho0_k)``. With
``equal_sound_speeds`` each phase has ``B_k = rho0_k c0^2 / gamma`` instead, one ``c0``
for both. Densities in kg m-3, pressures in Pa, speeds in m s-1.
"""

import numpy as np
import taichi as ti

from .kernel_launch import data_oriented


def reference_pressure(rest_density_heavy: float, sound_speed: float, gamma: float) -> float:
    """``B = rho0_heavy c0^2 / gamma``, Pa."""
    return rest_density_heavy * sound_speed**2 / gamma


@ti.func
def pressure(rho, rest_density, b, gamma):
    """Tait pressure, Pa."""
    return b * (ti.pow(rho / rest_density, gamma) - 1.0)


@ti.func
def sound_speed(rho, rest_density, b, gamma):
    """Local sound speed ``c = c0_k (rho/rho0_k)^((gamma-1)/2)``, m s-1."""
    c0 = ti.sqrt(gamma * b / rest_density)
    return c0 * ti.pow(rho / rest_density, 0.5 * (gamma - 1.0))


@ti.func
def density_from_pressure(p, rest_density, b, gamma):
    """Inverse Tait law: the density at pressure ``p``, kg m-3."""
    return rest_density * ti.pow(ti.max(1.0 + p / b, 0.0), 1.0 / gamma)


@ti.func
def density_jump(rho, p, b, gamma, dp):
    """Tait density change from ``(rho, p)`` under a pressure change ``dp``, kg m-3:
    ``rho ((1 + x)^(1/gamma) - 1)`` with ``x = dp / (b + p)``, to second order in ``x``
    (``x`` is below 0.003 over a kernel width with c0 = 10 v_max; relative error
    below ``x^2 / 3``) and without a power."""
    x = dp / (b + p)
    inv_gamma = 1.0 / gamma
    return rho * inv_gamma * x * (1.0 + 0.5 * (inv_gamma - 1.0) * x)


@ti.func
def compression_energy(rho, rest_density, b, gamma):
    """Tait compression energy per unit mass, ``e = int_{rho0}^{rho} p/rho'^2 drho' =
    (B/rho0) ((x^(gamma-1) - 1)/(gamma - 1) + 1/x - 1)`` with ``x = rho/rho0``: zero at
    rest density and positive either side, J kg-1."""
    x = rho / rest_density
    return b / rest_density * ((ti.pow(x, gamma - 1.0) - 1.0) / (gamma - 1.0) + 1.0 / x - 1.0)


def compression_energy_np(
    rho: np.ndarray, rest_density: np.ndarray, b: np.ndarray | float, gamma: float
) -> np.ndarray:
    """numpy twin of :func:`compression_energy`, J kg-1."""
    rest = np.asarray(rest_density, dtype=float)
    x = np.asarray(rho, dtype=float) / rest
    return np.asarray(b) / rest * ((x ** (gamma - 1.0) - 1.0) / (gamma - 1.0) + 1.0 / x - 1.0)


def density_jump_np(
    rho: np.ndarray, p: np.ndarray, b: float, gamma: float, dp: np.ndarray
) -> np.ndarray:
    """numpy twin of :func:`density_jump`, kg m-3."""
    x = np.asarray(dp) / (b + np.asarray(p))
    return np.asarray(rho) / gamma * x * (1.0 + 0.5 * (1.0 / gamma - 1.0) * x)


def pressure_np(rho: np.ndarray, rest_density: np.ndarray, b: float, gamma: float) -> np.ndarray:
    """numpy twin of :func:`pressure`, Pa."""
    return b * (np.power(np.asarray(rho) / rest_density, gamma) - 1.0)


def sound_speed_np(rho: np.ndarray, rest_density: np.ndarray, b: float, gamma: float) -> np.ndarray:
    """numpy twin of :func:`sound_speed`, m s-1."""
    c0 = np.sqrt(gamma * b / np.asarray(rest_density))
    return c0 * np.power(np.asarray(rho) / rest_density, 0.5 * (gamma - 1.0))


def density_from_pressure_np(
    p: np.ndarray, rest_density: np.ndarray, b: float, gamma: float
) -> np.ndarray:
    """Inverse of the Tait law: the density at pressure ``p``, kg m-3."""
    return np.asarray(rest_density) * np.power(1.0 + np.asarray(p) / b, 1.0 / gamma)


def reference_pressure_of_phase(
    reference_pressure: float, rest_density_heavy: float, equal_sound_speeds: bool, rest
):
    """``B_k`` of the phase of rest density ``rest`` (kg m-3; a number or an array):
    ``B`` itself, or ``B rho0_k / rho0_heavy`` with ``equal_sound_speeds``, Pa."""
    if equal_sound_speeds:
        return reference_pressure * rest / rest_density_heavy
    return reference_pressure


@data_oriented
class TaitEquationOfState:
    """The Tait law with the dense phase's reference pressure ``B`` (Pa), exponent
    ``gamma``, and either one ``B`` for both phases or one sound speed
    (``equal_sound_speeds``), for a particle of rest density ``rest`` (kg m-3)."""

    def __init__(
        self,
        reference_pressure: float,
        gamma: float,
        rest_density_heavy: float,
        equal_sound_speeds: bool,
    ) -> None:
        self.reference_pressure = reference_pressure
        self.gamma = gamma
        self.rest_density_heavy = rest_density_heavy
        self.equal_sound_speeds = equal_sound_speeds

    @ti.func
    def phase_reference_pressure(self, rest):
        """``B_k`` of the phase of rest density ``rest``, Pa."""
        b = self.reference_pressure
        if ti.static(self.equal_sound_speeds):
            b = self.reference_pressure * rest / self.rest_density_heavy
        return b

    @ti.func
    def pressure(self, rho, rest):
        """:func:`pressure`, Pa."""
        return pressure(rho, rest, self.phase_reference_pressure(rest), self.gamma)

    @ti.func
    def sound_speed(self, rho, rest):
        """:func:`sound_speed`, m s-1."""
        return sound_speed(rho, rest, self.phase_reference_pressure(rest), self.gamma)

    @ti.func
    def density(self, p, rest):
        """:func:`density_from_pressure`, kg m-3."""
        return density_from_pressure(p, rest, self.phase_reference_pressure(rest), self.gamma)

    @ti.func
    def density_jump(self, rho, rest, p, dp):
        """:func:`density_jump`, kg m-3."""
        return density_jump(rho, p, self.phase_reference_pressure(rest), self.gamma, dp)

    @ti.func
    def compression_energy(self, rho, rest):
        """:func:`compression_energy`, J kg-1."""
        return compression_energy(rho, rest, self.phase_reference_pressure(rest), self.gamma)

    @ti.func
    def reference_sound_speed(self, rest):
        """``c0_k = sqrt(gamma B_k / rho0_k)``, m s-1."""
        return ti.sqrt(self.gamma * self.phase_reference_pressure(rest) / rest)
