"""Pointwise updates of the Kajtar & Monaghan (2008) midpoint scheme (SCHEME.md 2,
"Time integration") and the Courant time step. ``dt`` in s."""

import math

import taichi as ti


@ti.func
def half_step_smoothing_length(h, dt, density_rate, rho):
    """``h^{n+1/2} = h^n (1 - dt/4 D^n / rho^n)``, m."""
    return h * (1.0 - 0.25 * dt * density_rate / rho)


@ti.func
def full_step_smoothing_length(h_half, dt, density_rate, rho_new):
    """``h^{n+1} = h^{n+1/2} / (1 + dt/4 D^{n+1} / rho^{n+1})``, m."""
    return h_half / (1.0 + 0.25 * dt * density_rate / rho_new)


@ti.func
def courant_time_step(h, c):
    """Courant limit of one particle, ``h / (2 c)``, s."""
    return h / (2.0 * c)


@ti.func
def force_time_step(h, acceleration_norm):
    """Force limit of one particle, ``sqrt(h / |F|)``, s (infinite when ``F = 0``)."""
    value = 1.0e30
    if acceleration_norm > 0.0:
        value = ti.sqrt(h / acceleration_norm)
    return value


def settling_damping(step: int, settle_steps: int, initial: float) -> float:
    """Share of velocity removed at settling step ``step``: ``initial`` at the start,
    falling to zero at the end on a half cosine, so the kinetic energy is
    removed gradually (SCHEME.md 2, "Start-up")."""
    if settle_steps <= 0:
        return 0.0
    return initial * 0.5 * (1.0 + math.cos(math.pi * step / settle_steps))
