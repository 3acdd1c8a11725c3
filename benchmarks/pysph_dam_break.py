"""The peer figure: PySPH's ``dam_break_2d`` example (WCSPH, 25,153 particles at
dx = 0.01 m), in particle-steps per second, as ``taichi-sph bench`` counts them
(fluid and wall particles).

    python benchmarks/pysph_dam_break.py [--steps 400] [--threads 2] [--repeat 3]

Run it in a virtual environment with ``pip install pysph==1.0b2`` (PySPH compiles its
kernels with Cython on the first call and caches them in ~/.pysph). The example sets
its particle mass from its default dx (0.03 m) whatever ``--dx`` says; here the mass
is set for the dx in use (``m = dx^2 rho``). Each figure is the difference of two
runs of ``--steps`` and ``2 --steps`` steps, so start-up and compilation cancel; the
output is disabled. Interleave it with ``taichi-sph bench`` on a quiet machine.
"""

import argparse
import os
import statistics
import tempfile
import time

from pysph.examples.dam_break_2d import DamBreak2D, ro

DX = 0.01
"""Particle spacing, m (25,153 particles)."""


class DamBreakWithItsMass(DamBreak2D):
    """``dam_break_2d`` with the particle mass set for the dx in use."""

    def create_particles(self):
        fluid, boundary = super().create_particles()
        fluid.m[:] = self.dx**2 * ro
        boundary.m[:] = self.dx**2 * ro
        self.particle_count = fluid.get_number_of_particles() + boundary.get_number_of_particles()
        return [fluid, boundary]


def timed_run(steps: int, folder: str) -> tuple[float, int]:
    """Wall time (s) and particles of one run of ``steps`` steps."""
    app = DamBreakWithItsMass(fname="dam_break_bench", output_dir=folder)
    start = time.perf_counter()
    app.run(
        ["--dx", str(DX), "--openmp", "--max-steps", str(steps), "--disable-output"]
        + ["--pfreq", "1000000000", "-q"]
    )
    return time.perf_counter() - start, app.particle_count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=3)
    options = parser.parse_args()
    os.environ["OMP_NUM_THREADS"] = str(options.threads)
    rates = []
    with tempfile.TemporaryDirectory() as folder:
        timed_run(5, folder)  # compile (or load the cache)
        for _ in range(options.repeat):
            short, particles = timed_run(options.steps, folder)
            long, _ = timed_run(2 * options.steps, folder)
            rates.append(particles * options.steps / (long - short))
    print(
        f"PySPH dam_break_2d dx={DX} m: {particles} particles, {options.threads} threads: "
        f"median {statistics.median(rates) / 1e6:.3f} M particle-steps/s "
        f"(min {min(rates) / 1e6:.3f}, max {max(rates) / 1e6:.3f}; {len(rates)} repeats)"
    )


if __name__ == "__main__":
    main()
