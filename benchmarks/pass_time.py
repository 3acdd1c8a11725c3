"""The two pair passes alone, from one saved state: the measurement behind
docs/performance.md's pass tables (versions 0.8.1 and 0.8.2). Run it from each source
tree, alternated, with nothing else running:

    PYTHONPATH=/path/to/other/tree python benchmarks/pass_time.py --nx 500 --scheme improved
    python benchmarks/pass_time.py --nx 500 --scheme improved --set density_diffusion=0.0

The s = 0.91 lock exchange after gate removal and ``--warmup`` steps (the state is
computed once and kept in ``--state-dir``, so every tree and every scheme override times
the same particles and lists), one thread, energy budget off unless
``--energy-budget on``. Each of ``--rounds``
rounds times ``--calls`` calls of each pass; printed: the minimum over the rounds of
each round's fastest call, and the median of those fastest calls, ms.
"""

import argparse
import ast
import dataclasses
import statistics
import time
from pathlib import Path

import numpy as np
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
    parser.add_argument("--nx", type=int, default=500, help="resolution (default 500 x 50)")
    parser.add_argument("--scheme", default="improved", help="preset (default improved)")
    parser.add_argument("--warmup", type=int, default=2000, help="steps before the state")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--calls", type=int, default=20, help="calls of each pass per round")
    parser.add_argument("--state-dir", type=Path, default=Path("/tmp/taichi-sph-pass-states"))
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="a scheme field for the timed solver (the state is the preset's own)",
    )
    parser.add_argument(
        "--energy-budget", choices=("on", "off"), default="off", help="(default off)"
    )
    args = parser.parse_args()
    overrides = {k: ast.literal_eval(v) for k, v in (item.split("=", 1) for item in args.set)}

    def solver(**fields) -> Solver:
        config = SimulationConfig(
            case=CaseConfig(nx=args.nx, density_light=910.0, density_heavy=1000.0),
            scheme=scheme_preset(args.scheme, settle_steps=0, **fields),
            runtime=RuntimeConfig(arch="cpu", threads=1),
            output=dataclasses.replace(OutputConfig(), energy_budget=args.energy_budget == "on"),
        )
        made = Solver(config)
        made.remove_gate()
        return made

    state_file = args.state_dir / f"{args.scheme}-{args.nx}-{args.warmup}.npz"
    if not state_file.is_file():
        warm = solver()
        for _ in range(args.warmup):
            warm.step()
        args.state_dir.mkdir(parents=True, exist_ok=True)
        np.savez(state_file, **warm.save_state())
        ti.sync()
    timed = solver(**overrides)
    timed.restore_state(dict(np.load(state_file)))
    timed.update_equation_of_state()
    passes = {"forces": timed.compute_forces, "continuity": timed.compute_density_rate}
    fastest: dict[str, list[float]] = {name: [] for name in passes}
    for run in passes.values():
        run()
    ti.sync()
    for _ in range(args.rounds):
        for name, run in passes.items():
            calls = []
            for _ in range(args.calls):
                start = time.perf_counter()
                run()
                ti.sync()
                calls.append(time.perf_counter() - start)
            fastest[name].append(min(calls))
    print(
        f"taichi-sph {taichi_sph.__version__} {args.nx} x {args.nx // 10} {args.scheme}",
        f"budget {args.energy_budget}",
        " ".join(args.set),
        " ".join(
            f"{name} {1e3 * min(v):.3f} ({1e3 * statistics.median(v):.3f}) ms"
            for name, v in fastest.items()
        ),
    )


if __name__ == "__main__":
    main()
