"""Wall time of each step, those that re-sorted apart from those that did not: what a
re-sort costs and how often it falls due (docs/performance.md, version 0.8.11). Run it
from each version's own source tree (0.7.2 on), alternated, with nothing else running:

    PYTHONPATH=/path/to/other/tree python benchmarks/resort_steps.py --nx 300 --scheme paper
    python benchmarks/resort_steps.py --nx 300 --scheme improved

The s = 0.91 lock exchange straight after gate removal (no settling): ``--warmup``
steps, then ``--steps`` stable steps (``Solver.step()``), each timed from Python. A step
counts as re-sorted if ``FluidNeighbourhood.sort`` ran in it. Prints, for each kind, the
count and the median, 10th and 90th percentiles in ms, and the mean ms over all steps.
"""

import argparse
import time

import numpy as np
import taichi as ti

import taichi_sph
from taichi_sph.config import CaseConfig, RuntimeConfig, SimulationConfig, scheme_preset
from taichi_sph.solver import Solver


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nx", type=int, default=300, help="resolution (default 300 x 30)")
    parser.add_argument("--scheme", default="paper", help="preset (default paper)")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--steps", type=int, default=1500, help="steps timed")
    parser.add_argument("--warmup", type=int, default=60, help="steps before them")
    args = parser.parse_args()
    config = SimulationConfig(
        case=CaseConfig(nx=args.nx, density_light=910.0, density_heavy=1000.0),
        scheme=scheme_preset(args.scheme, settle_steps=0),
        runtime=RuntimeConfig(threads=args.threads),
    )
    solver = Solver(config)
    solver.remove_gate()
    for _ in range(args.warmup):
        solver.step()
    neighbourhood, sorts = solver.neighbourhood, []
    sort = neighbourhood.sort

    def counted_sort(then: object) -> None:
        sorts.append(solver.step_count)
        sort(then)

    neighbourhood.sort = counted_sort
    plain, resorted = [], []
    for _ in range(args.steps):
        before = len(sorts)
        start = time.perf_counter()
        solver.step()
        elapsed = (time.perf_counter() - start) * 1e3
        (resorted if len(sorts) > before else plain).append(elapsed)
    ti.sync()
    print(
        f"{taichi_sph.__version__} {args.nx} {args.scheme} threads {args.threads}:"
        f" {summary('plain', plain)} | {summary('re-sorted', resorted)}"
        f" | all {(sum(plain) + sum(resorted)) / args.steps:.3f} ms a step"
    )


def summary(kind: str, ms: list[float]) -> str:
    """``kind n=.. median p10 p90`` of step times ``ms`` (ms)."""
    if not ms:
        return f"{kind} n=0"
    a = np.asarray(ms)
    p10, median, p90 = np.percentile(a, [10, 50, 90])
    return f"{kind} n={a.size} median {median:.3f} p10 {p10:.3f} p90 {p90:.3f}"


if __name__ == "__main__":
    main()
