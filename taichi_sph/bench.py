"""Throughput benchmark: the s = 0.91 lock exchange for a fixed number of steps.

Speed is measured here, never in a test. Each size runs in its own spawned
process, so peak memory and compile times belong to that size alone.
"""

from __future__ import annotations

import json
import multiprocessing
import resource
import time
from dataclasses import asdict, dataclass
from pathlib import Path

PAPER_SECONDS_PER_SIMULATED_SECOND = 31 * 60
"""The paper: about 31 min of one 2 GHz CPU per simulated second at 500 x 50."""
PAPER_PARTICLES = 28200
"""Fluid and boundary particles of the paper's 500 x 50 run."""
SWEEP_NX = (100, 200, 300, 500, 700, 1000, 3160)
"""Sweep sizes: 100 x 10 to 1000 x 100, and 3160 x 316 (about 1 million fluid particles)."""


@dataclass(frozen=True)
class BenchResult:
    """One size's measurement (the keys of ``--json``)."""

    nx: int
    particles: int
    steps: int
    particle_steps_per_second: float
    seconds_per_step: float
    wall_seconds_per_simulated_second: float
    speedup_vs_paper: float
    compile_seconds_cold: float
    compile_seconds_warm: float
    peak_memory_bytes: int
    arch: str
    precision: str
    threads: int


DEFAULT_WARMUP = 50
"""Untimed steps: past the first Shepard step (step 40) and a neighbour-list rebuild,
so that no kernel is compiled inside the timed steps."""


def default_steps(nx: int) -> int:
    """Timed steps: about 2e7 particle-steps, between 10 and 500."""
    particles = nx * nx // 10
    return int(max(10, min(500, 2e7 // max(particles, 1))))


def _measure(
    nx: int, steps: int, warmup: int, arch: str, precision: str, threads: int | None
) -> BenchResult:
    import os

    import taichi as ti

    from .config import CaseConfig, RuntimeConfig, SchemeConfig, SimulationConfig
    from .solver import Solver

    config = SimulationConfig(
        case=CaseConfig(nx=nx, density_light=910.0, density_heavy=1000.0),
        scheme=SchemeConfig(settle_steps=0),
        runtime=RuntimeConfig(arch=arch, precision=precision, threads=threads),
    )

    def build_and_step() -> tuple[Solver, float]:
        start = time.perf_counter()
        solver = Solver(config)
        solver.remove_gate()
        solver.step(solver.time_step())
        ti.sync()
        return solver, time.perf_counter() - start

    _, cold = build_and_step()
    solver, warm = build_and_step()
    for _ in range(warmup):
        solver.step(solver.time_step())
    ti.sync()
    simulated = 0.0
    start = time.perf_counter()
    for _ in range(steps):
        dt = solver.time_step()
        solver.step(dt)
        simulated += dt
    ti.sync()
    elapsed = time.perf_counter() - start
    particles = solver.n_fluid + solver.n_boundary
    per_simulated = elapsed / simulated
    paper = PAPER_SECONDS_PER_SIMULATED_SECOND * particles / PAPER_PARTICLES
    return BenchResult(
        nx=nx,
        particles=particles,
        steps=steps,
        particle_steps_per_second=particles * steps / elapsed,
        seconds_per_step=elapsed / steps,
        wall_seconds_per_simulated_second=per_simulated,
        speedup_vs_paper=paper / per_simulated,
        compile_seconds_cold=cold,
        compile_seconds_warm=warm,
        peak_memory_bytes=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
        arch=arch,
        precision=precision,
        threads=threads if threads is not None else (os.cpu_count() or 1),
    )


def measure(
    nx: int,
    steps: int | None = None,
    warmup: int = DEFAULT_WARMUP,
    arch: str = "cpu",
    precision: str = "f32",
    threads: int | None = None,
) -> BenchResult:
    """Benchmark one size in a fresh spawned process."""
    context = multiprocessing.get_context("spawn")
    with context.Pool(1) as pool:
        return pool.apply(
            _measure, (nx, steps or default_steps(nx), warmup, arch, precision, threads)
        )


HEADER = (
    f"{'nx':>5} {'particles':>9} {'steps':>5} {'Mparticle-steps/s':>17} {'s/step':>8} "
    f"{'wall s/sim s':>12} {'x paper':>8} {'compile cold/warm s':>19} {'peak MB':>8} "
    f"{'arch':>5} {'prec':>4} {'thr':>3}"
)


def format_row(r: BenchResult, reference: BenchResult | None = None) -> str:
    """One table line; with ``reference``, the throughput ratio to it."""
    line = (
        f"{r.nx:>5} {r.particles:>9} {r.steps:>5} {r.particle_steps_per_second / 1e6:>17.3f} "
        f"{r.seconds_per_step:>8.4f} {r.wall_seconds_per_simulated_second:>12.1f} "
        f"{r.speedup_vs_paper:>8.1f} {r.compile_seconds_cold:>9.1f}/{r.compile_seconds_warm:<9.1f} "
        f"{r.peak_memory_bytes / 2**20:>8.0f} {r.arch:>5} {r.precision:>4} {r.threads:>3}"
    )
    if reference is not None:
        ratio = r.particle_steps_per_second / reference.particle_steps_per_second
        line += f"   x{ratio:.2f} vs reference"
    return line


def write_json(results: list[BenchResult], path: str | Path) -> None:
    """``{"results": [...]}`` with the keys of :class:`BenchResult`."""
    Path(path).write_text(json.dumps({"results": [asdict(r) for r in results]}, indent=2))


def read_json(path: str | Path) -> list[BenchResult]:
    """Results written by :func:`write_json`."""
    return [BenchResult(**r) for r in json.loads(Path(path).read_text())["results"]]


def plot_scaling(
    results: list[BenchResult], path: str | Path, reference: list[BenchResult] | None = None
) -> None:
    """Particle-steps per second against particle count, log-log, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
    for label, rows, style in (("this run", results, "o-"), ("reference", reference, "s--")):
        if rows:
            ax.plot(
                [r.particles for r in rows],
                [r.particle_steps_per_second for r in rows],
                style,
                label=label,
            )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("particles (fluid + boundary)")
    ax.set_ylabel("particle-steps per second")
    first = results[0]
    ax.set_title(f"lock exchange s = 0.91, {first.arch} {first.precision}, {first.threads} threads")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.savefig(path, dpi=120)
    plt.close(fig)
