"""The pair passes skip the walls for particles far from every wall
(``Solver.near_walls``): every particle with a wall particle within its support now is
marked, through list rebuilds, with the gate in place and after its removal, for both
wall models. (That the skip changes no bit is what the golden hashes check.) A marked
particle's wall lists hold exactly the wall particles within reach, and a dummy wall
particle's list exactly the fluid particles within reach; the dummy walls' pressure
skips only wall particles with no fluid particle listed; and a run whose lists run out
of room fails by name."""

import dataclasses

import numpy as np
import pytest

import taichi_sph.solver
import taichi_sph.walls.dummy
from taichi_sph.config import CaseConfig, SimulationConfig, scheme_preset
from taichi_sph.smoothing_kernels import wendland_c2_np
from taichi_sph.solver import SimulationError, Solver
from taichi_sph.walls import DummyWalls

from .helpers import small_config


def unmarked_within_support(solver: Solver) -> int:
    """Particles with a wall particle within the widest pair support of where they
    are now that the passes would not give the walls' rows."""
    snap = solver.snapshot()
    fluid = np.stack([snap.x, snap.z], axis=1)
    walls = np.stack([snap.boundary_x, snap.boundary_z], axis=1)
    distance = np.linalg.norm(fluid[:, None, :] - walls[None, :, :], axis=-1).min(axis=1)
    support = 2.0 * solver.neighbourhood.widest_smoothing_length
    return int(np.count_nonzero((distance < support) & ~solver.near_walls()))


@pytest.mark.parametrize(("preset", "settle_steps"), [("paper", 30), ("improved", 0)])
def test_every_particle_near_a_wall_is_marked(preset, settle_steps):
    base = small_config()
    config = SimulationConfig(
        case=CaseConfig(nx=120, density_light=910.0, density_heavy=1000.0),
        scheme=scheme_preset(preset, settle_steps=settle_steps),
        runtime=base.runtime,
        output=base.output,
    )
    solver = Solver(config)
    # the gate in place: the particles beside it are near a wall
    assert unmarked_within_support(solver) == 0
    solver.settle()
    assert unmarked_within_support(solver) == 0
    solver.remove_gate()
    sort, sorts, marked = solver.neighbourhood.sort, [], []

    def counted_sort(then: object) -> None:
        sorts.append(solver.step_count)
        sort(then)

    solver.neighbourhood.sort = counted_sort
    for _ in range(6):
        solver.advance_to(solver.time + 25 * solver.time_step())
        assert unmarked_within_support(solver) == 0
        marked.append(solver.near_walls().mean())
    # the skip is in use (a 120 x 12 tank is mostly more than a list radius from the
    # walls), and the marks were renewed as the lists were rebuilt
    assert 0.0 < max(marked) < 0.8
    assert len(sorts) > 0


def lock_exchange(preset: str, nx: int = 120, **scheme) -> Solver:
    """A lock exchange of ``preset`` in f64, the gate removed."""
    base = small_config()
    config = SimulationConfig(
        case=CaseConfig(nx=nx, density_light=910.0, density_heavy=1000.0),
        scheme=scheme_preset(preset, settle_steps=0, **scheme),
        runtime=dataclasses.replace(base.runtime, precision="f64"),
        output=base.output,
    )
    solver = Solver(config)
    solver.remove_gate()
    return solver


@pytest.mark.parametrize("preset", ["paper", "improved"])
def test_the_wall_lists_hold_every_wall_particle_within_reach(preset):
    # After some steps and re-sorts, each particle's lists (one per wall model) hold, in
    # slot order, the wall particles within the list reach of where its neighbour list
    # was built, and a particle with no list has none there; both sides of the reach
    # are tested a relative 1e-9 inside (f64 round-off in the distance).
    solver = lock_exchange(preset)
    solver.advance_to(80 * solver.time_step())
    neighbourhood = solver.neighbourhood
    reach = neighbourhood.list_radius + neighbourhood.skin
    built_at = neighbourhood.lists.position.to_numpy()
    slots = solver._wall_slot.to_numpy()
    checked = 0
    for wall in solver.walls:
        positions = wall.positions()
        listed, counts = wall.listed.to_numpy(), wall.listed_count.to_numpy()
        distance = np.linalg.norm(built_at[:, None, :] - positions[None, :, :], axis=-1)
        for i in range(solver.n_fluid):
            surely_in = np.flatnonzero(distance[i] < reach * (1 - 1e-9))
            maybe_in = np.flatnonzero(distance[i] < reach * (1 + 1e-9))
            if slots[i] < 0:
                assert len(maybe_in) == 0
                continue
            entries = listed[slots[i], : counts[slots[i]]]
            assert np.all(np.diff(entries) > 0)
            assert set(surely_in) <= set(entries) <= set(maybe_in)
            checked += len(entries)
    assert checked > 0


