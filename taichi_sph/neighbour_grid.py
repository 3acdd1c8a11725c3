"""Neighbour search (SCHEME.md: no O(N^2) search): a cell grid and neighbour lists.

:class:`GridGeometry` divides a box into cells ``cell_width`` wide and
``row_height`` tall, numbered row by row; every grid of a run (the fluid's and each
wall model's) shares one geometry, so one loop over rows serves them all.
:class:`NeighbourGrid` sorts particles into those cells, so the cells of one row between two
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

:class:`FluidNeighbourhood` owns the fluid's grid and lists: when to re-sort, how far
the particles have drifted since, and the widest smoothing length.

Within a cell the particles keep their slot order, so the order (and every
neighbour sum) is the same on every run, whatever the thread count. In the time loop
the sort has no serial loop over particles or cells (a GPU runs it in parallel): a
cell gathers its particles from the previous sort's cells around it. The serial
placement, the reference, runs for a new set of particles and if some particle
crossed more than one cell since the last sort.
"""

import math

import numpy as np
import taichi as ti

from .kernel_launch import Launcher, data_oriented
from .runtime import on_cpu, serial_loops

PAIR_LOOP_BLOCK = 256
"""Particles per parallel task in the loops over neighbours: small tasks let one
thread take over another's share when that thread wakes late (at 500 x 50 on 2
cores the force pass's 90th-percentile time fell from 3.4-4.8 ms to 2.6-3.1 ms,
its median from 2.55 to 2.5 ms)."""


PAIR_LANES = 8
"""Neighbours taken at a time by a pair loop on the CPU (:func:`pair_lanes`): the
lanes of one 8-wide vector of f32. A loop over a whole list is compiled 16 pairs at a
time with its last ``count mod 16`` pairs in scalar code, about five times as costly
a pair (docs/performance.md, version 0.8.2); a loop over blocks of 8 listed slots,
the slots past ``count`` masked, with one accumulator per lane summed after the list,
is compiled with no scalar tail."""


def pair_lanes() -> int:
    """:data:`PAIR_LANES` on the CPU, 1 on a GPU (where a thread works alone through its
    list, and masked slots would be wasted); read as a kernel compiles."""
    return PAIR_LANES if on_cpu() else 1


ROWS_PER_SUPPORT = 1
COLUMNS_PER_SUPPORT = 2
"""Neighbour cells are as tall as the support ``2 h0`` and half as wide (measured
at 500 x 50: finer rows were slower, despite fewer candidates)."""
LIST_SKIN = 0.1
"""Neighbour lists reach this many particle spacings beyond the widest pair support
on each side; they are rebuilt (and the particles re-sorted) once particles may have
moved that far. A wider skin rebuilds less often but sums more pairs that fall
outside their support (which add exactly zero)."""
LIST_ROOM = 2.0
"""Room in each neighbour list, as a multiple of the particles a uniform lattice puts
within the list radius at the largest allowed smoothing length."""
SEARCH_MARGIN = 1.0e-4
"""Relative widening of the neighbour search radius, against round-off in cell indices."""


