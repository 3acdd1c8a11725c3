"""Wall ms per step of any version since 0.3.1, energy budget on or off: the script
behind docs/performance.md's tables against 0.3.1. Run it from each version's own
environment, alternated, with nothing else running:

    /path/to/venv031/bin/python benchmarks/version_step_time.py 500 paper --warmup 2000
    python benchmarks/version_step_time.py 500 paper --warmup 2000 --energy-budget off
    python benchmarks/version_step_time.py 500 paper --warmup 2000 --energy-budget on

The s = 0.91 lock exchange straight after gate removal, 2 threads: ``--warmup`` steps,
then the state is saved and restored before each of ``--windows`` windows of the same
``--steps`` steps, each taken at the stable step read back from the solver
(``Solver.step(solver.time_step())``, which every version has). Prints the version, the
size, the preset, the budget, each window's wall ms per step and its CPU ms per step
(all the process's threads: the work done, without the time the threads waited). 0.3.1
has no energy budget (``--energy-budget`` is refused there) and its improved preset is
the later ``improved-0.6``.
"""

import argparse
import dataclasses
import sys
import time

import taichi as ti

import taichi_sph
from taichi_sph.config import (
    CaseConfig,
    OutputConfig,
    RuntimeConfig,
    SimulationConfig,
    scheme_preset,
)
from taichi_sph.solver import Solver


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("nx", type=int, help="resolution (nx x nx/10)")
    parser.add_argument("scheme", help="preset")
    parser.add_argument("--energy-budget", choices=("on", "off"), help="default: the version's")
    parser.add_argument("--warmup", type=int, default=60, help="steps before the windows")
    parser.add_argument("--steps", type=int, default=300, help="steps per window")
    parser.add_argument("--windows", type=int, default=3)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    output = OutputConfig()
    if args.energy_budget is not None:
        if "energy_budget" not in {f.name for f in dataclasses.fields(OutputConfig)}:
            sys.exit(f"version {taichi_sph.__version__} has no energy budget")
        output = dataclasses.replace(output, energy_budget=args.energy_budget == "on")
    solver = Solver(
        SimulationConfig(
            case=CaseConfig(nx=args.nx, density_light=910.0, density_heavy=1000.0),
            scheme=scheme_preset(args.scheme, settle_steps=0),
            runtime=RuntimeConfig(threads=args.threads),
            output=output,
        )
    )
    solver.remove_gate()
    for _ in range(args.warmup):
        solver.step(solver.time_step())
    state = solver.save_state()
    windows = []
    for _ in range(args.windows):
        solver.restore_state(state)
        ti.sync()
        cpu, start = time.process_time(), time.perf_counter()
        for _ in range(args.steps):
            solver.step(solver.time_step())
        ti.sync()
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
        windows.append((wall / args.steps * 1e3, cpu / args.steps * 1e3))
    budget = getattr(solver.config.output, "energy_budget", False)
    print(
        taichi_sph.__version__,
        args.nx,
        args.scheme,
        "budget" if budget else "no-budget",
        "wall",
        " ".join(f"{wall:.2f}" for wall, _ in windows),
        "cpu",
        " ".join(f"{cpu:.2f}" for _, cpu in windows),
    )


if __name__ == "__main__":
    main()
