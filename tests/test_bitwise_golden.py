"""Golden hashes: tiny runs over every compile-time branch of the solver give the very
bits they gave when the hashes were recorded (``tests/data/golden_hashes.json``).

A refactor that moves code must keep them; a physics change that means to change
results re-records them, says so in its commit and in ``docs/performance.md``
("Golden hashes"), and still passes ``test_regression``'s tolerances. Re-record with
``python -m tests.test_bitwise_golden``.
"""

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from taichi_sph.config import SimulationConfig, scheme_preset
from taichi_sph.solver import Solver

from .helpers import small_config

GOLDEN = Path(__file__).parent / "data" / "golden_hashes.json"
LOCK = {"nx": 40}
"""40 x 4 particles, s = 0.91: 160 fluid particles."""
VARIANTS: dict[str, tuple[dict, str, dict]] = {
    # name: (case fields, preset, scheme fields); every variant settles 45 steps
    # (a Shepard step at 40) unless its preset starts without settling, then runs 0.1 s;
    # "improved-0.6" is the improved preset the hashes were recorded with (d8337c6)
    "paper": (LOCK, "paper", {"settle_steps": 45}),
    "improved": (LOCK, "improved-0.6", {}),
    "improved-settled": (LOCK, "improved-0.6", {"settle_steps": 45}),
    "improved-diffusion": (LOCK, "improved-0.6", {"density_diffusion": 0.1}),
    "improved-0.7": (LOCK, "improved", {}),
    "paper-pair-options": (
        LOCK,
        "paper",
        {
            "settle_steps": 45,
            "tensile_correction": False,
            "pair_smoothing_length": "max",
            "signal_velocity_relative": True,
            "density_diffusion": 0.1,
        },
    ),
    "paper-wall-options": (
        LOCK,
        "paper",
        {
            "settle_steps": 45,
            "boundary_force_form": "gap-corrected",
            "boundary_kernel_normalisation": "unnormalised",
            "boundary_stiffness_factor": 0.1,  # w0 = 1 is 21 times 3/64: keep K w0 near
            "boundary_viscosity": True,
            "force_time_step_factor": 0.5,
        },
    ),
    "improved-free-surface": (
        {**LOCK, "lid": False},
        "improved-0.6",
        {
            "boundary_viscosity": True,
            "particle_shifting": 0.0,
            "hydrostatic_split": False,
            "background_pressure": 0.0,
            "pair_smoothing_length": "max",
        },
    ),
    "paper-tank-free-surface": (
        {"name": "tank", "nx": 40, "tank_length": 0.4, "lid": False},
        "paper",
        {"settle_steps": 45, "shepard_interval": 0},
    ),
    "improved-static": (
        {"name": "static", "nx": 40, "tank_length": 0.4, "density_light": 976.0},
        "improved-0.6",
        {},
    ),
}
RUNTIMES = {"f64": 1, "f32": 2}
"""Each variant in f64 on one thread and in f32 on two (the hash does not depend on
the thread count: ``test_regression`` checks that separately)."""
RUN_SECONDS = 0.1


def variant_config(name: str, precision: str, threads: int) -> SimulationConfig:
    """The configuration of golden variant ``name``."""
    case, preset, scheme = VARIANTS[name]
    base = small_config(case=case)
    return SimulationConfig(
        case=base.case,
        scheme=scheme_preset(preset, **scheme),
        runtime=base.runtime.__class__(precision=precision, threads=threads),
        output=base.output,
    )


def tiny_run(config: SimulationConfig) -> Solver:
    """A golden variant's run: settled, the gate removed, :data:`RUN_SECONDS` on."""
    solver = Solver(config)
    solver.settle()
    solver.remove_gate()
    solver.advance_to(RUN_SECONDS)
    return solver


def golden_hash(config: SimulationConfig) -> str:
    """SHA-256 of a tiny run's final snapshot arrays, step count and time."""
    solver = tiny_run(config)
    snap = solver.snapshot()
    sha = hashlib.sha256(f"{solver.step_count}|{solver.time!r}|{solver.n_boundary}|".encode())
    for name in ("x", "z", "u", "w", "density", "pressure", "boundary_x", "boundary_z"):
        sha.update(np.ascontiguousarray(getattr(snap, name)).tobytes())
    return sha.hexdigest()


CASES = [(name, precision) for precision in RUNTIMES for name in VARIANTS]


@pytest.mark.parametrize(("name", "precision"), CASES, ids=[f"{n}-{p}" for n, p in CASES])
def test_tiny_run_gives_the_recorded_bits(name, precision):
    expected = json.loads(GOLDEN.read_text())["hashes"][f"{name}/{precision}"]
    assert golden_hash(variant_config(name, precision, RUNTIMES[precision])) == expected


def test_neighbour_lists_laid_out_by_columns_give_the_same_run_to_round_off():
    # The GPU's layout (RuntimeConfig.neighbour_layout "columns", coalesced reads)
    # holds the same lists (test_neighbour_grid), but the compiler may then regroup a
    # sum over them otherwise under fast math: in this variant the Shepard steps' sums
    # differ in the last bit (measured: 3e-14 of the largest value after 110 steps, in
    # f64). So the same steps, and every field within 1e-12 of its largest value.
    runs = {}
    for layout in ("rows", "columns"):
        config = variant_config("paper", "f64", 1).replace(runtime={"neighbour_layout": layout})
        solver = tiny_run(config)
        runs[layout] = solver.step_count, solver.snapshot()
    (rows_steps, rows), (columns_steps, columns) = runs["rows"], runs["columns"]
    assert rows_steps == columns_steps
    for name in ("x", "z", "u", "w", "density", "pressure"):
        expected = getattr(rows, name)
        scale = np.abs(expected).max()
        assert np.abs(getattr(columns, name) - expected).max() <= 1e-12 * scale, name


if __name__ == "__main__":
    import subprocess

    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=False
    ).stdout.strip()
    hashes = {
        f"{name}/{precision}": golden_hash(variant_config(name, precision, RUNTIMES[precision]))
        for name, precision in CASES
    }
    notes = {k: v for k, v in json.loads(GOLDEN.read_text()).items() if k != "hashes"}
    record = {**notes, "recorded_on": commit, "hashes": hashes}
    GOLDEN.write_text(json.dumps(record, indent=1) + "\n")
    print(f"wrote {GOLDEN}")
