"""Wall time of one full-depth lock exchange with the improved preset, the figure a user
feels: run it under each version to compare (it uses only the API that 0.3.1 has too).

    python benchmarks/lock_cost.py --nx 400 --light 976 [--factor 5]

Prints the version, the status, the steps, the wall time (s) and the dense Fr_H. Run
nothing else meanwhile; compare versions one after the other on the same machine.
"""

import argparse
import time

import taichi_sph
from taichi_sph import run
from taichi_sph.config import CaseConfig, OutputConfig, SimulationConfig, scheme_preset


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nx", type=int, default=400)
    parser.add_argument("--light", type=float, default=976.0, help="light density, kg m-3")
    parser.add_argument("--factor", type=float, help="sound_speed_factor (default: the preset's)")
    parser.add_argument("--t-star-end", type=float, default=8.0)
    args = parser.parse_args()
    overrides = {} if args.factor is None else {"sound_speed_factor": args.factor}
    config = SimulationConfig(
        case=CaseConfig(nx=args.nx, density_light=args.light),
        scheme=scheme_preset("improved", **overrides),
        output=OutputConfig(t_star_end=args.t_star_end),
    )
    start = time.perf_counter()
    result = run(config)
    wall = time.perf_counter() - start
    ds = result.dataset
    print(
        f"taichi-sph {taichi_sph.__version__}, sound_speed_factor "
        f"{config.scheme.sound_speed_factor:g}: {result.status}, {int(ds.steps)} steps, "
        f"{wall:.1f} s, dense Fr_H {float(ds.froude_number.sel(current='dense')):.3f}",
        flush=True,
    )


if __name__ == "__main__":
    main()
