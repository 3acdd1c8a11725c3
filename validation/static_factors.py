"""Which ingredient keeps a near-unity two-layer tank flat: one change at a time.

Static two-layer tank (heavy bottom half, light top half, at rest), 0.6 m x 0.2 m
at 60 x 20, s = 0.976 by default, run to ``--seconds``. For each variant prints
the worst RMS interface departure (dp), the worst share of particles across the
initial interface, the rms speed and the rms departure of the pressure from
hydrostatic at the end (Pa, against the buoyancy scale (rho2 - rho1) g H).

python validation/static_factors.py --seconds 6 [--only improved]
"""

import argparse
import time

import numpy as np

from taichi_sph.config import CaseConfig, OutputConfig, SimulationConfig, scheme_preset
from taichi_sph.initial_conditions import hydrostatic_pressure
from taichi_sph.simulation import run

VARIANTS = {
    "paper": ("paper", {"settle_steps": 2000}),
    "paper, multiphase pressure form": (
        "paper",
        {"settle_steps": 2000, "pressure_gradient": "multiphase"},
    ),
    "paper, no Shepard": ("paper", {"settle_steps": 2000, "shepard_interval": 0}),
    "paper, dummy walls": (
        "paper",
        {"settle_steps": 0, "wall_model": "dummy", "background_pressure": 0.2},
    ),
    "improved": ("improved", {}),
    "improved, no hydrostatic split, p_b = 0.2 (0.2.0's improved)": (
        "improved",
        {"hydrostatic_split": False, "background_pressure": 0.2},
    ),
    "improved, Monaghan pressure form": ("improved", {"pressure_gradient": "monaghan"}),
    "improved, no shifting": ("improved", {"particle_shifting": 0.0}),
    "improved, repulsive walls (2000 settling steps)": (
        "improved",
        {"wall_model": "repulsive", "settle_steps": 2000},
    ),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=6.0, help="simulated time, s")
    parser.add_argument("--light", type=float, default=976.0, help="light density, kg m-3")
    parser.add_argument("--nx", type=int, default=60)
    parser.add_argument("--only", default="", help="run the variants whose label contains this")
    args = parser.parse_args()
    case = CaseConfig(name="static", nx=args.nx, tank_length=0.6, density_light=args.light)
    buoyancy = (case.density_heavy - case.density_light) * case.gravity * case.tank_depth
    output = static_output(case, args.seconds)
    print(
        f"s = {case.density_ratio:.3f}, {case.nx} x {case.nz}, to t = {args.seconds:g} s; "
        f"(rho2 - rho1) g H = {buoyancy:.0f} Pa"
    )
    print(
        "| variant | RMS departure (dp) | crossed (%) | rms speed (m/s) | p noise (Pa) | wall (s) |"
    )
    print("|---|---|---|---|---|---|")
    for label, (preset, changes) in VARIANTS.items():
        if args.only not in label:
            continue
        config = SimulationConfig(case=case, scheme=scheme_preset(preset, **changes), output=output)
        print(f"| {label} | {static_row(config)} |", flush=True)


def static_output(case: CaseConfig, seconds: float) -> OutputConfig:
    """Output every twelfth of ``seconds`` (s) and a snapshot at the end."""
    return OutputConfig(
        t_star_end=seconds / case.time_scale,
        output_interval=seconds / case.time_scale / 12,
        snapshot_t_star=(seconds / case.time_scale,),
    )


def static_row(config: SimulationConfig) -> str:
    """Runs the static tank ``config`` and returns its table cells: worst RMS
    departure (dp), worst share across (%), rms speed (m/s) and pressure departure
    from hydrostatic (Pa) at the end, wall seconds (or the failure)."""
    case, dp = config.case, config.case.particle_spacing
    start = time.perf_counter()
    result = run(config)
    ds = result.dataset
    if not result.completed:
        return f"{result.status} | | | |"
    last = ds.isel(snapshot=-1)
    fluid = last.particle_phase.values < 2
    x, z = last.particle_x.values[fluid], last.particle_z.values[fluid]
    speed = last.particle_speed.values[fluid]
    p = last.particle_pressure.values[fluid]
    dense_depth = np.full_like(x, (case.nz // 2) * dp)
    p_rest = hydrostatic_pressure(
        z, dense_depth, case.tank_depth, case.density_light, case.density_heavy, case.gravity
    )
    return (
        f"{float(ds.interface_rms_departure.max()) / dp:.2f} | "
        f"{100 * float(ds.crossed_fraction.max()):.2f} | "
        f"{np.sqrt(np.mean(speed**2)):.4f} | {np.sqrt(np.mean((p - p_rest) ** 2)):.0f} | "
        f"{time.perf_counter() - start:.0f}"
    )


if __name__ == "__main__":
    main()
