"""The pair passes skip the walls' rows for particles far from every wall
(``Solver.near_walls``): every particle with a wall particle within its support now is
marked, through list rebuilds, with the gate in place and after its removal, for both
wall models. (That the skip changes no bit is what the golden hashes check.)"""

import numpy as np
import pytest

from taichi_sph.config import CaseConfig, SimulationConfig, scheme_preset
from taichi_sph.solver import Solver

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
