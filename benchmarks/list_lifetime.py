"""What decides how often the neighbour lists fall due: at each of the next re-sorts
after a warm-up, the list radius, the widest support and how far the fastest particles
(and the bulk) had moved since the last sort, in particle spacings dp; then where the
fastest particles are and how fast they move against ``sqrt(g'H)``.

    python benchmarks/list_lifetime.py --nx 300 --scheme paper --warmup 2000

The lists are due once the widest support plus twice the farthest path since the sort
outgrow the list radius (``FluidNeighbourhood.decide_sort``), so the fastest few
particles set the re-sort rate. The s = 0.91 lock exchange straight after gate
removal, as the bench runs it (docs/performance.md, "Where the throughput issue
stands").
"""

import argparse

import numpy as np

from taichi_sph.config import CaseConfig, RuntimeConfig, SimulationConfig, scheme_preset
from taichi_sph.solver import Solver


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nx", type=int, default=300, help="resolution (default 300 x 30)")
    parser.add_argument("--scheme", default="paper", help="preset (default paper)")
    parser.add_argument("--warmup", type=int, default=2000, help="steps before watching")
    parser.add_argument("--sorts", type=int, default=10, help="re-sorts to watch")
    parser.add_argument("--fastest", type=int, default=10, help="fastest particles listed")
    args = parser.parse_args()
    case = CaseConfig(nx=args.nx, density_light=910.0, density_heavy=1000.0)
    solver = Solver(
        SimulationConfig(
            case=case,
            scheme=scheme_preset(args.scheme, settle_steps=0),
            runtime=RuntimeConfig(),
        )
    )
    solver.remove_gate()
    for _ in range(args.warmup):
        solver.step()
    neighbourhood, dp = solver.neighbourhood, solver.parameters.particle_spacing
    sort, rows = neighbourhood.sort, []

    def watched_sort(then: object) -> None:
        moved = np.sort(solver.fluid.displacement.to_numpy())[::-1]
        h = solver.fluid.smoothing_length.to_numpy()
        rows.append(
            (solver.step_count, neighbourhood.list_radius / dp, 2 * h.max() / dp)
            + (2 * np.percentile(h, 99.9) / dp, moved[0] / dp, moved[1] / dp)
            + (np.percentile(moved, 99.9) / dp, np.median(moved) / dp)
        )
        sort(then)

    neighbourhood.sort = watched_sort
    first = solver.step_count
    while len(rows) < args.sorts:
        solver.step()
    neighbourhood.sort = sort
    print(
        f"{args.nx} x {case.nz} {args.scheme}: {args.sorts} re-sorts in "
        f"{solver.step_count - first} steps after {args.warmup} (t = {solver.time:.3f} s)"
    )
    labels = ("radius", "2h_max", "2h_99.9", "path_1", "path_2", "path_99.9", "path_median")
    print("  step  " + "  ".join(labels) + "  (dp)")
    for step, *spans in rows:
        cells = (f"{value:{len(label)}.4f}" for label, value in zip(labels, spans, strict=True))
        print(f"{step:6d}  " + "  ".join(cells))
    u = np.sqrt(case.reduced_gravity * case.tank_depth)
    x = solver.fluid.position.to_numpy()
    speed = np.linalg.norm(solver.fluid.velocity.to_numpy(), axis=1)
    print(
        f"speed / sqrt(g'H) (= {u:.3f} m/s): median {np.median(speed) / u:.3f}, "
        f"99.9th percentile {np.percentile(speed, 99.9) / u:.3f}; the fastest:"
    )
    for i in np.argsort(-speed)[: args.fastest]:
        print(f"  x {x[i, 0]:.4f} m  z {x[i, 1]:.4f} m  |v| {speed[i] / u:.2f} sqrt(g'H)")


if __name__ == "__main__":
    main()
