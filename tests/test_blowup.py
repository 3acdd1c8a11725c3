"""Blow-up diagnostics: the error names step, time, quantity and the first offending
particles, and a run that fails saves its last good state."""

import math

import numpy as np
import pytest

from taichi_sph.checkpoint import LAST_GOOD, CheckpointPolicy, read_checkpoint
from taichi_sph.config import CheckpointConfig
from taichi_sph.simulation import run
from taichi_sph.solver import SimulationError, Solver

from .helpers import TINY, narrow_tank

SLOT = 17


@pytest.fixture(scope="module")
def solver():
    return Solver(narrow_tank(settle_steps=10))


def spoil(solver: Solver, name: str, value):
    """Set ``name`` of the particle in slot SLOT; return that particle's initial index
    and a function that undoes the change."""
    field = getattr(solver.fluid, name)
    saved = field.to_numpy()
    field[SLOT] = value
    return int(solver.fluid.particle_id[SLOT]), lambda: field.from_numpy(saved)


@pytest.mark.parametrize(
    ("name", "value", "quantity", "message"),
    [
        ("density", math.nan, "nonfinite", "1 particle(s) with NaN/inf state at step 0"),
        ("position", (-0.05, 0.1), "outside", "1 particle(s) left the tank at step 0"),
        ("density", 1500.0, "density", "density deviates 50.0 % from rest"),
        ("smoothing_length", 0.02, "smoothing_length", "smoothing length grew past"),
    ],
)
def test_health_check_names_quantity_and_particle(solver, name, value, quantity, message):
    solver.check_health()
    particle, restore = spoil(solver, name, value)
    try:
        with pytest.raises(SimulationError) as failure:
            solver.check_health()
    finally:
        restore()
    error = failure.value
    assert error.quantity == quantity
    assert error.particles[0] == particle
    assert message in error.reason
    assert "t = 0.0000 s" in error.reason
    assert f"first offending particle(s): #{particle} at (x, z)" in error.reason


def resort_failure(solver: Solver) -> SimulationError:
    """The error of one short step forced to re-sort the (spoiled) particles: the
    drift is declared larger than any list skin. The solver's state is restored."""
    state = solver.save_state()
    solver.neighbourhood.grid.drift[None] = 1.0
    try:
        with pytest.raises(SimulationError) as failure:
            solver.step(1e-5)
    finally:
        solver.restore_state(state)
    return failure.value


def test_clustered_particles_overflow_the_neighbour_lists_and_are_named(solver):
    # More particles piled on one spot than a neighbour list has room for: the next
    # re-sort (forced by declaring that the particles moved) fails and names the
    # particles whose lists overflow: in the pile or next to it.
    state = solver.save_state()
    room = solver.neighbourhood.lists.capacity
    piled = state["position"].copy()
    piled[: room + 5] = piled[SLOT] + 1e-5 * np.arange(room + 5)[:, None]
    solver.fluid.position.from_numpy(piled)
    error = resort_failure(solver)
    solver.restore_state(state)
    assert error.quantity == "neighbours"
    assert f"room for {room}" in error.reason
    slot_of = {int(pid): k for k, pid in enumerate(state["particle_id"])}
    for particle in error.particles:  # the pile, or close enough to list all of it
        distance = np.linalg.norm(piled[slot_of[particle]] - state["position"][SLOT])
        assert distance < solver.neighbourhood.list_radius


def test_a_grown_smoothing_length_is_named_before_the_lists_overflow(solver):
    # A particle whose h doubled (its density fell to a quarter) widens the neighbour
    # lists past their room; the re-sort names the smoothing length, the cause.
    particle, restore = spoil(solver, "smoothing_length", 2.0 * solver.parameters.smoothing_length)
    error = resort_failure(solver)
    restore()
    assert error.quantity == "smoothing_length"
    assert error.particles[0] == particle


def test_a_collapsing_time_step_names_the_particle(solver):
    # The time step is reduced at the end of each step: the step after a particle's
    # smoothing length collapsed to zero is refused, naming that particle.
    state = solver.save_state()
    particle, _ = spoil(solver, "smoothing_length", 0.0)
    try:
        with pytest.raises(SimulationError) as failure:
            solver.settle()
    finally:
        solver.restore_state(state)
    assert failure.value.quantity == "time_step"
    assert failure.value.particles[0] == particle
    assert failure.value.reason.startswith("time step collapsed to 0.0 s at step 1")


def test_a_collapse_before_a_shepard_step_is_caught_before_the_filter(solver):
    # The step is chosen on the device, but before a Shepard step the host checks the
    # stable step first: the error then describes the state the collapse came from,
    # not densities the filter has already changed.
    state = solver.save_state()
    interval = solver.terms.shepard.interval
    assert interval > 0
    try:
        particle, _ = spoil(solver, "smoothing_length", 0.0)
        solver.step_count = 2 * interval - 1  # the next step's stable dt collapses; the
        solver.step()  # one after is filtered
        densities = solver.fluid.density.to_numpy()
        with pytest.raises(SimulationError) as failure:
            solver.step()
        after = solver.fluid.density.to_numpy()
    finally:
        solver.restore_state(state)
    assert failure.value.quantity == "time_step"
    assert failure.value.particles[0] == particle
    assert f"time step collapsed to 0.0 s at step {2 * interval}" in failure.value.reason
    assert np.array_equal(after, densities)


def test_a_failed_run_saves_its_last_good_state(tmp_path, monkeypatch):
    # A NaN injected at step 430 is caught by the check at the end of settling
    # (step 450); the last passed check was at step 400.
    config = TINY.replace(scheme={"settle_steps": 450})
    original = Solver._step

    def step_then_spoil(self, damping, dt=None, until=None):
        outcome = original(self, damping, dt, until)
        if self.step_count == 430:
            self.fluid.velocity[5] = (np.nan, 0.0)
        return outcome

    monkeypatch.setattr(Solver, "_step", step_then_spoil)
    folder = tmp_path / "run.nc.checkpoint"
    result = run(config, checkpoints=CheckpointPolicy(folder, CheckpointConfig(every_steps=0)))
    assert result.status.startswith("failed: 1 particle(s) with NaN/inf state at step 450")
    assert result.checkpoint == folder / LAST_GOOD
    good = read_checkpoint(result.checkpoint)
    assert good.step == 400
    assert np.isfinite(good.solver_state["velocity"]).all()
