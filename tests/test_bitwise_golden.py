"""Golden hashes: tiny runs over every compile-time branch of the solver give the very
bits they gave when the hashes were recorded (``tests/data/golden_hashes.json``).

The bits belong to a CPU: Taichi compiles for the host (its instruction set, and the
compiler's cost model for that model of CPU), and fast math lets the compiler group
sums by what it emits. The same commit gave other bits on the project's AMD EPYC VM
than on its Intel Xeon VM in all 20 variants. So the hashes are kept per CPU
(:func:`cpu_key`), and on a CPU with none recorded these tests are skipped, saying so;
``test_regression`` checks the results to round-off on any CPU.

A refactor that moves code must keep them; a physics change that means to change
results re-records them, says so in its commit and in ``docs/performance.md``
("Golden hashes"), and still passes ``test_regression``'s tolerances. Record (or
re-record) this CPU's with ``python -m tests.test_bitwise_golden``; the other CPUs'
sets stay as they are, and must be dropped if the bits were meant to change.
"""

import hashlib
import json
import platform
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


def cpuinfo_fields(cpuinfo: str | None = None) -> dict[str, str] | None:
    """The first processor's fields of ``/proc/cpuinfo`` (``cpuinfo``: its text), or
    None where there is none."""
    if cpuinfo is None:
        try:
            cpuinfo = Path("/proc/cpuinfo").read_text()
        except OSError:
            return None
    fields: dict[str, str] = {}
    for line in cpuinfo.splitlines():
        name, _, value = line.partition(":")
        fields.setdefault(name.strip(), value.strip())
    return fields


def cpu_key(cpuinfo: str | None = None) -> str:
    """The CPU the bits belong to: vendor, family and model (which set the compiler's
    target) and the widest vector instructions, from ``/proc/cpuinfo`` (``cpuinfo``:
    its text; elsewhere the platform's processor name)."""
    fields = cpuinfo_fields(cpuinfo)
    if fields is None:
        return f"{platform.machine()}/{platform.processor() or 'unknown'}"
    flags = set(fields.get("flags", "").split())
    vectors = next((v for v in ("avx512f", "avx2", "avx", "sse2") if v in flags), "none")
    parts = (fields.get(k, "?") for k in ("vendor_id", "cpu family", "model"))
    return "/".join((*parts, vectors))


def model_name() -> str:
    """The CPU's model name (``/proc/cpuinfo``), for the record."""
    fields = cpuinfo_fields() or {}
    return fields.get("model name") or platform.processor() or platform.machine()


def recorded_hashes() -> dict[str, str] | None:
    """This CPU's golden hashes, or None if none were recorded on one like it."""
    host = json.loads(GOLDEN.read_text())["hosts"].get(cpu_key())
    return None if host is None else host["hashes"]


CASES = [(name, precision) for precision in RUNTIMES for name in VARIANTS]


@pytest.mark.parametrize(("name", "precision"), CASES, ids=[f"{n}-{p}" for n, p in CASES])
def test_tiny_run_gives_the_recorded_bits(name, precision):
    hashes = recorded_hashes()
    if hashes is None:
        pytest.skip(
            f"no golden hashes recorded on this CPU ({cpu_key()}); test_regression checks "
            "the results to round-off. Record them from a commit that passes on a recorded "
            "CPU: python -m tests.test_bitwise_golden"
        )
    assert (
        golden_hash(variant_config(name, precision, RUNTIMES[precision]))
        == hashes[f"{name}/{precision}"]
    )


def test_the_cpu_key_names_vendor_family_model_and_vectors():
    xeon = (
        "vendor_id\t: GenuineIntel\ncpu family\t: 6\nmodel\t\t: 85\nflags\t\t: fpu avx2 avx512f\n"
    )
    epyc = "vendor_id\t: AuthenticAMD\ncpu family\t: 25\nmodel\t\t: 1\nflags\t\t: fpu avx avx2\n"
    # a second processor's block repeats the fields: the first one's are taken
    assert cpu_key(xeon + "\n" + epyc) == "GenuineIntel/6/85/avx512f"
    assert cpu_key(epyc) == "AuthenticAMD/25/1/avx2"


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
    record = json.loads(GOLDEN.read_text())
    record["hosts"][cpu_key()] = {
        "cpu": model_name(),
        "recorded_on": commit,
        "hashes": hashes,
    }
    GOLDEN.write_text(json.dumps(record, indent=1) + "\n")
    print(f"wrote this CPU's hashes ({cpu_key()}) to {GOLDEN}")
