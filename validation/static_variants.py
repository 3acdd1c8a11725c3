"""Static two-layer tank with the improved preset and changed fields, one run per variant.

Prints, for each variant, whether the run completed (or how it failed), the worst
RMS interface departure (particle spacings) and the worst share of particles
across the initial interface.

python validation/static_variants.py --light 910 --nx 300 --seconds 3 \\
    '{}' '{"background_pressure": 0.1}' '{"hydrostatic_split": false, "background_pressure": 0.1}'
"""

import argparse
import json

from taichi_sph.config import CaseConfig, OutputConfig, SimulationConfig, scheme_preset
from taichi_sph.simulation import run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("variants", nargs="+", help="JSON objects of scheme fields to change")
    parser.add_argument("--scheme", default="improved", help="preset the variants start from")
    parser.add_argument("--light", type=float, default=910.0, help="light density, kg m-3")
    parser.add_argument("--nx", type=int, default=300)
    parser.add_argument("--seconds", type=float, default=3.0, help="simulated time, s")
    args = parser.parse_args()
    case = CaseConfig(name="static", nx=args.nx, density_light=args.light)
    dp = case.particle_spacing
    output = OutputConfig(
        t_star_end=args.seconds / case.time_scale, output_interval=0.25, snapshot_t_star=()
    )
    print("| variant | status | RMS departure (dp) | crossed (%) | wall (s) |")
    print("|---|---|---|---|---|")
    for text in args.variants:
        scheme = scheme_preset(args.scheme, **json.loads(text))
        result = run(SimulationConfig(case=case, scheme=scheme, output=output))
        ds = result.dataset
        print(
            f"| {text} | {result.status} | {float(ds.interface_rms_departure.max()) / dp:.2f} | "
            f"{100 * float(ds.crossed_fraction.max()):.2f} | {result.wall_seconds:.0f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
