"""A step is one kernel launch (``MidpointIntegrator.step``): its three stages run on
the device while the neighbour lists are current; once the lists fall due, the later
stages' loops run over no particles, and the step is launched again from that stage
after the re-sort. That the resumed steps give the bits of the three-launch step of
0.7.1 is what the golden hashes check (recorded before this change); these tests check
that the golden runs resume from both later stages, and that a stage that does not
run changes nothing."""

import collections

import numpy as np
import pytest

from taichi_sph.particles import FluidParticles
from taichi_sph.solver import Solver
from taichi_sph.time_integration import (
    FORCES_AND_KICK,
    HALF_DRIFT,
    NO_TARGET,
    RATES_AND_FINISH,
    STEP_DONE,
    TARGET_REACHED,
)

from .test_bitwise_golden import RUN_SECONDS, variant_config

FLUID_FIELDS = (
    FluidParticles.VECTORS
    + FluidParticles.SCALARS
    + FluidParticles.DERIVED
    + FluidParticles.DERIVED_VECTORS
    + FluidParticles.CARRIED_EXTRA
    + ("term_acceleration", "velocity_gradient")
)
"""Every per-particle field a stage writes."""


def everything(solver: Solver) -> dict[str, np.ndarray]:
    """The solver's checkpoint state, every fluid field and the walls' state."""
    arrays = dict(solver.save_state())
    for name in FLUID_FIELDS:
        arrays[f"fluid.{name}"] = getattr(solver.fluid, name).to_numpy()
    arrays["time_step"] = np.array(solver.time_step())
    return arrays


@pytest.mark.parametrize("variant", ["paper", "improved-0.7"])
def test_a_launch_with_no_stage_left_changes_nothing(variant):
    # every loop that changes the state is guarded: one left unguarded would show here
    solver = Solver(variant_config(variant, "f64", 1))
    solver.remove_gate()
    for _ in range(5):
        solver.step()
    before = everything(solver)
    stage = solver.integrator._step_from(solver, STEP_DONE, 0.0, NO_TARGET, NO_TARGET, 1, 0.0)
    assert stage == STEP_DONE
    after = everything(solver)
    changed = [k for k in before if before[k].tobytes() != after[k].tobytes()]
    assert changed == []


@pytest.mark.parametrize("variant", ["paper", "paper-wall-options"])
def test_the_golden_runs_resume_steps_from_both_later_stages(variant):
    # so their unchanged hashes cover a step cut short before its forces and before
    # its rates, and resumed after the re-sort
    solver = Solver(variant_config(variant, "f64", 1))
    launches = collections.Counter()
    launch = solver.integrator._step_from

    def counted(passes, start, *args):
        stage = launch(passes, start, *args)
        launches[start, stage if stage != TARGET_REACHED else STEP_DONE] += 1
        return stage

    solver.integrator._step_from = counted
    solver.settle()
    solver.remove_gate()
    solver.advance_to(RUN_SECONDS)
    assert launches[HALF_DRIFT, FORCES_AND_KICK] > 0
    assert launches[HALF_DRIFT, RATES_AND_FINISH] > 0
    # a resumed launch finishes its step: the lists were just rebuilt
    resumed = {key: n for key, n in launches.items() if key[0] != HALF_DRIFT}
    assert resumed == {
        (FORCES_AND_KICK, STEP_DONE): launches[HALF_DRIFT, FORCES_AND_KICK],
        (RATES_AND_FINISH, STEP_DONE): launches[HALF_DRIFT, RATES_AND_FINISH],
    }
    assert sum(n for (start, _), n in launches.items() if start == HALF_DRIFT) == (
        solver.step_count
    )
