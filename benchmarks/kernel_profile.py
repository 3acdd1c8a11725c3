"""Where a step's time goes: Taichi's kernel profiler over the same steps of the
s = 0.91 lock exchange, per kernel (minimum, mean and maximum per call, ms).

The minimum is a kernel's own cost; the mean adds this VM's noise (identical work
differs by 10-30 % from one second to the next). Since 0.7.2 a step is one kernel,
``_step_from``, whose parallel loops are listed as its numbered tasks (in order: half
drift; the walls' preparation with dummy walls, forces, kick; continuity, finish); a
step cut short by a re-sort launches it again with the earlier stages' loops over no
particles, so the minimum of a stage's task can be that of an empty loop: read the
mean there. With ``--threads 1`` every loop is serial and the whole step is one task.
Compare two versions by running each from its own source tree, alternated:

    PYTHONPATH=/path/to/other/tree python benchmarks/kernel_profile.py --nx 500
    python benchmarks/kernel_profile.py --nx 500 --scheme paper --no-energy-budget

(The tables of docs/performance.md, "Version 0.7.1", were made this way.) On a GPU,
``--arch cuda --nx 3160`` gives the kernels' share of a step at about 10^6 particles.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

from taichi_sph.config import ARCHES, NEIGHBOUR_LAYOUTS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nx", type=int, default=500, help="resolution (default 500 x 50)")
    parser.add_argument("--scheme", default="improved", help="preset (default improved)")
    parser.add_argument("--steps", type=int, default=300, help="profiled steps (default 300)")
    parser.add_argument("--warmup", type=int, default=60, help="untimed steps first")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--arch", choices=ARCHES, default="cpu")
    parser.add_argument("--neighbour-layout", choices=NEIGHBOUR_LAYOUTS, default="auto")
    parser.add_argument(
        "--no-energy-budget", action="store_true", help="output.energy_budget = false"
    )
    args = parser.parse_args()
    os.environ["TI_KERNEL_PROFILER"] = "1"  # read by ti.init

    import taichi as ti

    from taichi_sph.config import (
        CaseConfig,
        OutputConfig,
        RuntimeConfig,
        SimulationConfig,
        scheme_preset,
    )
    from taichi_sph.solver import Solver

    config = SimulationConfig(
        case=CaseConfig(nx=args.nx, density_light=910.0, density_heavy=1000.0),
        scheme=scheme_preset(args.scheme, settle_steps=0),
        runtime=RuntimeConfig(
            arch=args.arch, threads=args.threads, neighbour_layout=args.neighbour_layout
        ),
        output=dataclasses.replace(OutputConfig(), energy_budget=not args.no_energy_budget),
    )
    solver = Solver(config)
    solver.remove_gate()
    for _ in range(args.warmup):
        solver.step()
    ti.sync()
    ti.profiler.clear_kernel_profiler_info()
    start = time.perf_counter()
    for _ in range(args.steps):
        solver.step()
    ti.sync()
    wall = (time.perf_counter() - start) / args.steps
    kernels = ti.profiler.get_kernel_profiler_total_time() / args.steps
    particles = solver.n_fluid + solver.n_boundary
    print(
        f"{args.scheme} {args.nx} x {args.nx // 10}: {particles} particles, "
        f"{args.steps} steps, {1e3 * wall:.2f} ms per step (wall, profiled), of which "
        f"{1e3 * kernels:.2f} ms in kernels and {1e3 * (wall - kernels):.2f} ms not "
        f"(launches, read-backs, Python), energy budget "
        f"{'off' if args.no_energy_budget else 'on'}, {args.arch}"
    )
    ti.profiler.print_kernel_profiler_info()


if __name__ == "__main__":
    main()