@data_oriented
class GridGeometry:
    """Cells over the box ``origin .. origin + extent`` (m), numbered row by row."""

    def __init__(
        self,
        origin: tuple[float, float],
        extent: tuple[float, float],
        cell_width: float,
        row_height: float,
    ) -> None:
        self.origin_x, self.origin_z = float(origin[0]), float(origin[1])
        self.cell_width, self.row_height = float(cell_width), float(row_height)
        self.nx = max(1, math.ceil(extent[0] / cell_width))
        self.nz = max(1, math.ceil(extent[1] / row_height))
        self.n_cells = self.nx * self.nz

    @classmethod
    def around(cls, points: np.ndarray, margin: float, smoothing_length: float) -> "GridGeometry":
        """Cells sized for the support ``2 h`` (:data:`COLUMNS_PER_SUPPORT`,
        :data:`ROWS_PER_SUPPORT`) over the box holding ``points`` (m, shape (n, 2))
        widened by ``margin`` (m) on every side."""
        low = points.min(axis=0) - margin
        high = points.max(axis=0) + margin
        support = 2.0 * smoothing_length
        return cls(
            tuple(low), tuple(high - low), support / COLUMNS_PER_SUPPORT, support / ROWS_PER_SUPPORT
        )

    @ti.func
    def column(self, x):
        """Column of the cell holding horizontal position ``x`` (clamped to the grid)."""
        c = ti.floor((x - self.origin_x) / self.cell_width, ti.i32)
        return ti.math.clamp(c, 0, self.nx - 1)

    @ti.func
    def row(self, z):
        """Row of the cell holding height ``z`` (clamped to the grid)."""
        c = ti.floor((z - self.origin_z) / self.row_height, ti.i32)
        return ti.math.clamp(c, 0, self.nz - 1)

    @ti.func
    def rows_within(self, x, radius):
        """First and last row (inclusive) holding points within ``radius`` of ``x``."""
        return self.row(x.y - radius), self.row(x.y + radius)

    @ti.func
    def cell_holding(self, x):
        """The cell holding ``x``, or -1 outside the grid's box."""
        col = ti.floor((x.x - self.origin_x) / self.cell_width, ti.i32)
        row = ti.floor((x.y - self.origin_z) / self.row_height, ti.i32)
        cell = -1
        if 0 <= col < self.nx and 0 <= row < self.nz:
            cell = row * self.nx + col
        return cell

    @ti.func
    def columns_within(self, x, radius, row):
        """First and last column (inclusive) of ``row`` that can hold a point within
        ``radius`` of ``x`` (the columns within the circle's half-chord)."""
        below = self.origin_z + row * self.row_height - x.y
        above = x.y - (self.origin_z + (row + 1) * self.row_height)
        gap = 0.0
        if row > 0:
            gap = ti.max(gap, below)
        if row < self.nz - 1:
            gap = ti.max(gap, above)
        reach = ti.sqrt(ti.max(radius * radius - gap * gap, 0.0))
        return self.column(x.x - reach), self.column(x.x + reach)


