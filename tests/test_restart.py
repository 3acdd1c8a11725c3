"""A solver restored from its saved state continues bit for bit (the basis of
checkpoint and restart): across a Shepard step, gate removal and output times."""

import dataclasses

import numpy as np
import pytest

from taichi_sph.config import scheme_preset
from taichi_sph.solver import Solver

from .helpers import TINY

CONFIG = TINY
"""40 x 4, 60 settling steps: a Shepard step at 40, gate removal at 60."""


def finish(solver: Solver, times: tuple[float, ...] = (0.05, 0.1)) -> bytes:
    solver.settle()
    if not solver.gate_removed:
        solver.remove_gate()
    for t in times:
        if solver.time < t:
            solver.advance_to(t)
    snap = solver.snapshot()
    return b"".join(a.tobytes() for a in (snap.x, snap.z, snap.u, snap.w, snap.density))


@pytest.fixture(scope="module")
def reference() -> bytes:
    """:data:`CONFIG` run through without a stop."""
    return finish(Solver(CONFIG))


def test_restore_during_settling_is_bitwise_identical(reference):
    first = Solver(CONFIG)
    first.settle(until=45)  # past the Shepard step at 40, before the one at 80
    state = {k: np.copy(v) for k, v in first.save_state().items()}
    second = Solver(CONFIG)
    second.restore_state(state)
    assert second.step_count == 45 and second.settled_steps == 45
    assert finish(second) == reference


def test_restore_after_gate_removal_is_bitwise_identical(reference):
    first = Solver(CONFIG)
    first.settle()
    first.remove_gate()
    first.advance_to(0.05)
    second = Solver(CONFIG)
    second.restore_state(first.save_state())
    assert second.gate_removed and second.time == 0.05
    assert second.n_boundary == first.n_boundary
    assert finish(second) == reference


def test_improved_preset_restores_bitwise():
    # Dummy walls, shifting and the background pressure carry no state of their
    # own between steps: the saved particle state is enough, across a Shepard step
    # (to 0.2 s: at the preset's half sound speed 0.1 s is 30 steps).
    config = dataclasses.replace(CONFIG, scheme=scheme_preset("improved"))
    times = (0.05, 0.1, 0.2)
    reference_solver = Solver(config)
    reference = finish(reference_solver, times)
    first = Solver(config)
    first.remove_gate()
    first.advance_to(0.05)
    assert first.step_count < 40 < reference_solver.step_count
    second = Solver(config)
    second.restore_state(first.save_state())
    assert finish(second, times) == reference
