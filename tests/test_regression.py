"""Regression against stored values of a small deterministic run, so that speed work
never changes results beyond round-off. Regenerate (only for an intended physics
change) with: python -m tests.test_regression"""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from taichi_sph.config import scheme_preset
from taichi_sph.solver import Solver

from .helpers import TINY

REFERENCE = Path(__file__).parent / "data" / "regression_small.json"
REFERENCE_IMPROVED_0_2 = Path(__file__).parent / "data" / "regression_small_improved.json"
"""The improved preset of versions 0.1-0.2 (no hydrostatic split, p_b = 0.2 rho g H),
written by version 0.1.0 (before the neighbour lists), like ``REFERENCE``."""
REFERENCE_IMPROVED = Path(__file__).parent / "data" / "regression_small_improved_0.3.json"
"""The improved preset of versions 0.3-0.6, ``improved-0.6`` (hydrostatic split, p_b = 0.2
rho g H)."""
STORED = {
    "paper": ("paper", {}, REFERENCE),
    "improved-0.2": ("improved-0.6", {"hydrostatic_split": False}, REFERENCE_IMPROVED_0_2),
    "improved": ("improved-0.6", {}, REFERENCE_IMPROVED),
}
"""Each stored run: its preset, the fields changed from it, and its file."""
CHECKED = slice(0, None, 7)
"""Every 7th particle is stored."""


def small_run(scheme: str = "paper") -> dict[str, list[float]]:
    """s = 0.91, 40 x 4, f64, 1 thread: 60 settling steps (paper; the improved preset
    has none), gate removal, 0.2 s (Shepard steps included). ``scheme``: a key of
    :data:`STORED`."""
    config = TINY.replace(runtime={"precision": "f64", "threads": 1})
    preset, changes, _ = STORED[scheme]
    if preset != "paper":
        config = dataclasses.replace(config, scheme=scheme_preset(preset, **changes))
    solver = Solver(config)
    solver.settle()
    solver.remove_gate()
    solver.advance_to(0.2)
    snap = solver.snapshot()
    return {
        "x": snap.x[CHECKED].tolist(),
        "z": snap.z[CHECKED].tolist(),
        "u": snap.u[CHECKED].tolist(),
        "density": snap.density[CHECKED].tolist(),
        "steps": [solver.step_count],
    }


@pytest.mark.parametrize("scheme", list(STORED))
def test_small_run_matches_stored_reference(scheme):
    # Tolerances are round-off after about 200 steps in f64: positions to 1e-9 m (1e-7 dp),
    # velocities to 1e-7 m/s, densities to 1e-9 relative.
    reference = json.loads(STORED[scheme][2].read_text())
    got = small_run(scheme)
    assert got["steps"] == reference["steps"]
    np.testing.assert_allclose(got["x"], reference["x"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(got["z"], reference["z"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(got["u"], reference["u"], rtol=0, atol=1e-7)
    np.testing.assert_allclose(got["density"], reference["density"], rtol=1e-9)


def test_results_are_bitwise_identical_across_runs_and_thread_counts():
    # Every neighbour sum is gathered by one particle in cell order, the sort is
    # stable and serial, and the only reductions are min/max: so the same input
    # gives the same bits, whatever the thread count.
    def positions(threads: int) -> bytes:
        config = TINY.replace(runtime={"threads": threads})
        solver = Solver(config)
        solver.settle()
        solver.remove_gate()
        solver.advance_to(0.1)
        snap = solver.snapshot()
        return snap.x.tobytes() + snap.z.tobytes() + snap.density.tobytes()

    first = positions(2)
    assert positions(2) == first
    assert positions(1) == first


if __name__ == "__main__":
    for name, (_, _, path) in STORED.items():
        path.write_text(json.dumps(small_run(name), indent=1))
        print(f"wrote {path}")
