"""Wall settings tried on the lock exchange itself (s = 0.91, full depth).

python validation/wall_lock_exchange.py --nx 200 --settle 3000 --t-star-end 6
"""

import argparse

from taichi_sph.config import CaseConfig, OutputConfig, SchemeConfig, SimulationConfig
from taichi_sph.simulation import run

SETTINGS = {
    "unit-integral, gap 0.5 (paper)": dict(wall_gap=0.5),
    "unit-integral, gap 1.0": dict(wall_gap=1.0),
    "unit-integral, gap 1.5": dict(wall_gap=1.5),
    "unit-integral, gap 1.75": dict(wall_gap=1.75),
    "unit-integral, gap 2.0": dict(wall_gap=2.0),
    "unnormalised, gap 2.0": dict(wall_gap=2.0, boundary_kernel_normalisation="unnormalised"),
    "unnormalised, gap 2.5": dict(wall_gap=2.5, boundary_kernel_normalisation="unnormalised"),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nx", type=int, default=200)
    parser.add_argument("--settle", type=int, default=3000)
    parser.add_argument("--t-star-end", type=float, default=6.0)
    parser.add_argument("--only", default="", help="comma-separated substrings of settings")
    args = parser.parse_args()
    print(f"{'setting':>32} | {'Fr dense':>8} {'Fr light':>8} {'h/H':>6} {'wall s':>7} | status")
    for label, overrides in SETTINGS.items():
        if args.only and not any(key in label for key in args.only.split(",")):
            continue
        config = SimulationConfig(
            case=CaseConfig(nx=args.nx),
            scheme=SchemeConfig(settle_steps=args.settle, **overrides),
            output=OutputConfig(t_star_end=args.t_star_end, snapshot_t_star=()),
        )
        result = run(config)
        ds = result.dataset
        fr = ds.froude_number.values
        depth = ds.current_depth.sel(current="dense")
        h = float(depth.where(ds.t_star >= 3).mean()) / config.case.tank_depth
        print(
            f"{label:>32} | {fr[0]:8.3f} {fr[1]:8.3f} {h:6.3f} {result.wall_seconds:7.1f} | "
            f"{result.status}",
            flush=True,
        )


if __name__ == "__main__":
    main()
