"""The cell grid finds exactly the brute-force neighbours, before and after reordering,
for cells smaller than the search radius, after the particles drift, and on any
cloud of particles (hypothesis)."""

import numpy as np
import pytest
import taichi as ti
from hypothesis import given, settings
from hypothesis import strategies as st

from taichi_sph import runtime
from taichi_sph.config import RuntimeConfig
from taichi_sph.neighbour_grid import GridGeometry, NeighbourGrid, NeighbourList

RADIUS = 0.03


def brute_force(points: np.ndarray) -> list[set[int]]:
    d = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=-1)
    return [
        set(np.flatnonzero((row < RADIUS) & (np.arange(len(row)) != i))) for i, row in enumerate(d)
    ]


@pytest.mark.parametrize(
    "cell",
    [
        (RADIUS, RADIUS),
        (RADIUS / 2, RADIUS),
        (RADIUS / 6, RADIUS / 3),
        (0.7 * RADIUS, 0.4 * RADIUS),
    ],
)
def test_grid_equals_brute_force_on_random_particles(taichi_f64, cell):
    rng = np.random.default_rng(7)
    n = 600
    points = rng.uniform([-0.05, -0.02], [0.35, 0.13], size=(n, 2))
    points[:40] = points[0] + rng.normal(scale=0.002, size=(40, 2))  # a dense clump
    position = ti.Vector.field(2, ti.f64, n)
    ids = ti.field(ti.i32, n)
    position.from_numpy(points)
    ids.from_numpy(np.arange(n, dtype=np.int32))
    grid = NeighbourGrid(GridGeometry((-0.06, -0.03), (0.42, 0.17), *cell), n)
    max_neighbours = 128
    found = ti.field(ti.i32, (n, max_neighbours))
    count = ti.field(ti.i32, n)

    @ti.kernel
    def gather(indirect: ti.i32):
        for i in range(n):
            count[i] = 0
            first_row, last_row = grid.rows_within(position[i], RADIUS)
            for row in range(first_row, last_row + 1):
                first, end = grid.slots_within(position[i], RADIUS, row)
                for k in range(first, end):
                    j = k
                    if indirect:
                        j = grid.order[k]
                    if j != i and (position[i] - position[j]).norm() < RADIUS:
                        found[ids[i], count[i]] = ids[j]
                        count[i] += 1

    @ti.kernel
    def reorder():
        for k in range(n):
            scratch_p[k] = position[grid.order[k]]
            scratch_i[k] = ids[grid.order[k]]
        for k in range(n):
            position[k] = scratch_p[k]
            ids[k] = scratch_i[k]

    scratch_p = ti.Vector.field(2, ti.f64, n)
    scratch_i = ti.field(ti.i32, n)
    expected = brute_force(points)
    assert max(len(s) for s in expected) < max_neighbours

    grid.sort(position, n, False)
    gather(1)
    neighbours = found.to_numpy()
    counts = count.to_numpy()
    ordered_ids = ids.to_numpy()
    got = {int(ordered_ids[i]): set(neighbours[int(ordered_ids[i]), : counts[i]]) for i in range(n)}
    assert [got[i] for i in range(n)] == expected

    reorder()
    grid.sort(position, n, True)
    assert np.array_equal(grid.order.to_numpy(), np.arange(n)), "sorted input stays in place"
    gather(0)
    neighbours = found.to_numpy()
    counts = count.to_numpy()
    ordered_ids = ids.to_numpy()
    got = {int(ordered_ids[i]): set(neighbours[int(ordered_ids[i]), : counts[i]]) for i in range(n)}
    assert [got[i] for i in range(n)] == expected
    # after reordering, every cell's particles are contiguous and in cell order
    cells = np.floor((position.to_numpy() - (-0.06, -0.03)) / cell)
    flat = cells[:, 1] * grid.geometry.nx + cells[:, 0]
    assert np.all(np.diff(flat) >= 0)


CAPACITY = 120


@pytest.fixture(scope="module")
def cloud_grid():
    """One grid and fields for up to CAPACITY particles, reused by every example."""
    runtime.init(RuntimeConfig(precision="f64"))
    position = ti.Vector.field(2, ti.f64, CAPACITY)
    found = ti.field(ti.i32, (CAPACITY, CAPACITY))
    count = ti.field(ti.i32, CAPACITY)
    grid = NeighbourGrid(
        GridGeometry((-0.06, -0.03), (0.42, 0.17), RADIUS / 2, RADIUS / 3), CAPACITY
    )

    @ti.kernel
    def gather(n: ti.i32):
        # Slot k holds input particle grid.order[k]; neighbours recorded by input index.
        for k in range(n):
            i = grid.order[k]
            count[i] = 0
            first_row, last_row = grid.rows_within(position[i], RADIUS)
            for row in range(first_row, last_row + 1):
                first, end = grid.slots_within(position[i], RADIUS, row)
                for slot in range(first, end):
                    j = grid.order[slot]
                    if j != i and (position[i] - position[j]).norm() < RADIUS:
                        found[i, count[i]] = j
                        count[i] += 1

    return position, found, count, grid, gather


