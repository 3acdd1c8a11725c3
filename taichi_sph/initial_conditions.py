"""The initial particle layout of a run, as numpy arrays.

Fluid particles sit on a square lattice of spacing ``dp`` with cell centres at
``((i + 1/2) dp, (k + 1/2) dp)``, so the fluid fills ``[0, L] x [0, H]``. The case
(:mod:`taichi_sph.cases`) says which of them are dense; the wall model
(:mod:`taichi_sph.walls`) where the walls are and which fixed particles it needs.
A lock exchange's gate is a line of repulsive boundary particles at ``x = L/2``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import SimulationConfig
from .equation_of_state import density_from_pressure_np
from .parameters import Parameters, derive
from .particle_kinds import ParticleKind
from .walls import WALL_MODELS, TankWalls
from .walls.base import line_points


@dataclass(frozen=True)
class InitialState:
    """Particles at the start of settling. Lengths in m, densities in kg m-3,
    masses in kg m-1 (2D, per metre of width)."""

    position: np.ndarray
    phase: np.ndarray
    rest_density: np.ndarray
    density: np.ndarray
    mass: np.ndarray
    smoothing_length: np.ndarray
    repulsive_position: np.ndarray
    """Repulsive boundary particles: the repulsive model's lines and the gate, m."""
    is_gate: np.ndarray
    """Which repulsive particles make the gate (removed at ``t = 0``)."""
    wall_position: np.ndarray
    """The wall model's own fixed particles (dummy layers; none for repulsive walls), m."""
    tank_walls: TankWalls


def hydrostatic_pressure(
    z: np.ndarray,
    dense_depth: np.ndarray,
    top: float,
    rho_light: float,
    rho_dense: float,
    gravity: float,
) -> np.ndarray:
    """Weight of the two-layer column above height ``z``, Pa (zero at ``top``)."""
    light_above = np.clip(top - np.maximum(z, dense_depth), 0.0, None)
    dense_above = np.clip(dense_depth - z, 0.0, None)
    return gravity * (rho_light * light_above + rho_dense * dense_above)


def tait_hydrostatic_pressure(
    z: np.ndarray,
    dense_depth: np.ndarray,
    top: float,
    rest_light: float,
    rest_dense: float,
    gravity: float,
    b_light: float,
    b_dense: float,
    gamma: float,
) -> np.ndarray:
    """Weight of the two-layer column above height ``z`` with each layer's Tait density
    ``rho0 (1 + p/B)^(1/gamma)`` (its phase's ``B``, Pa), zero at ``top``, Pa: the exact
    solution of ``dp/dz = -rho(p) g``, ``(1 + p/B)^((gamma-1)/gamma)`` growing linearly
    with depth at the rate ``(gamma-1)/gamma rho0 g / B`` in each layer."""
    k = (gamma - 1.0) / gamma

    def below(p_start: np.ndarray, depth: np.ndarray, rest: float, b: float) -> np.ndarray:
        y = (1.0 + p_start / b) ** k + k * rest * gravity * depth / b
        return b * (y ** (1.0 / k) - 1.0)

    interface = np.minimum(dense_depth, top)
    p_light = below(
        np.zeros_like(z), np.clip(top - np.maximum(z, interface), 0.0, None), rest_light, b_light
    )
    p_interface = below(np.zeros_like(z), top - interface, rest_light, b_light)
    p_dense = below(p_interface, np.clip(interface - z, 0.0, None), rest_dense, b_dense)
    return np.where(z >= interface, p_light, p_dense)


def build_initial_state(
    config: SimulationConfig, parameters: Parameters | None = None
) -> InitialState:
    """Lay out fluid and wall particles for ``config`` (``parameters``: its
    :func:`~taichi_sph.parameters.derive`, computed if not given)."""
    parameters = parameters if parameters is not None else derive(config)
    case, scheme = config.case, config.scheme
    dp, nx, nz = case.particle_spacing, case.nx, case.nz

    i, k = np.meshgrid(np.arange(nx), np.arange(nz), indexing="xy")
    x = (i.ravel() + 0.5) * dp
    z = (k.ravel() + 0.5) * dp
    dense_depth = parameters.case.dense_layer_depth(x)
    dense = parameters.case.dense(z, dense_depth)
    phase = np.where(dense, ParticleKind.DENSE, ParticleKind.LIGHT).astype(np.int32)
    rest = np.where(phase == ParticleKind.DENSE, case.density_heavy, case.density_light)

    if scheme.hydrostatic_initial_density and scheme.balanced_start:
        p = tait_hydrostatic_pressure(
            z,
            dense_depth,
            nz * dp,
            case.density_light,
            case.density_heavy,
            case.gravity,
            parameters.reference_pressure_of(case.density_light),
            parameters.reference_pressure_of(case.density_heavy),
            scheme.eos_exponent,
        )
    else:
        p = hydrostatic_pressure(
            z, dense_depth, nz * dp, case.density_light, case.density_heavy, case.gravity
        )
    if scheme.hydrostatic_initial_density:
        density = density_from_pressure_np(
            p, rest, parameters.reference_pressure_of(rest), scheme.eos_exponent
        )
    else:
        density = rest.astype(float)
    mass = (density if scheme.balanced_start else rest) * dp * dp

    layout = WALL_MODELS[scheme.wall_model].layout(config, parameters)
    walls = layout.tank_walls
    if parameters.case.has_gate:
        gate = line_points(
            (0.5 * case.tank_length, walls.bed),
            (0.5 * case.tank_length, walls.top),
            parameters.boundary_spacing,
        )[1:-1]
    else:
        gate = np.zeros((0, 2))
    lines = layout.repulsive_lines
    return InitialState(
        position=np.stack([x, z], axis=1),
        phase=phase,
        rest_density=rest.astype(float),
        density=density,
        mass=mass.astype(float),
        smoothing_length=scheme.smoothing_length_factor * np.sqrt(mass / density),
        repulsive_position=np.concatenate([lines, gate]),
        is_gate=np.concatenate([np.zeros(len(lines), bool), np.ones(len(gate), bool)]),
        wall_position=layout.particles,
        tank_walls=walls,
    )
