"""Uniform cell grid with a stable counting sort (SCHEME.md: no O(N^2) search).

Cells are at least one kernel support (``2 h_max``) wide, so every neighbour
of a particle lies in its own or the eight surrounding cells. After
:meth:`NeighbourGrid.sort`, ``order[k]`` is the previous index of the particle
that belongs in slot ``k``; once the owner has reordered its arrays with it,
the particles of cell ``c`` are the contiguous slots
``cell_start[c] .. cell_start[c + 1] - 1``. Cells are numbered row by row, so
the three cells of a row around a particle are one contiguous slot range.

The placement loop is serial, so the order within a cell (and every
neighbour sum) is the same on every run, whatever the thread count.
"""

import math

import taichi as ti


@ti.data_oriented
class NeighbourGrid:
    """Cell lists over the box ``origin .. origin + extent`` (m)."""

    def __init__(
        self,
        origin: tuple[float, float],
        extent: tuple[float, float],
        cell_size: float,
        capacity: int,
    ) -> None:
        self.origin_x, self.origin_z = float(origin[0]), float(origin[1])
        self.cell_size = float(cell_size)
        self.nx = max(1, math.ceil(extent[0] / cell_size))
        self.nz = max(1, math.ceil(extent[1] / cell_size))
        self.n_cells = self.nx * self.nz
        self.cell_start = ti.field(ti.i32, self.n_cells + 1)
        self.cell_fill = ti.field(ti.i32, self.n_cells)
        self.cell_of = ti.field(ti.i32, max(capacity, 1))
        self.order = ti.field(ti.i32, max(capacity, 1))

    @ti.func
    def cell_coordinates(self, x):
        """Integer cell of position ``x``, clamped into the grid."""
        origin = ti.Vector([self.origin_x, self.origin_z])
        c = ti.floor((x - origin) / self.cell_size, ti.i32)
        return ti.math.clamp(c, ti.Vector([0, 0]), ti.Vector([self.nx - 1, self.nz - 1]))

    @ti.func
    def row_range(self, c, dz):
        """Slots of the (up to) three cells in row ``c.y + dz`` around column ``c.x``.

        Returns ``(first, end)``; empty when the row lies outside the grid.
        """
        first, end = 0, 0
        row = c.y + dz
        if 0 <= row < self.nz:
            lo = ti.max(c.x - 1, 0)
            hi = ti.min(c.x + 1, self.nx - 1)
            first = self.cell_start[row * self.nx + lo]
            end = self.cell_start[row * self.nx + hi + 1]
        return first, end

    @ti.kernel
    def sort(self, position: ti.template(), n: ti.i32):
        """Counting sort of the first ``n`` particles by cell; fills ``order``."""
        for c in self.cell_fill:
            self.cell_fill[c] = 0
        for i in range(n):
            c = self.cell_coordinates(position[i])
            cell = c.y * self.nx + c.x
            self.cell_of[i] = cell
            ti.atomic_add(self.cell_fill[cell], 1)
        self.cell_start[0] = 0
        ti.loop_config(serialize=True)
        for c in range(self.n_cells):
            self.cell_start[c + 1] = self.cell_start[c] + self.cell_fill[c]
        for c in self.cell_fill:
            self.cell_fill[c] = 0
        ti.loop_config(serialize=True)
        for i in range(n):
            cell = self.cell_of[i]
            slot = self.cell_start[cell] + self.cell_fill[cell]
            self.cell_fill[cell] += 1
            self.order[slot] = i