coordinates = st.tuples(
    st.floats(-0.1, 0.4, allow_nan=False), st.floats(-0.06, 0.18, allow_nan=False)
)
clouds = st.lists(coordinates, min_size=1, max_size=CAPACITY // 2).flatmap(
    lambda points: st.lists(st.sampled_from(points), max_size=CAPACITY // 2).map(
        lambda repeats: points + repeats  # coincident particles too
    )
)


@settings(max_examples=40, deadline=None)
@given(points=clouds)
def test_grid_equals_brute_force_on_any_particle_cloud(cloud_grid, points):
    # Particles anywhere, outside the grid (clamped to its edge cells) and on top
    # of each other: the grid finds exactly the pairs closer than RADIUS. Pairs
    # within 1e-12 m of RADIUS may go either way (round-off).
    position, found, count, grid, gather = cloud_grid
    n = len(points)
    padded = np.zeros((CAPACITY, 2))
    padded[:n] = points
    position.from_numpy(padded)
    grid.sort(position, n, False)
    gather(n)
    counts, neighbours = count.to_numpy(), found.to_numpy()
    xy = np.asarray(points)
    distance = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=-1)
    for i in range(n):
        got = set(neighbours[i, : counts[i]].tolist())
        assert len(got) == counts[i], "a neighbour found twice"
        others = np.arange(n) != i
        sure = set(np.flatnonzero(others & (distance[i] < RADIUS - 1e-12)).tolist())
        maybe = set(np.flatnonzero(others & (np.abs(distance[i] - RADIUS) <= 1e-12)).tolist())
        assert sure <= got <= sure | maybe, i


def test_a_search_widened_by_the_drift_finds_the_neighbours_of_moved_particles(taichi_f64):
    # Sorted, then every particle moved by up to DRIFT: a search of RADIUS + DRIFT from
    # the new positions finds every pair now closer than RADIUS (and the plain search
    # misses some, so the test can fail).
    rng = np.random.default_rng(11)
    n, drift = 500, 0.4 * RADIUS
    before = rng.uniform([-0.05, -0.02], [0.35, 0.13], size=(n, 2))
    angle = rng.uniform(0, 2 * np.pi, n)
    after = before + drift * rng.uniform(0, 1, n)[:, None] * np.c_[np.cos(angle), np.sin(angle)]
    position = ti.Vector.field(2, ti.f64, n)
    grid = NeighbourGrid(GridGeometry((-0.06, -0.03), (0.42, 0.17), RADIUS / 2, RADIUS / 3), n)
    count = ti.field(ti.i32, n)

    @ti.kernel
    def count_neighbours(widening: ti.f64):
        for i in range(n):
            count[i] = 0
            radius = RADIUS + widening
            first_row, last_row = grid.rows_within(position[i], radius)
            for row in range(first_row, last_row + 1):
                first, end = grid.slots_within(position[i], radius, row)
                for j in range(first, end):
                    if j != i and (position[i] - position[j]).norm() < RADIUS:
                        count[i] += 1

    position.from_numpy(before)
    grid.sort(position, n, False)
    order = grid.order.to_numpy()
    position.from_numpy(after[order])
    distance = np.linalg.norm(after[:, None] - after[None, :], axis=-1)
    expected = ((distance < RADIUS).sum(axis=1) - 1)[order]
    count_neighbours(drift)
    assert np.array_equal(count.to_numpy(), expected)
    count_neighbours(0.0)
    assert (count.to_numpy() < expected).any()


