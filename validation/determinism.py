"""What changes a result: thread count, precision; and what a checkpoint costs.

python validation/determinism.py --nx 100 --settle 500 --t-star-end 2

Runs one lock exchange (s = 0.91) at 1 and 2 threads in f32 and f64, compares
the result files variable by variable, and times writing one checkpoint
against the time of a step at the same size.
"""

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import xarray as xr

from taichi_sph.checkpoint import write_checkpoint
from taichi_sph.config import (
    CaseConfig,
    OutputConfig,
    RuntimeConfig,
    SchemeConfig,
    SimulationConfig,
)
from taichi_sph.result_dataset import RunRecord, write_dataset
from taichi_sph.simulation import run
from taichi_sph.solver import Solver


def config_for(args: argparse.Namespace, precision: str, threads: int) -> SimulationConfig:
    return SimulationConfig(
        case=CaseConfig(nx=args.nx),
        scheme=SchemeConfig(settle_steps=args.settle),
        runtime=RuntimeConfig(precision=precision, threads=threads),
        output=OutputConfig(t_star_end=args.t_star_end, output_interval=0.1),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nx", type=int, default=100)
    parser.add_argument("--settle", type=int, default=500)
    parser.add_argument("--t-star-end", type=float, default=2.0)
    parser.add_argument("--checkpoint-nx", type=int, default=300)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        files = {}
        for precision in ("f32", "f64"):
            for threads in (1, 2):
                result = run(config_for(args, precision, threads))
                path = Path(folder) / f"{precision}-{threads}.nc"
                files[precision, threads] = write_dataset(result.dataset, path)
                print(f"{precision} {threads} thread(s): {result.steps} steps, {result.status}")
        opened = {key: xr.open_dataset(path).load() for key, path in files.items()}
        for precision in ("f32", "f64"):
            one, two = opened[precision, 1], opened[precision, 2]
            same = [name for name in one.variables if one[name].equals(two[name])]
            print(f"{precision}: 1 vs 2 threads, {len(same)}/{len(one.variables)} variables equal")
        f32, f64 = opened["f32", 2], opened["f64", 2]
        dp = f32.attrs["particle_spacing"]
        fronts = np.abs(f32.front_position - f64.front_position).max("t_star")
        print(
            "f32 vs f64: largest front difference (dp) dense "
            f"{float(fronts.sel(current='dense')) / dp:.2f}, light "
            f"{float(fronts.sel(current='light')) / dp:.2f}; steps "
            f"{f32.attrs['steps']} vs {f64.attrs['steps']}"
        )
        config = config_for(args, "f32", 2).replace(case={"nx": args.checkpoint_nx})
        solver = Solver(config)
        solver.step(solver.time_step())
        start = time.perf_counter()
        for _ in range(20):
            solver.step(solver.time_step())
        step_seconds = (time.perf_counter() - start) / 20
        record = RunRecord(t_star=[0.0], x=np.zeros(200), z=np.zeros(20))
        write_checkpoint(Path(folder) / "step.npz", config, solver.save_state(), record, 0, 0.0)
        start = time.perf_counter()  # the second write: the first compiles to_numpy kernels
        path = write_checkpoint(
            Path(folder) / "step.npz", config, solver.save_state(), record, 0, 0.0
        )
        write_seconds = time.perf_counter() - start
        print(
            f"checkpoint at {solver.n_fluid} particles: {path.stat().st_size / 1e6:.2f} MB in "
            f"{1e3 * write_seconds:.1f} ms; one step {1e3 * step_seconds:.1f} ms; every 1000 "
            f"steps costs {100 * write_seconds / (1000 * step_seconds):.3f} % of the run"
        )


if __name__ == "__main__":
    main()
