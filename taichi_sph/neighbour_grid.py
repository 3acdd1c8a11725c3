"""Neighbour search (SCHEME.md: no O(N^2) search): a cell grid and neighbour lists.

:class:`NeighbourGrid` sorts particles into cells ``cell_width`` wide and
``row_height`` tall, numbered row by row, so the cells of one row between two
columns are one contiguous slot range. After :meth:`NeighbourGrid.sort`,
``order[k]`` is the previous index of the particle that belongs in slot ``k``;
once the owner has reordered its arrays with it, the particles of cell ``c`` are
the contiguous slots ``cell_start[c] .. cell_start[c + 1] - 1``. A query for the
particles within ``radius`` of a point visits only the rows that the band of
height ``2 radius`` touches and, in each row, only the columns within the
circle's half-chord at that row's nearest edge. Particles outside the grid sit
in its edge cells, and the edge rows and columns reach to infinity, so a query
anywhere finds every particle within ``radius``.

:class:`NeighbourList` keeps, per particle, the particles a grid query found
within a radius a little wider than the pair supports: the pair passes then
loop over a short list instead of walking the grid, which on the CPU is where
their time went (mispredicted branches on candidates outside the support).

The placement loop is serial, so the order within a cell (and every
neighbour sum) is the same on every run, whatever the thread count.
"""

import math

import taichi as ti

PAIR_LOOP_BLOCK = 256
"""Particles per parallel task in the loops over neighbours: small tasks let one
thread take over another's share when that thread wakes late (at 500 x 50 on 2
cores the force pass's 90th-percentile time fell from 3.4-4.8 ms to 2.6-3.1 ms,
its median from 2.55 to 2.5 ms)."""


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


@ti.data_oriented
class NeighbourList:
    """Per-particle lists of the particles within a radius, built from a sorted grid.

    Particle ``i``'s list is ``neighbours[i, 0 .. count[i] - 1]`` in ascending slot
    order. Built with a radius wider than the pair supports (a skin), one list serves
    until some particle may have moved half the skin: the owner rebuilds it then.
    The positions a list was built from are kept (``position``), so that a restarted
    run rebuilds the very same lists: compiled with fast math, a sum over a list may
    be regrouped by the compiler, and a list with one more (out-of-reach) entry can
    then round differently.
    """

    def __init__(self, n: int, capacity: int) -> None:
        self.n, self.capacity = n, capacity
        self.neighbours = ti.field(ti.i32, (max(n, 1), capacity))
        self.count = ti.field(ti.i32, max(n, 1))
        self.position = ti.Vector.field(2, float, max(n, 1))
        """Positions at the last build, m."""
        self.most = ti.field(ti.i32, ())
        """The longest list at the last build (may exceed ``capacity``: then the
        lists were cut short and must not be used)."""
        self.fullest = ti.field(ti.i32, ())
        """The first particle with the longest list."""

    def build(self, grid: NeighbourGrid, position, radius: float) -> None:
        """List, for every particle, the others within ``radius`` (m) of it now."""
        self._copy(position)
        self.rebuild(grid, radius)

    @ti.kernel
    def _copy(self, position: ti.template()):
        for i in range(self.n):
            self.position[i] = position[i]

    @ti.kernel
    def rebuild(self, grid: ti.template(), radius: float):
        """The lists of :meth:`build` again, from the positions it was given (the grid
        search widened by the grid's drift)."""
        self.most[None] = 0
        self.fullest[None] = self.n
        ti.loop_config(block_dim=PAIR_LOOP_BLOCK)
        for i in range(self.n):
            x_i = self.position[i]
            found = 0
            reach = radius + grid.drift[None]
            first_row, last_row = grid.rows_within(x_i, reach)
            for row in range(first_row, last_row + 1):
                first, end = grid.slots_within(x_i, reach, row)
                for j in range(first, end):
                    r_ij = x_i - self.position[j]
                    if j != i and r_ij.dot(r_ij) < radius * radius:
                        if found < self.capacity:
                            self.neighbours[i, found] = j
                        found += 1
            self.count[i] = found
            ti.atomic_max(self.most[None], found)
        for i in range(self.n):
            if self.count[i] == self.most[None]:
                ti.atomic_min(self.fullest[None], i)
