"""Diagnostics: small pure functions of numpy particle arrays (no Taichi).

Everything is O(N): particles are binned with ``np.bincount``. Volumes are
``V = m / rho`` (m2 per metre of width); thicknesses are volume per column
width. Lengths in m, pressures in Pa, energies in J m-1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .equation_of_state import compression_energy_np
from .smoothing_kernels import wendland_c2_np

FRONT_THRESHOLD = 0.5
"""A column belongs to a current when its layer is at least this many particle
spacings thick (half a particle's volume over a column one spacing wide)."""

FIT_WINDOW = (1.0, 4.0)
"""Front speeds are fitted while the front is between these multiples of ``H``
from the gate (the constant-speed slumping phase)."""

FRONT_COMMENT = (
    "Columns one particle spacing wide are scanned from the gate outwards; the "
    "dense front is the outer edge of the last column, contiguous with the gate, "
    f"whose dense layer is at least {FRONT_THRESHOLD} particle spacings thick "
    "(volume per column width); the light front likewise where the light layer "
    "exceeds its initial thickness by that much. Distance from the gate."
)
DEPTH_COMMENT = (
    "Mean thickness of the current (dense layer for 'dense', light layer in excess "
    "of its initial thickness for 'light') over the columns between 25 % and 75 % "
    "of the way from the gate to the front; NaN while the front is within 2 "
    "particle spacings of the gate."
)
SPEED_COMMENT = (
    "Least-squares slope of front_position against time over the outputs where the "
    f"front lies between {FIT_WINDOW[0]:g} H and {FIT_WINDOW[1]:g} H from the gate; "
    "NaN with fewer than 3 such outputs."
)


@dataclass(frozen=True)
class Geometry:
    """What the diagnostics need to know of the case (m)."""

    tank_length: float
    tank_depth: float
    lock_depth: float
    particle_spacing: float
    gravity: float

    @property
    def gate(self) -> float:
        """Gate position ``L/2``, m."""
        return 0.5 * self.tank_length


def profile_edges(length: float, depth: float, bin_size: float) -> tuple[np.ndarray, np.ndarray]:
    """Edges of the fixed profile grid over ``[0, L] x [0, H]``, m."""
    nx = max(1, round(length / bin_size))
    nz = max(1, round(depth / bin_size))
    return np.linspace(0.0, length, nx + 1), np.linspace(0.0, depth, nz + 1)


def centres(edges: np.ndarray) -> np.ndarray:
    """Bin centres of monotonic ``edges``."""
    return 0.5 * (edges[1:] + edges[:-1])


def _bin_index(values: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bin of each value and a mask of those inside ``edges``."""
    index = np.searchsorted(edges, values, side="right") - 1
    inside = (index >= 0) & (index < len(edges) - 1)
    return index, inside


def column_sum(x: np.ndarray, weight: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Sum of ``weight`` over the particles in each column of ``edges``."""
    index, inside = _bin_index(x, edges)
    return np.bincount(index[inside], weights=weight[inside], minlength=len(edges) - 1)


def layer_thickness(
    x: np.ndarray, volume: np.ndarray, selected: np.ndarray, edges: np.ndarray
) -> np.ndarray:
    """Thickness of the ``selected`` particles in each column: volume / width, m."""
    return column_sum(x, np.where(selected, volume, 0.0), edges) / np.diff(edges)


def _front_columns(geometry: Geometry, side: int) -> np.ndarray:
    """Edges of columns one spacing wide from the gate to the wall on ``side`` (+1/-1)."""
    count = round(geometry.gate / geometry.particle_spacing)
    return geometry.gate + side * geometry.particle_spacing * np.arange(count + 1)


def _contiguous_extent(flags: np.ndarray) -> int:
    """Number of leading True values."""
    misses = np.flatnonzero(~flags)
    return int(misses[0]) if misses.size else int(flags.size)


def fronts_and_depths(
    x: np.ndarray, volume: np.ndarray, dense: np.ndarray, geometry: Geometry
) -> tuple[tuple[float, float], tuple[float, float]]:
    """``((dense_front, light_front), (dense_depth, light_depth))``, m.

    Definitions: :data:`FRONT_COMMENT` and :data:`DEPTH_COMMENT`.
    """
    dp = geometry.particle_spacing
    threshold = FRONT_THRESHOLD * dp
    right = _front_columns(geometry, +1)
    left = _front_columns(geometry, -1)[::-1]
    dense_right = layer_thickness(x, volume, dense, right)
    light_left = layer_thickness(x, volume, ~dense, left)[::-1]
    initial_light = geometry.tank_depth - geometry.lock_depth
    light_excess = light_left - initial_light
    fronts, depths = [], []
    for thickness in (dense_right, light_excess):
        columns = _contiguous_extent(thickness >= threshold)
        front = columns * dp
        fronts.append(front)
        if columns >= 2:
            lo, hi = round(0.25 * columns), max(round(0.75 * columns), round(0.25 * columns) + 1)
            depths.append(float(np.mean(thickness[lo:hi])))
        else:
            depths.append(float("nan"))
    return (fronts[0], fronts[1]), (depths[0], depths[1])


PROFILE_COMMENT = (
    "SPH interpolation at the cell centre x: sum_j q_j V_j W(|x - x_j|, h_j) / "
    "sum_j V_j W(|x - x_j|, h_j) over the fluid particles j (Wendland C2, V = m/rho, "
    "h_j the particle's smoothing length; Shepard-normalised, so a uniform field is "
    "reproduced exactly); NaN where no particle is within 2 h_j of the centre"
)
"""How the gridded profiles (pressure, dense fraction) are made from the particles."""


def kernel_profiles(
    x: np.ndarray,
    z: np.ndarray,
    volume: np.ndarray,
    dense: np.ndarray,
    pressure: np.ndarray,
    smoothing_length: np.ndarray,
    x_centres: np.ndarray,
    z_centres: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Pressure (Pa) and dense volume fraction at the centres of a uniform profile grid,
    shape (nz, nx), interpolated with the SPH kernel (:data:`PROFILE_COMMENT`)."""
    nx, nz = len(x_centres), len(z_centres)
    dx = float(x_centres[1] - x_centres[0]) if nx > 1 else 1.0
    dz = float(z_centres[1] - z_centres[0]) if nz > 1 else 1.0
    h = np.broadcast_to(np.asarray(smoothing_length, dtype=float), x.shape)
    reach = 2.0 * float(h.max()) if h.size else 0.0
    # each particle's nodes: the rows within reach of its nearest row at once, the
    # columns within reach of its nearest column one at a time
    near_i = np.rint((x - x_centres[0]) / dx).astype(int)
    near_k = np.rint((z - z_centres[0]) / dz).astype(int)
    k = near_k[:, None] + np.arange(-int(np.ceil(reach / dz)), int(np.ceil(reach / dz)) + 1)
    k_on_grid = (k >= 0) & (k < nz)
    z_offset = z[:, None] - z_centres[np.clip(k, 0, nz - 1)]
    weight = np.zeros(nx * nz)
    pressure_sum = np.zeros(nx * nz)
    dense_sum = np.zeros(nx * nz)
    dense_volume = np.where(dense, volume, 0.0)
    for di in range(-int(np.ceil(reach / dx)), int(np.ceil(reach / dx)) + 1):
        i = near_i + di
        on_grid = k_on_grid & ((i >= 0) & (i < nx))[:, None]
        particle = np.nonzero(on_grid)[0]
        x_offset = x - x_centres[np.clip(i, 0, nx - 1)]
        r = np.hypot(x_offset[:, None], z_offset)[on_grid]
        w = wendland_c2_np(r, h[particle])
        node = (k * nx + i[:, None])[on_grid]
        weight += np.bincount(node, weights=volume[particle] * w, minlength=nx * nz)
        pressure_sum += np.bincount(
            node, weights=pressure[particle] * volume[particle] * w, minlength=nx * nz
        )
        dense_sum += np.bincount(node, weights=dense_volume[particle] * w, minlength=nx * nz)
    reached = weight > 0
    safe = np.where(reached, weight, 1.0)
    mean_p = np.where(reached, pressure_sum / safe, np.nan)
    fraction = np.where(reached, dense_sum / safe, np.nan)
    return mean_p.reshape(nz, nx), fraction.reshape(nz, nx)


BED_LAYER = 2.0
"""Bed pressure uses particles within this many spacings of the bed (z = 0)."""


def bed_pressure(
    x: np.ndarray,
    z: np.ndarray,
    density: np.ndarray,
    pressure: np.ndarray,
    x_edges: np.ndarray,
    geometry: Geometry,
) -> np.ndarray:
    """Pressure on the bed ``z = 0`` per column, Pa: the mean over particles within
    :data:`BED_LAYER` spacings of the bed of ``p + rho g z`` (each particle's
    pressure carried hydrostatically down to the bed). NaN where none."""
    near = z < BED_LAYER * geometry.particle_spacing
    carried = pressure + density * geometry.gravity * z
    total = column_sum(x[near], carried[near], x_edges)
    count = column_sum(x[near], np.ones(int(near.sum())), x_edges)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def kinetic_energy(mass: np.ndarray, u: np.ndarray, w: np.ndarray) -> float:
    """``sum m |v|^2 / 2``, J m-1."""
    return float(0.5 * np.sum(mass * (u * u + w * w)))


def potential_energy(mass: np.ndarray, z: np.ndarray, gravity: float) -> float:
    """``sum m g z`` above the bed ``z = 0``, J m-1."""
    return float(gravity * np.sum(mass * z))


def compression_energy(
    mass: np.ndarray,
    density: np.ndarray,
    rest_density: np.ndarray,
    reference_pressure: np.ndarray | float,
    gamma: float,
) -> float:
    """``sum m e(rho)``, the Tait compression energy of the particles (each with its
    phase's ``B``, Pa), J m-1."""
    e = compression_energy_np(density, rest_density, reference_pressure, gamma)
    return float(np.sum(np.asarray(mass, dtype=float) * e))


def buoyancy_energy(
    mass: np.ndarray, z: np.ndarray, dense: np.ndarray, density_ratio: float, gravity: float
) -> float:
    """``sum (1 - s) m g z`` over the dense particles, J m-1 (``s = rho1/rho2``).

    The potential energy of the dense fluid's weight in excess of the light fluid
    it displaces: the energy a lock exchange can release. Unlike
    :func:`potential_energy` it leaves out the weight of the whole column (40 times
    the buoyancy at s = 0.976), whose settling by a thirtieth of a spacing lowers
    the potential energy by more than the release (README, "What is measured").
    """
    return float((1.0 - density_ratio) * gravity * np.sum(mass[dense] * z[dense]))


def reduced_gravity_of_columns(density: np.ndarray, dense: np.ndarray) -> float:
    """``g'/g = (rho_d - rho_l) / rho_d`` of the mean densities of the dense
    (``dense``) and the light particles (1): the buoyancy a lock's columns carry,
    ``1 - s`` for incompressible fluids."""
    heavy, light = np.mean(density[dense]), np.mean(density[~dense])
    return float((heavy - light) / heavy)


def kinetic_over_released(kinetic: np.ndarray, buoyancy: np.ndarray) -> np.ndarray:
    """Kinetic energy over the buoyancy energy released since the first output.

    1 for a current that loses no energy (Benjamin's), under 1 where energy is
    dissipated, over 1 where the scheme makes kinetic energy of its own (noise).
    NaN where nothing has been released yet.
    """
    kinetic, buoyancy = np.asarray(kinetic, dtype=float), np.asarray(buoyancy, dtype=float)
    released = buoyancy[0] - buoyancy
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(released > 0, kinetic / released, np.nan)


def front_speed(time: np.ndarray, front: np.ndarray, tank_depth: float) -> float:
    """Fitted front speed, m s-1 (definition: :data:`SPEED_COMMENT`)."""
    lo, hi = FIT_WINDOW[0] * tank_depth, FIT_WINDOW[1] * tank_depth
    window = np.isfinite(front) & (front >= lo) & (front <= hi)
    if window.sum() < 3:
        return float("nan")
    slope, _ = np.polyfit(time[window], front[window], 1)
    return float(slope)


INTERFACE_COLUMN_WIDTH = 0.02
"""Target width of the columns of :func:`interface_departure`, m."""


def interface_columns(tank_length: float, particle_spacing: float) -> np.ndarray:
    """Edges of columns a whole number of particle spacings wide, as near
    :data:`INTERFACE_COLUMN_WIDTH` as that allows, across ``[0, tank_length]`` (m).

    Whole particle columns per column, so a flat lattice reads as flat (the fixed
    1 cm profile columns hold one or two particle columns in turn at dp = 6.7 mm).
    """
    width = particle_spacing * max(1, round(INTERFACE_COLUMN_WIDTH / particle_spacing))
    count = max(1, round(tank_length / width))
    return np.minimum(width * np.arange(count + 1), tank_length)


def interface_departure(
    x: np.ndarray,
    z: np.ndarray,
    volume: np.ndarray,
    dense: np.ndarray,
    interface: float,
    x_edges: np.ndarray,
) -> tuple[float, float]:
    """Static two-layer test: RMS departure of the dense-layer thickness from the
    initial flat interface (m) on the columns ``x_edges`` (use
    :func:`interface_columns`), and the share of fluid particles on the wrong side
    of it (1)."""
    thickness = layer_thickness(x, volume, dense, x_edges)
    rms = float(np.sqrt(np.mean((thickness - interface) ** 2)))
    crossed = np.count_nonzero(dense & (z > interface)) + np.count_nonzero(~dense & (z < interface))
    return rms, crossed / max(len(z), 1)