@pytest.mark.parametrize("layout", ["rows", "columns"])
def test_neighbour_lists_hold_exactly_the_pairs_in_reach_in_slot_order(taichi_f64, layout):
    # Lists built from a grid whose particles drifted since the sort: each list holds
    # exactly the others within the radius now, in ascending slot order (so a sum over
    # a list adds its terms in the order of a grid walk); a list too long for its room
    # reports its true length. Either memory layout holds the same lists.
    rng = np.random.default_rng(5)
    n, drift = 400, 0.3 * RADIUS
    points = rng.uniform([-0.05, -0.02], [0.35, 0.13], size=(n, 2))
    position = ti.Vector.field(2, ti.f64, n)
    grid = NeighbourGrid(GridGeometry((-0.06, -0.03), (0.42, 0.17), RADIUS / 2, RADIUS), n)
    position.from_numpy(points)
    grid.sort(position, n, False)
    sorted_points = points[grid.order.to_numpy()]
    moved = sorted_points + rng.uniform(-drift, drift, size=(n, 2)) / np.sqrt(2)
    position.from_numpy(moved)
    grid.drift[None] = drift
    distance = np.linalg.norm(moved[:, None] - moved[None, :], axis=-1)
    expected = [
        np.flatnonzero((row < RADIUS) & (np.arange(n) != i)) for i, row in enumerate(distance)
    ]
    room = max(len(e) for e in expected)

    lists = NeighbourList(n, room, layout)
    lists.build(grid, position, RADIUS)
    counts, table = lists.count.to_numpy(), lists.neighbours.to_numpy()
    for i in range(n):
        assert np.array_equal(table[i, : counts[i]], expected[i]), i
    assert lists.most[None] == room

    short = NeighbourList(n, room - 1, layout)
    short.build(grid, position, RADIUS)
    assert short.most[None] == room
    assert np.array_equal(short.count.to_numpy(), counts)


@pytest.fixture(scope="module")
def sort_grid():
    """A grid (cells RADIUS / 2 wide, RADIUS / 3 tall) and positions for CAPACITY."""
    runtime.init(RuntimeConfig(precision="f64"))
    cell = (RADIUS / 2, RADIUS / 3)
    position = ti.Vector.field(2, ti.f64, CAPACITY)
    return position, NeighbourGrid(GridGeometry((-0.06, -0.03), (0.42, 0.17), *cell), CAPACITY)


def stable_cell_order(grid: NeighbourGrid, n: int) -> np.ndarray:
    """The reference order: slots by cell, ascending slot within a cell."""
    return np.argsort(grid.cell_of.to_numpy()[:n], kind="stable")


@settings(max_examples=60, deadline=None)
@given(points=clouds, seed=st.integers(0, 2**32 - 1), reach=st.sampled_from([0.3, 0.99, 2.5]))
def test_the_parallel_placement_gives_the_serial_order(sort_grid, points, seed, reach):
    # Sorted, reordered, then moved by up to `reach` cells in each direction: the sort of
    # moved particles (parallel over cells while no particle crossed more than one
    # cell) gives the very order of the serial placement of the same positions.
    position, grid = sort_grid
    n = len(points)
    padded = np.zeros((CAPACITY, 2))
    padded[:n] = points
    position.from_numpy(padded)
    grid.sort(position, n, False)
    placed = padded.copy()
    placed[:n] = padded[grid.order.to_numpy()[:n]]
    rng = np.random.default_rng(seed)
    cell = np.array([grid.geometry.cell_width, grid.geometry.row_height])
    placed[:n] += reach * cell * rng.uniform(-1.0, 1.0, size=(n, 2))
    position.from_numpy(placed)
    grid.sort(position, n, True)
    parallel_order, parallel_start = grid.order.to_numpy()[:n], grid.cell_start.to_numpy()
    if reach < 1.0:
        assert grid.jumped[None] == 0, "the parallel placement ran"
    assert np.array_equal(parallel_order, stable_cell_order(grid, n))
    grid.sort(position, n, False)  # the serial placement of the same positions
    assert grid.jumped[None] == 1
    assert np.array_equal(grid.order.to_numpy()[:n], parallel_order)
    assert np.array_equal(grid.cell_start.to_numpy(), parallel_start)


def test_every_sort_of_a_run_places_in_parallel_and_in_the_serial_order():
    # A tiny lock exchange: each re-sort after the first is the parallel placement
    # (no particle crosses more than one cell between sorts) and equals the stable
    # order by cell of the cells the sort computed.
    from taichi_sph.solver import Solver

    from .helpers import TINY

    solver = Solver(TINY)
    neighbourhood = solver.neighbourhood
    grid, checked = neighbourhood.grid, []
    sort = neighbourhood.sort

    def checked_sort(then: object) -> None:
        sort(then)
        n = solver.n_fluid
        assert grid.jumped[None] == 0
        assert np.array_equal(grid.order.to_numpy()[:n], stable_cell_order(grid, n))
        checked.append(solver.step_count)

    neighbourhood.sort = checked_sort
    solver.settle()
    solver.remove_gate()
    solver.advance_to(0.05 * solver.parameters.time_scale)
    assert len(checked) >= 5