@data_oriented
class NeighbourGrid:
    """Cell lists of up to ``capacity`` particles over the cells of ``geometry``."""

    def __init__(self, geometry: GridGeometry, capacity: int) -> None:
        self.geometry = geometry
        n_cells = geometry.n_cells
        self.cell_start = ti.field(ti.i32, n_cells + 1)
        self.cell_fill = ti.field(ti.i32, n_cells)
        self.cell_of = ti.field(ti.i32, max(capacity, 1))
        self.order = ti.field(ti.i32, max(capacity, 1))
        self.previous_start = ti.field(ti.i32, n_cells + 1)
        self.previous_cell = ti.field(ti.i32, max(capacity, 1))
        self.row_total = ti.field(ti.i32, geometry.nz)
        self.row_start = ti.field(ti.i32, geometry.nz)
        self.jumped = ti.field(ti.i32, ())
        """1 if the last sort placed the particles serially (see :meth:`sort`)."""
        self.drift = ti.field(float, ())
        """Farthest any particle may have moved since the last sort, m (zeroed by
        :meth:`sort`, raised by whoever moves the particles): a query that must find
        everything within ``r`` of its point asks for ``r + drift``."""

    @ti.func
    def rows_within(self, x, radius):
        """First and last row (inclusive) holding particles within ``radius`` of ``x``."""
        return self.geometry.rows_within(x, radius)

    @ti.func
    def slots_within(self, x, radius, row):
        """Slots ``(first, end)`` of the cells of ``row`` that can hold a particle
        within ``radius`` of ``x`` (the row's columns within the circle's half-chord)."""
        lo, hi = self.geometry.columns_within(x, radius, row)
        nx = self.geometry.nx
        return self.cell_start[row * nx + lo], self.cell_start[row * nx + hi + 1]

    @ti.func
    def list_near(self, position, x, reach, listed, entry_row, room):
        """List in row ``entry_row`` of ``listed`` the particles of this grid (at
        ``position``) within ``reach`` (m) of ``x``, ascending, in at most ``room``
        entries and a spare one; returns how many there are (more than ``room``: the
        list was cut short). Every candidate is written where the next entry goes and
        only those within are counted: no branch on the test (as
        :meth:`NeighbourList.list_one`)."""
        found = 0
        first_row, last_row = self.rows_within(x, reach)
        for row in range(first_row, last_row + 1):
            first, end = self.slots_within(x, reach, row)
            for k in range(first, end):
                r = x - position[k]
                listed[entry_row, ti.min(found, room)] = k
                found += ti.cast(r.dot(r) < reach * reach, ti.i32)
        return found

    @ti.kernel
    def sort(self, position: ti.template(), n: ti.i32, moved: ti.i32):
        """Sort the first ``n`` particles by cell, and within a cell by index; fills
        ``order`` and ``cell_start``.

        ``moved``: the particles are those of the previous sort, in the order it gave
        them, moved since. Then the placement is parallel over cells (a cell's
        particles can only have come from the cells around it, visited in slot
        order), unless some particle crossed more than one cell: then, and for a
        new set of particles, the serial placement runs (the reference order).
        """
        self.place(position, n, moved)

    @ti.func
    def place(self, position: ti.template(), n, moved):
        """The loops of :meth:`sort`, for a kernel that does more."""
        self.drift[None] = 0.0
        self.jumped[None] = 1 - moved
        ti.loop_config(serialize=ti.static(serial_loops()))
        for c in range(self.geometry.n_cells):
            self.previous_start[c] = self.cell_start[c]
            self.cell_fill[c] = 0
            if moved:
                for k in range(self.cell_start[c], self.cell_start[c + 1]):
                    self.previous_cell[k] = c
        self.previous_start[self.geometry.n_cells] = n
        ti.loop_config(serialize=ti.static(serial_loops()))
        for i in range(n):
            x_i = position[i]
            cell = self.geometry.row(x_i.y) * self.geometry.nx + self.geometry.column(x_i.x)
            self.cell_of[i] = cell
            ti.atomic_add(self.cell_fill[cell], 1)
            if moved and not self.adjacent(cell, self.previous_cell[i]):
                ti.atomic_max(self.jumped[None], 1)
        self._scan_rows(n)
        nx = self.geometry.nx
        ti.loop_config(serialize=ti.static(serial_loops()))
        for c in range(self.geometry.n_cells):
            start = self.cell_start[c] + self.row_start[c // nx]
            self.cell_start[c] = start
            if not self.jumped[None]:
                self._place_from_around(c, start)
        if self.jumped[None]:
            for c in range(self.geometry.n_cells):
                self.cell_fill[c] = 0
            for i in range(n):  # serial: slots ascending within each cell
                cell = self.cell_of[i]
                slot = self.cell_start[cell] + self.cell_fill[cell]
                self.cell_fill[cell] += 1
                self.order[slot] = i

    @ti.func
    def adjacent(self, cell, other):
        """True if ``cell`` is ``other`` or one of its eight neighbours."""
        nx = self.geometry.nx
        return ti.abs(cell // nx - other // nx) <= 1 and ti.abs(cell % nx - other % nx) <= 1

    @ti.func
    def _scan_rows(self, n):
        # cell_start = the exclusive prefix sum of cell_fill within each row (parallel
        # over rows), and row_start that of the rows' totals (rows are few: one serial
        # loop on the CPU, where a parallel one costs more to hand out; parallel on a
        # GPU, where one thread would add up the rows below every row); the placement
        # loop adds the two, so no serial loop over cells.
        nx, nz = self.geometry.nx, self.geometry.nz
        ti.loop_config(serialize=ti.static(serial_loops()))
        for row in range(nz):
            total = 0
            for column in range(nx):
                self.cell_start[row * nx + column] = total
                total += self.cell_fill[row * nx + column]
            self.row_total[row] = total
        ti.loop_config(serialize=ti.static(on_cpu()))
        for row in range(nz):
            start = 0
            for below in range(row):
                start += self.row_total[below]
            self.row_start[row] = start
        self.cell_start[self.geometry.n_cells] = n

    @ti.func
    def _place_from_around(self, c, start):
        # The particles now in cell c (its first slot: start), in slot order, from the
        # previous sort's cells around it: one contiguous slot range per row, rows
        # ascending.
        nx, nz = self.geometry.nx, self.geometry.nz
        row, column = c // nx, c % nx
        lo, hi = ti.max(column - 1, 0), ti.min(column + 1, nx - 1)
        placed = start
        for near in range(ti.max(row - 1, 0), ti.min(row + 1, nz - 1) + 1):
            for k in range(
                self.previous_start[near * nx + lo], self.previous_start[near * nx + hi + 1]
            ):
                if self.cell_of[k] == c:
                    self.order[placed] = k
                    placed += 1


@data_oriented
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

    def __init__(self, n: int, capacity: int, layout: str = "rows") -> None:
        self.n, self.capacity = n, capacity
        order = {"rows": "ij", "columns": "ji"}[layout]
        width = -(-(capacity + 1) // PAIR_LANES) * PAIR_LANES
        self.neighbours = ti.field(ti.i32, (max(n, 1), width), order=order)
        """Row ``i``: particle ``i``'s list, then at least one spare column where the
        build of a full list writes the candidates after it, as many as make the row a
        whole number of :data:`PAIR_LANES` blocks (a pair loop reads the slots past
        the list's end, and masks them). Every slot holds a particle index. In memory
        (``layout``, the same lists): row by row (``"rows"``), or column by column
        (``"columns"``)."""
        self.count = ti.field(ti.i32, max(n, 1))
        self.position = ti.Vector.field(2, float, max(n, 1))
        """Positions at the last build, m."""
        self.most = ti.field(ti.i32, ())
        """The longest list at the last build (may exceed ``capacity``: then the
        lists were cut short and must not be used)."""

    def build(self, grid: NeighbourGrid, position, radius: float) -> None:
        """List, for every particle, the others within ``radius`` (m) of it now."""
        self._copy(position)
        self.rebuild(grid, radius)

    @ti.kernel
    def _copy(self, position: ti.template()):
        ti.loop_config(serialize=ti.static(serial_loops()))
        for i in range(self.n):
            self.position[i] = position[i]

    @ti.kernel
    def rebuild(self, grid: ti.template(), radius: float):
        """The lists of :meth:`build` again, from the positions it was given (the grid
        search widened by the grid's drift)."""
        self.list_within(grid, radius)

    @ti.func
    def list_within(self, grid: ti.template(), radius):
        """The loop of :meth:`rebuild`, for a kernel that does more."""
        self.most[None] = 0
        ti.loop_config(serialize=ti.static(serial_loops()), block_dim=PAIR_LOOP_BLOCK)
        for i in range(self.n):
            self.list_one(grid, radius, i)

    @ti.func
    def list_one(self, grid: ti.template(), radius, i):
        """Particle ``i``'s list (in a loop over the particles, after ``most`` was
        zeroed)."""
        x_i = self.position[i]
        found = 0
        reach = radius + grid.drift[None]
        first_row, last_row = grid.rows_within(x_i, reach)
        # Every candidate is written where the next entry goes, and the count raised only
        # for those within the radius: no branch on the test, which is as good as random
        # once the flow has stirred the lattice (the branch then took up to twice as long).
        for row in range(first_row, last_row + 1):
            first, end = grid.slots_within(x_i, reach, row)
            for j in range(first, end):
                r_ij = x_i - self.position[j]
                self.neighbours[i, ti.min(found, self.capacity)] = j
                within = ti.cast(r_ij.dot(r_ij) < radius * radius, ti.i32)
                found += within * ti.cast(j != i, ti.i32)
        self.count[i] = found
        if found > self.most[None]:  # rarely: the shared maximum is seldom written
            ti.atomic_max(self.most[None], found)


@data_oriented
class FluidNeighbourhood:
    """The fluid particles' grid and neighbour lists, how far the particles have moved
    since the last sort (``grid.drift``) and the widest smoothing length (``widest_h``),
    which together say when the lists must be rebuilt."""

    def __init__(
        self, fluid, geometry: GridGeometry, parameters, real: type, layout: str = "rows"
    ) -> None:
        self.fluid = fluid
        self.geometry = geometry
        self.grid = NeighbourGrid(geometry, fluid.n)
        self.smoothing_length = parameters.smoothing_length
        dp = parameters.particle_spacing
        self.skin = LIST_SKIN * dp
        self._sorted = False
        """True once the particles are in the order of a sort (``grid.cell_start``)."""
        widest = 2.0 * (parameters.max_smoothing_length + self.skin) / dp
        self.lists = NeighbourList(fluid.n, math.ceil(LIST_ROOM * math.pi * widest**2), layout)
        self.widest_list_reach = self.list_radius_for(parameters.max_smoothing_length) + self.skin
        """:meth:`list_reach` of lists built while every smoothing length is at most the
        largest allowed, m."""
        self.widest_h = ti.field(real, ())
        """Largest smoothing length of any particle (at least ``h0``), m."""
        self._sort_test = ti.field(ti.f64, 2)
        """``2 (1 + SEARCH_MARGIN)`` and the list radius (m), in double precision, for
        :meth:`decide_sort` on the device."""
        self._sort_test[0] = 2.0 * (1.0 + SEARCH_MARGIN)
        self.list_radius = 0.0
        self.sort_due = ti.field(ti.i32, ())
        """1 once :meth:`decide_sort` found that the lists must be rebuilt."""
        self._launcher: Launcher | None = None
        """The re-sort's kernel with its ``then`` fixed (made by the first re-sort)."""
        self.ran_short = False
        """True if some list ran out of room at the last :meth:`sort`."""

    @ti.func
    def restart_widest(self):
        """Start a new maximum of the smoothing lengths, from ``h0``."""
        self.widest_h[None] = self.smoothing_length

    @ti.func
    def widen(self, h):
        """Note a particle's smoothing length ``h`` (m) in the maximum."""
        ti.atomic_max(self.widest_h[None], h)

    @ti.func
    def displace(self, i, shift):
        """Move particle ``i`` by ``shift`` (m), and track how far any particle may be
        from where the sort saw it."""
        self.fluid.position[i] += shift
        moved = self.fluid.displacement[i] + shift.norm()
        self.fluid.displacement[i] = moved
        ti.atomic_max(self.grid.drift[None], moved)

    @property
    def widest_smoothing_length(self) -> float:
        """The widest smoothing length now, m."""
        return float(self.widest_h[None])

    @property
    def list_radius(self) -> float:
        """Radius of the neighbour lists at their last build, m (kept on the device for
        :meth:`decide_sort`)."""
        return float(self._sort_test[1])

    @list_radius.setter
    def list_radius(self, radius: float) -> None:
        self._sort_test[1] = radius

    def list_radius_for(self, widest_h: float) -> float:
        """Radius of lists built while the widest smoothing length is ``widest_h``: the
        widest support and the skin on each side, m."""
        return 2.0 * ((1.0 + SEARCH_MARGIN) * widest_h + self.skin)

    @ti.func
    def list_reach(self):
        """The list radius plus a skin, m: a query from where the lists were built that
        reaches every place a pair support can cover until the lists fall due."""
        return ti.cast(self._sort_test[1] + self.skin, self.widest_h.dtype)

    @ti.func
    def decide_sort(self):
        """Set ``sort_due`` once a pair within its support might be missing from the
        lists: when the widest support plus twice the drift since the sort outgrow
        the list radius (two particles may each have moved by the drift). Evaluated
        in double precision, as the host did."""
        support = self._sort_test[0] * ti.cast(self.widest_h[None], ti.f64)
        drift = ti.cast(self.grid.drift[None], ti.f64)
        self.sort_due[None] = ti.cast(support + 2 * drift > self._sort_test[1], ti.i32)

    @ti.kernel
    def _decide_sort(self):
        self.decide_sort()

    def needs_sort(self) -> bool:
        """What the last :meth:`decide_sort` found (one number read back)."""
        return bool(self.sort_due[None])

    def sort(self, then: object) -> None:
        """Sort the particles into their cells (reordering every carried field) and list
        every particle's neighbours within the widest support plus the skin; in the
        same loop, ``then.after_listing(i)`` for each particle ``i`` once its list is
        built, after ``then.before_listing()`` and before ``then.after_lists()``
        (``@ti.func``: the solver's). Sets :attr:`ran_short` to whether some list, of
        these or of ``then.lists_short()``, ran out of room."""
        launcher = self._launcher = Launcher.kept(self._launcher, self, "_sort_and_list", then)
        short = launcher(int(self._sorted), self.list_radius_for(self.widest_h[None]))
        self.ran_short = bool(short)
        self._sorted = True

    @ti.kernel
    def _sort_and_list(self, then: ti.template(), moved: ti.i32, radius: ti.f64) -> ti.i32:
        # one launch (each costs about 90 us more than a loop on the project's VM), and
        # few loops (each costs 40-90 us to hand out on two threads; docs/performance.md,
        # versions 0.7.2, 0.7.4 and 0.7.5); returns 1 if a list ran out of room, so that
        # a re-sort reads back one number
        self.grid.place(self.fluid.position, self.fluid.n, moved)
        self.fluid.gather(self.grid.order)
        ti.loop_config(serialize=ti.static(serial_loops()))
        for k in range(self.fluid.n):
            self.fluid.put_back(k)
            self.fluid.displacement[k] = 0.0
            self.lists.position[k] = self.fluid.position[k]
        self._sort_test[1] = radius
        self.sort_due[None] = 0
        self.lists.most[None] = 0
        then.before_listing()
        listed = ti.cast(radius, self.widest_h.dtype)
        ti.loop_config(serialize=ti.static(serial_loops()), block_dim=PAIR_LOOP_BLOCK)
        for i in range(self.fluid.n):
            self.lists.list_one(self.grid, listed, i)
            then.after_listing(i)
        then.after_lists()
        short = then.lists_short()
        if self.lists.most[None] > self.lists.capacity:
            short = 1
        return short

    def longest_list(self) -> int:
        """Entries of the longest list at the last build (beyond the room: cut short)."""
        return int(self.lists.most[None])

    def counts_by_particle(self) -> np.ndarray:
        """Neighbours listed for each particle, in initial particle order."""
        counts = np.zeros(self.fluid.n, dtype=np.int64)
        counts[self.fluid.particle_id.to_numpy()] = self.lists.count.to_numpy()
        return counts

    def state(self) -> dict[str, np.ndarray]:
        """Cell starts, list positions and the search scalars (checkpoint keys
        ``cell_start``, ``list_position``, ``search``)."""
        return {
            "cell_start": self.grid.cell_start.to_numpy(),
            "list_position": self.lists.position.to_numpy(),
            "search": np.array(
                [self.widest_h[None], self.grid.drift[None], self.list_radius], dtype=np.float64
            ),
        }

    def restore(self, state: dict[str, np.ndarray]) -> None:
        """Continue from :meth:`state`: the very lists that were in use are rebuilt."""
        self.grid.cell_start.from_numpy(state["cell_start"])
        self._sorted = True
        widest, drift, self.list_radius = (float(v) for v in state["search"])
        self.widest_h[None], self.grid.drift[None] = widest, drift
        self._decide_sort()
        self.lists.position.from_numpy(state["list_position"])
        self.lists.rebuild(self.grid, self.list_radius)
