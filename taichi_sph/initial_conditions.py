"""Case geometry: the initial particle layout of each case, as numpy arrays.

Fluid particles sit on a square lattice of spacing ``dp`` with cell centres at
``((i + 1/2) dp, (k + 1/2) dp)``, so the fluid fills ``[0, L] x [0, H]``. The
repulsive outer wall lines sit ``wall_gap * dp`` outside the outermost rows
(the paper's lattice: half a spacing, i.e. on ``x = 0, L`` and ``z = 0, H``).
Dummy walls (``wall_model = "dummy"``) continue the fluid lattice outside the
wall planes ``x = 0, L``, ``z = 0`` (and ``z = H`` under a lid) for as many
layers as the kernel support needs. The gate is always a line of repulsive
boundary particles at ``x = L/2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from .config import SimulationConfig
from .equation_of_state import density_from_pressure_np, reference_pressure


class Phase(IntEnum):
    """Particle kinds, as stored in ``particle_phase``."""

    LIGHT = 0
    DENSE = 1
    BOUNDARY = 2


@dataclass(frozen=True)
class Walls:
    """Wall lines of the tank, m; ``lid`` is ``None`` for a free surface."""

    left: float
    right: float
    bed: float
    lid: float | None
    top: float
    """Highest boundary particle (the lid, or the top of the side walls)."""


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
    boundary_position: np.ndarray
    boundary_is_gate: np.ndarray
    boundary_mass: float
    wall_position: np.ndarray
    """Dummy wall particles (empty for repulsive walls), m, shape (n, 2)."""
    walls: Walls
    reference_pressure: float
    sound_speed: float
    """Reference sound speed of the dense phase, ``c0 = factor * v_max``, m s-1."""


def dense_layer_depth(config: SimulationConfig, x: np.ndarray) -> np.ndarray:
    """Initial thickness of the dense layer in the column at ``x``, m."""
    case = config.case
    if case.name == "tank":
        return np.full_like(x, case.nz * case.particle_spacing)
    if case.name == "static":
        return np.full_like(x, (case.nz // 2) * case.particle_spacing)
    return np.where(x < 0.5 * case.tank_length, case.lock_depth, 0.0)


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


def _line(start: tuple[float, float], end: tuple[float, float], spacing: float) -> np.ndarray:
    """Points from ``start`` to ``end`` inclusive, as evenly as ``spacing`` allows."""
    length = float(np.hypot(end[0] - start[0], end[1] - start[1]))
    count = max(1, round(length / spacing))
    s = np.linspace(0.0, 1.0, count + 1)[:, None]
    return (1 - s) * np.asarray(start) + s * np.asarray(end)


SMOOTHING_LENGTH_HEADROOM = 1.15
"""Neighbour cells are ``2 h0 * headroom`` wide; a run fails if any ``h`` grows past it."""


def dummy_wall_layers(config: SimulationConfig) -> int:
    """Layers of dummy particles that cover the kernel support ``2 h`` for every
    ``h`` the neighbour cells allow (``h <= headroom * eta * dp``)."""
    return math.ceil(2.0 * SMOOTHING_LENGTH_HEADROOM * config.scheme.smoothing_length_factor)


def dummy_wall_particles(config: SimulationConfig, layers: int) -> np.ndarray:
    """Lattice sites within ``layers`` spacings outside the tank's walls, m.

    The side walls rise to the lid (closing the corners), or to ``1.5 H`` for a
    free surface.
    """
    case = config.case
    dp, nx, nz = case.particle_spacing, case.nx, case.nz
    top_rows = nz + layers if case.lid else math.ceil(1.5 * nz)
    i, k = np.meshgrid(np.arange(-layers, nx + layers), np.arange(-layers, top_rows))
    i, k = i.ravel(), k.ravel()
    outside = (i < 0) | (i >= nx) | (k < 0) | (k >= nz if case.lid else False)
    return np.stack([(i[outside] + 0.5) * dp, (k[outside] + 0.5) * dp], axis=1)


def build_initial_state(config: SimulationConfig) -> InitialState:
    """Lay out fluid and boundary particles for ``config.case``."""
    case, scheme = config.case, config.scheme
    dp, nx, nz = case.particle_spacing, case.nx, case.nz
    length, depth = case.tank_length, case.tank_depth

    i, k = np.meshgrid(np.arange(nx), np.arange(nz), indexing="xy")
    x = (i.ravel() + 0.5) * dp
    z = (k.ravel() + 0.5) * dp
    dense_depth = dense_layer_depth(config, x)
    phase = np.where(z < dense_depth, Phase.DENSE, Phase.LIGHT).astype(np.int32)
    if case.name == "tank":
        phase[:] = Phase.DENSE
    rest = np.where(phase == Phase.DENSE, case.density_heavy, case.density_light)

    sound_speed = scheme.sound_speed_factor * case.max_speed
    b = reference_pressure(case.density_heavy, sound_speed, scheme.eos_exponent)
    if scheme.hydrostatic_initial_density:
        p = hydrostatic_pressure(
            z, dense_depth, nz * dp, case.density_light, case.density_heavy, case.gravity
        )
        density = density_from_pressure_np(p, rest, b, scheme.eos_exponent)
    else:
        density = rest.astype(float)
    mass = rest * dp * dp

    dummy = scheme.wall_model == "dummy"
    offset = 0.0 if dummy else (scheme.wall_gap - 0.5) * dp
    left, right, bed = -offset, length + offset, -offset
    lid = depth + offset if case.lid else None
    top = lid if lid is not None else 1.5 * depth
    db = dp / scheme.boundary_beta
    if dummy:
        outer = np.zeros((0, 2))
        wall_position = dummy_wall_particles(config, dummy_wall_layers(config))
    else:
        walls = [
            _line((left, bed), (right, bed), db),
            _line((left, bed), (left, top), db)[1:],
            _line((right, bed), (right, top), db)[1:],
        ]
        if lid is not None:
            walls[1] = walls[1][:-1]
            walls[2] = walls[2][:-1]
            walls.append(_line((left, lid), (right, lid), db))
        outer = np.concatenate(walls)
        wall_position = np.zeros((0, 2))
    if case.name == "lock-exchange":
        gate = _line((0.5 * length, bed), (0.5 * length, top), db)[1:-1]
    else:
        gate = np.zeros((0, 2))
    boundary = np.concatenate([outer, gate])
    is_gate = np.concatenate([np.zeros(len(outer), bool), np.ones(len(gate), bool)])

    return InitialState(
        position=np.stack([x, z], axis=1),
        phase=phase,
        rest_density=rest.astype(float),
        density=density,
        mass=mass.astype(float),
        smoothing_length=scheme.smoothing_length_factor * np.sqrt(mass / density),
        boundary_position=boundary,
        boundary_is_gate=is_gate,
        boundary_mass=case.density_heavy * dp * dp,
        wall_position=wall_position,
        walls=Walls(left=left, right=right, bed=bed, lid=lid, top=top),
        reference_pressure=b,
        sound_speed=sound_speed,
    )
