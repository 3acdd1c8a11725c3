"""Uniform cell grid with a stable counting sort (SCHEME.md: no O(N^2) search).

Cells are ``cell_width`` wide and ``row_height`` tall, numbered row by row, so
the cells of one row between two columns are one contiguous slot range. After
:meth:`NeighbourGrid.sort`, ``order[k]`` is the previous index of the particle
that belongs in slot ``k``; once the owner has reordered its arrays with it,
the particles of cell ``c`` are the contiguous slots
``cell_start[c] .. cell_start[c + 1] - 1``.

A query for the particles within ``radius`` of a point visits only the rows
that band of height ``2 radius`` touches and, in each row, only the columns
within the half-chord of the circle at that row's nearest edge: with cells
smaller than the radius, the candidates approach the circle's area instead of
the 3 x 3 block of radius-sized cells (about 38 instead of 107 candidates per
particle at ``h = 1.5 dp``, cells ``dp`` tall and ``dp/2`` wide). Particles
outside the grid sit in its edge cells, and the edge rows and columns reach to
infinity, so a query anywhere finds every particle within ``radius``.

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
        cell_width: float,
        row_height: float,
        capacity: int,
    ) -> None:
        self.origin_x, self.origin_z = float(origin[0]), float(origin[1])
        self.cell_width, self.row_height = float(cell_width), float(row_height)
        self.nx = max(1, math.ceil(extent[0] / cell_width))
        self.nz = max(1, math.ceil(extent[1] / row_height))
        self.n_cells = self.nx * self.nz
        self.cell_start = ti.field(ti.i32, self.n_cells + 1)
        self.cell_fill = ti.field(ti.i32, self.n_cells)
        self.cell_of = ti.field(ti.i32, max(capacity, 1))
        self.order = ti.field(ti.i32, max(capacity, 1))
        self.drift = ti.field(float, ())
        """Farthest any particle may have moved since the last sort, m (zeroed by
        :meth:`sort`, raised by whoever moves the particles): a query that must find
        everything within ``r`` of its point asks for ``r + drift``."""

    @ti.func
    def _column(self, x):
        c = ti.floor((x - self.origin_x) / self.cell_width, ti.i32)
        return ti.math.clamp(c, 0, self.nx - 1)

    @ti.func
    def _row(self, z):
        c = ti.floor((z - self.origin_z) / self.row_height, ti.i32)
        return ti.math.clamp(c, 0, self.nz - 1)

    @ti.func
    def rows_within(self, x, radius):
        """First and last row (inclusive) holding particles within ``radius`` of ``x``."""
        return self._row(x.y - radius), self._row(x.y + radius)

    @ti.func
    def slots_within(self, x, radius, row):
        """Slots ``(first, end)`` of the cells of ``row`` that can hold a particle
        within ``radius`` of ``x`` (the row's columns within the circle's half-chord)."""
        below = self.origin_z + row * self.row_height - x.y
        above = x.y - (self.origin_z + (row + 1) * self.row_height)
        gap = 0.0
        if row > 0:
            gap = ti.max(gap, below)
        if row < self.nz - 1:
            gap = ti.max(gap, above)
        reach = ti.sqrt(ti.max(radius * radius - gap * gap, 0.0))
        lo, hi = self._column(x.x - reach), self._column(x.x + reach)
        return self.cell_start[row * self.nx + lo], self.cell_start[row * self.nx + hi + 1]

    @ti.kernel
    def sort(self, position: ti.template(), n: ti.i32):
        """Counting sort of the first ``n`` particles by cell; fills ``order``."""
        self.drift[None] = 0.0
        for c in self.cell_fill:
            self.cell_fill[c] = 0
        for i in range(n):
            cell = self._row(position[i].y) * self.nx + self._column(position[i].x)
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
