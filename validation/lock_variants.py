"""Lock exchange with a scheme preset and changed fields, one run per variant.

Writes each run file to OUT_DIR and prints the summarise_runs table row.

python validation/lock_variants.py --light 976 --nx 200 --out /tmp/variants \\
    '{}' '{"background_pressure": 0.5}' '{"particle_shifting": 0}' '{"shepard_interval": 0}'
"""

import argparse
import json
from pathlib import Path

from energy_budget import kinetic_over_released_at

from taichi_sph.config import CaseConfig, OutputConfig, SimulationConfig, scheme_preset
from taichi_sph.result_dataset import write_dataset
from taichi_sph.simulation import run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("variants", nargs="+", help="JSON objects of scheme fields to change")
    parser.add_argument("--scheme", default="improved", help="preset the variants start from")
    parser.add_argument("--light", type=float, default=910.0, help="light density, kg m-3")
    parser.add_argument("--nx", type=int, default=200)
    parser.add_argument("--depth-ratio", type=float, default=1.0)
    parser.add_argument("--out", type=Path, default=Path("results/variants"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    case = CaseConfig(nx=args.nx, density_light=args.light, depth_ratio=args.depth_ratio)
    print(
        "| variant | Fr_H dense | Fr_H light | h/H dense | front t*=2.55, 4.95 (m) "
        "| KE / released, t*=2.55, 5.7 | wall (s) |"
    )
    print("|---|---|---|---|---|---|---|")
    for k, text in enumerate(args.variants):
        config = SimulationConfig(
            case=case,
            scheme=scheme_preset(args.scheme, **json.loads(text)),
            output=OutputConfig(t_star_end=8.0),
        )
        result = run(config)
        write_dataset(result.dataset, args.out / f"variant{k}.nc")
        ds = result.dataset
        if not result.completed:
            print(f"| {text} | {result.status} | | | | | |", flush=True)
            continue
        fr = ds.froude_number
        depth = ds.current_depth.sel(current="dense").where(ds.t_star >= 3.0).mean()
        front = ds.front_position.sel(current="dense")
        print(
            f"| {text} | {float(fr.sel(current='dense')):.3f} | "
            f"{float(fr.sel(current='light')):.3f} | {float(depth) / case.tank_depth:.3f} | "
            f"{float(front.sel(t_star=2.55)):.3f}, {float(front.sel(t_star=4.95)):.3f} | "
            f"{kinetic_over_released_at(ds, 2.55):.3f}, {kinetic_over_released_at(ds, 5.7):.3f} | "
            f"{result.wall_seconds:.0f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
