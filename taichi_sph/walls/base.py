"""What every wall model shares: the tank's wall planes, a wall model's layout, and
:class:`WallParticles`, the fixed particles of one model sorted into the cells of the
grid geometry that the fluid's grid uses too (so one row loop serves both).

A wall model's particles join the fluid's pair passes row by row: for every grid row
within a fluid particle's support, the solver asks each wall for its
:meth:`WallParticles.add_force_in_row` (and, if the model joins the continuity
equation, :meth:`WallParticles.add_density_rate_in_row`), in a fixed order.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np
import taichi as ti

from ..neighbour_grid import GridGeometry, NeighbourGrid
from ..particles import FixedParticles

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


@ti.data_oriented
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
    def add_force_in_row(self, i, row, radius, acc):
        """``acc`` (m s-2) plus the force per unit mass of this row's wall particles on
        fluid particle ``i``."""
        raise NotImplementedError

    @ti.func
    def add_density_rate_in_row(self, i, row, radius, rate, concentration_gradient):
        """``rate`` (kg m-3 s-1) and the shifting ``concentration_gradient`` (m-1)
        plus this row's wall particles' share (models that join the continuity sum)."""
        raise NotImplementedError