def test_the_dummy_walls_lists_hold_every_fluid_particle_within_reach():
    # After some steps and re-sorts, each dummy wall particle's list holds, ascending (the
    # grid walk's order, which its pressure sum keeps), the fluid particles within the
    # list reach of where the fluid's lists were built; both sides of the reach a
    # relative 1e-9 inside, as above.
    solver = lock_exchange("improved")
    solver.advance_to(80 * solver.time_step())
    neighbourhood = solver.neighbourhood
    reach = neighbourhood.list_radius + neighbourhood.skin
    built_at = neighbourhood.lists.position.to_numpy()
    (walls,) = [wall for wall in solver.walls if isinstance(wall, DummyWalls)]
    listed, counts = walls.fluid_listed.to_numpy(), walls.fluid_count.to_numpy()
    distance = np.linalg.norm(walls.positions()[:, None, :] - built_at[None, :, :], axis=-1)
    for w in range(walls.n):
        entries = listed[w, : counts[w]]
        assert np.all(np.diff(entries) > 0)
        surely_in = np.flatnonzero(distance[w] < reach * (1 - 1e-9))
        maybe_in = np.flatnonzero(distance[w] < reach * (1 + 1e-9))
        assert set(surely_in) <= set(entries) <= set(maybe_in)
    assert 0 < np.count_nonzero(counts) < walls.n


def test_dummy_wall_pressure_is_the_full_search_for_every_wall_particle():
    # The prepared pressure of every dummy wall particle, listed by some fluid particle
    # or not, is eq. 27 summed over all fluid particles within the pair support (in
    # numpy, f64): the skipped ones get the zero a search would find. Relative 1e-9.
    solver = lock_exchange("improved")
    solver.advance_to(80 * solver.time_step())
    (walls,) = [wall for wall in solver.walls if isinstance(wall, DummyWalls)]
    walls.prepare()
    fluid = solver.fluid.to_numpy(("position", "pressure", "density", "smoothing_length"))
    x_f, h_f = fluid["position"], fluid["smoothing_length"]
    x_w, h_w = walls.positions(), walls.smoothing_length
    if solver.terms.pair_smoothing_length.mean:
        h = 0.5 * (h_f[None, :] + h_w)
    else:
        h = np.maximum(h_f[None, :], h_w)
    r = np.linalg.norm(x_w[:, None, :] - x_f[None, :, :], axis=-1)
    weight = np.where(r < 2 * h, wendland_c2_np(r, h), 0.0)
    height = x_f[None, :, 1] - x_w[:, None, 1]
    weighted = fluid["pressure"][None, :] + fluid["density"][None, :] * walls.gravity * height
    numerator, denominator = (weight * weighted).sum(axis=1), weight.sum(axis=1)
    reached = denominator > 0
    expected = np.zeros(len(x_w))
    expected[reached] = numerator[reached] / denominator[reached]
    assert 0 < reached.sum() < len(x_w)
    scale = np.abs(expected).max()
    assert np.abs(walls.pressures() - expected).max() < 1e-9 * scale


def test_walls_lists_without_room_fail_by_name(monkeypatch):
    # Room for a few of the particles near the walls: the first listing runs out, and
    # the run stops with a SimulationError that says so (not with wrong sums).
    monkeypatch.setattr(taichi_sph.solver, "NEAR_WALL_ROOM", 0.01)
    with pytest.raises(SimulationError, match="slots of the wall lists"):
        lock_exchange("improved", nx=60)


def test_dummy_walls_fluid_lists_without_room_fail_by_name(monkeypatch):
    # Room in each wall particle's list for a few of the fluid particles within reach.
    monkeypatch.setattr(taichi_sph.walls.dummy, "FLUID_LIST_ROOM", 0.05)
    with pytest.raises(SimulationError, match="fluid particles within reach of a wall"):
        lock_exchange("improved", nx=60)
