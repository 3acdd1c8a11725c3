"""Wall time per step over the same steps, timed several times: the side-by-side
measurement behind docs/performance.md's version tables. Run it from each version's
own source tree, alternated, with nothing else running:

    PYTHONPATH=/path/to/other/tree python benchmarks/step_time.py --nx 300 --scheme paper
    python benchmarks/step_time.py --nx 300 --scheme paper --warmup 1500

After the warm-up steps (the gate removed first), the state is saved and restored before
each window, so every window times the same steps (`Solver.advance_to` over `--steps`
stable steps). Prints the version, the size, the preset, the threads, the steps per
window and each window's ms per step.
"""

import argparse
import time

import taichi as ti

import taichi_sph
from taichi_sph.config import CaseConfig, RuntimeConfig, SimulationConfig, scheme_preset
from taichi_sph.solver import Solver


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nx", type=int, default=300, help="resolution (default 300 x 30)")
    parser.add_argument("--scheme", default="paper", help="preset (default paper)")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--steps", type=int, default=300, help="steps per window")
    parser.add_argument("--windows", type=int, default=5)
    parser.add_argument("--warmup", type=int, default=60, help="steps before the windows")
    args = parser.parse_args()
    solver = Solver(
        SimulationConfig(
            case=CaseConfig(nx=args.nx, density_light=910.0, density_heavy=1000.0),
            scheme=scheme_preset(args.scheme, settle_steps=0),
            runtime=RuntimeConfig(threads=args.threads),
        )
    )
    solver.remove_gate()
    solver.advance_to(args.warmup * solver.time_step())
    state, span = solver.save_state(), args.steps * solver.time_step()
    windows, steps = [], 0
    for _ in range(args.windows):
        solver.restore_state(state)
        ti.sync()
        start, first = time.perf_counter(), solver.step_count
        solver.advance_to(solver.time + span)
        ti.sync()
        steps = solver.step_count - first
        windows.append((time.perf_counter() - start) / steps * 1e3)
    print(
        taichi_sph.__version__,
        args.nx,
        args.scheme,
        args.threads,
        steps,
        " ".join(f"{ms:.3f}" for ms in windows),
    )


if __name__ == "__main__":
    main()
