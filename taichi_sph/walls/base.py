"""What every wall model shares: the tank's wall planes, a wall model's layout, and
:class:`WallParticles`, the fixed particles of one model sorted into the cells of the
grid geometry that the fluid's grid uses too (so one row loop serves both).

A wall model's particles join the fluid's pair passes: for a fluid particle near the
walls, the solver asks each wall model in turn for its :meth:`WallParticles.add_force`
(and, if the model joins the continuity equation,
:meth:`WallParticles.add_density_rate`).

Each fluid particle near the walls has a list of each model's particles within reach
(:meth:`WallParticles.list_within`, built with the fluid's neighbour lists and kept as
long as they are), which its pair sums loop over. The lists are kept in *slots*, one
for each fluid particle that the walls may be within reach of, handed out as the lists
are built. A model whose own state is a sum over the fluid (the dummy walls' pressure)
lists, the same way, the fluid particles within reach of each of its particles
(:meth:`WallParticles.list_fluid`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np
import taichi as ti

from ..kernel_launch import data_oriented
from ..neighbour_grid import PAIR_LANES, GridGeometry, NeighbourGrid
from ..particles import FixedParticles

PROBE_SPACING = 0.25
"""Spacing of the probes that bound how many wall particles a list must hold, in
particle spacings (:meth:`WallParticles.allocate_lists`)."""

if TYPE_CHECKING:
    from ..config import SimulationConfig
    from ..neighbour_grid import FluidNeighbourhood
    from ..parameters import Parameters
    from ..particles import FluidParticles
    from ..scheme import SchemeTerms


@dataclass(frozen=True)
class TankWalls:
    """Wall planes of the tank, m; ``lid`` is ``None`` for a free surface."""

    left: float
    right: float
    bed: float
    lid: float | None
    top: float
    """Highest boundary particle (the lid, or the top of the side walls)."""


@dataclass(frozen=True)
class WallLayout:
    """Where a wall model puts the walls: their planes, the lines of repulsive
    boundary particles it needs (m, shape (n, 2)) and its own fixed particles."""

    tank_walls: TankWalls
    repulsive_lines: np.ndarray
    particles: np.ndarray


def line_points(start: tuple[float, float], end: tuple[float, float], spacing: float) -> np.ndarray:
    """Points from ``start`` to ``end`` inclusive, as evenly as ``spacing`` allows."""
    length = float(np.hypot(end[0] - start[0], end[1] - start[1]))
    count = max(1, round(length / spacing))
    s = np.linspace(0.0, 1.0, count + 1)[:, None]
    return (1 - s) * np.asarray(start) + s * np.asarray(end)


@dataclass(frozen=True)
class WallContext:
    """What a wall model's pair sums read: the configuration (its own knobs), the fluid,
    its neighbourhood, the shared grid geometry, the scheme's terms and the derived
    parameters."""

    config: SimulationConfig
    fluid: FluidParticles
    neighbourhood: FluidNeighbourhood
    geometry: GridGeometry
    terms: SchemeTerms
    parameters: Parameters
    real: type


@data_oriented
class WallParticles:
    """Fixed particles of one wall model, kept in cell order in their own grid."""

    joins_continuity: ClassVar[bool] = False
    """The model's particles enter the continuity sum (and the shifting gradient)."""
    has_own_particles: ClassVar[bool] = True
    """False for a model whose particles are repulsive lines (they join the set that
    holds the gate)."""
    MODEL_FIELDS: ClassVar[tuple[str, ...]] = ()
    """:class:`~taichi_sph.config.SchemeConfig` fields that only this model reads."""

    def __init__(self, position: np.ndarray, context: WallContext) -> None:
        self.context = context
        self.fluid = context.fluid
        self.terms = context.terms
        self.particles = FixedParticles(len(position), context.real)
        self.grid = NeighbourGrid(context.geometry, len(position))
        self.load(position)
        self._most = ti.field(ti.i32, ())
        self.list_room = 0
        """Entries a list has room for (:meth:`allocate_lists`)."""
        self.listed: ti.Field | None = None
        self.listed_count: ti.Field | None = None

    def allocate_lists(self, slots: int, reach: float, cells: ti.Field) -> None:
        """Room for the lists of ``slots`` fluid particles in the grid cells marked in
        ``cells`` (1: marked), each for a reach of at most ``reach`` (m): as many entries
        as this model's particles within that reach of any point of those cells, and a
        spare one where the build of a full list writes its candidates.

        The most is bounded by counting them within ``reach + d`` of probes ``s`` apart
        over each marked cell: every point of a cell is within ``d = s / sqrt(2)`` of a
        probe, so a disc of radius ``reach`` around it lies in the probe's wider one.
        """
        g = self.grid.geometry
        spacing = PROBE_SPACING * self.context.parameters.particle_spacing
        self._probes = (math.ceil(g.cell_width / spacing), math.ceil(g.row_height / spacing))
        self._bound_radius = reach + spacing / math.sqrt(2.0)
        self._probed_cells = cells
        self._most_within()
        self.list_room = max(int(self._most[None]), 1)
        width = -(-(self.list_room + 1) // PAIR_LANES) * PAIR_LANES
        self.listed = ti.field(ti.i32, (max(slots, 1), width))
        """Slot ``s``'s list: ``listed[s, 0 .. listed_count[s] - 1]``, ascending, then
        spare entries up to a whole number of :data:`PAIR_LANES` blocks (as
        :attr:`NeighbourList.neighbours`: every entry holds a particle index)."""
        self.listed_count = ti.field(ti.i32, max(slots, 1))

    @ti.kernel
    def _most_within(self):
        # The most particles within `_bound_radius` of a probe of a marked cell (probes
        # on the cell's edges and corners included).
        g = self.grid.geometry
        radius = self._bound_radius
        across, up = ti.static(self._probes)
        self._most[None] = 0
        for c, a, b in ti.ndrange(g.n_cells, across + 1, up + 1):
            if self._probed_cells[c]:
                x = ti.Vector(
                    [
                        g.origin_x + (c % g.nx + a / across) * g.cell_width,
                        g.origin_z + (c // g.nx + b / up) * g.row_height,
                    ]
                )
                found = 0
                first_row, last_row = self.grid.rows_within(x, radius)
                for row in range(first_row, last_row + 1):
                    first, end = self.grid.slots_within(x, radius, row)
                    for w in range(first, end):
                        r = x - self.particles.position[w]
                        found += ti.cast(r.dot(r) < radius * radius, ti.i32)
                ti.atomic_max(self._most[None], found)

    @ti.func
    def list_within(self, slot, x, reach):
        """List in ``slot`` this model's particles within ``reach`` (m) of ``x``; returns
        how many there are (more than :attr:`list_room`: the list was cut short)."""
        found = self.grid.list_near(
            self.particles.position, x, reach, self.listed, slot, self.list_room
        )
        self.listed_count[slot] = ti.min(found, self.list_room)
        return found

    @ti.func
    def list_fluid(self, reach, short, mark):
        """After the fluid's lists (a parallel loop in the same kernel): list the fluid
        particles within ``reach`` (m) of each of the model's particles where those
        lists were built, and set ``short[None]`` to ``mark`` if one runs out of room;
        nothing for a model whose sums need no such lists."""

    @staticmethod
    def layout(config: SimulationConfig, parameters: Parameters) -> WallLayout:
        """Where the model puts the tank's walls and its particles."""
        raise NotImplementedError

    @property
    def n(self) -> int:
        """Particles now active."""
        return self.particles.n

    def load(self, position: np.ndarray) -> None:
        """Replace the particles by ``position`` (m, shape (n, 2)), sorted by cell."""
        self.particles.load(position)
        self.grid.sort(self.particles.position, self.particles.n, False)
        self.particles.reorder(self.grid.order, self.particles.n)
        self.grid.sort(self.particles.position, self.particles.n, True)

    def positions(self) -> np.ndarray:
        """Positions of the active particles (cell order), m, shape (n, 2)."""
        return self.particles.position.to_numpy()[: self.n]

    def prepare(self) -> None:
        """:meth:`prepare_pass` on its own (for tests)."""
        self._prepare()

    @ti.kernel
    def _prepare(self):
        self.prepare_pass(1)

    @ti.func
    def prepare_pass(self, live):
        """Update what the pair sums read from the fluid's current state (a parallel
        loop run in the force kernel, before the force pass, over no particle unless
        ``live`` is 1); nothing for a model without such state."""

    def remove_gate(self) -> None:
        """Remove the gate's particles, if this model holds them."""

    def state(self) -> dict[str, np.ndarray]:
        """What a restart needs beyond the configuration (see :meth:`restore`)."""
        return {}

    def restore(self, state: dict[str, np.ndarray]) -> None:
        """Continue from :meth:`state` of a wall of the same configuration."""

    @ti.func
    def add_force(self, i, slot, acc):
        """``acc`` (m s-2) plus the force per unit mass of the listed wall particles
        (``slot``'s list) on fluid particle ``i``."""
        raise NotImplementedError

    @ti.func
    def add_density_rate(self, i, slot, rate, concentration_gradient):
        """``rate`` (kg m-3 s-1) and the shifting ``concentration_gradient`` (m-1)
        plus the listed wall particles' share (models that join the continuity sum)."""
        raise NotImplementedError
