"""The tank's mean density and the pressure under the lid over time, per scheme variant:
what lets density diffusion open the lid (docs/validation.md 4.10).

    python validation/lid_drift.py --nx 200 --s 0.976 \\
        '{"diffusion": {"shepard_interval": 0, "density_diffusion": 0.1}}' ...
    python validation/lid_drift.py --static --s 0.976 '{"diffusion": {...}}' ...

Each argument is a JSON object of variants, name: fields set on the preset
(``--scheme``, default ``improved-0.6``, at ``sound_speed_factor`` 5 unless a variant
sets it). A full-depth lock exchange at ``--nx`` to t* = 8, or with ``--static`` the
static two-layer tank of ``static_factors.py`` (0.6 m x 0.2 m, 60 x 20). Printed per
variant: the status, the dense and light Fr_H (locks), kinetic over released energy at
t* = 2.55 and 5.7 (locks), and at t* = 0, 1, ..., 8 the mean of ``rho/rho0 - 1`` over
the fluid (%), the mean pressure of the top row (Pa; the pair sums see it plus
``p_b``) and the top particle's distance below the lid (dp).
"""

import argparse
import json

import numpy as np
from energy_budget import kinetic_over_released_at

from taichi_sph.config import CaseConfig, OutputConfig, SimulationConfig, scheme_preset
from taichi_sph.particle_kinds import ParticleKind
from taichi_sph.simulation import run


def lid_series(ds, config: SimulationConfig) -> str:
    """``t*: mean density excess (%) / top-row pressure (Pa) / gap (dp)`` per snapshot."""
    depth, dp = config.case.tank_depth, config.case.particle_spacing
    cells = []
    for k in range(ds.sizes["snapshot"]):
        phase = ds.particle_phase[k].values
        fluid = (phase == ParticleKind.LIGHT) | (phase == ParticleKind.DENSE)
        z = ds.particle_z[k].values[fluid]
        if np.isnan(z).all():  # not reached (a failed run)
            continue
        rho0 = np.where(
            phase[fluid] == ParticleKind.DENSE, config.case.density_heavy, config.case.density_light
        )
        excess = 100.0 * (ds.particle_density[k].values[fluid] / rho0 - 1.0).mean()
        top = ds.particle_pressure[k].values[fluid][z > depth - dp].mean()
        cells.append(
            f"{float(ds.snapshot[k]):g}: {excess:+.3f} / {top:.0f} / {(depth - z.max()) / dp:.2f}"
        )
    return "; ".join(cells)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("variants", type=json.loads, nargs="+")
    parser.add_argument("--nx", type=int, default=200)
    parser.add_argument("--s", type=float, default=0.976)
    parser.add_argument("--scheme", default="improved-0.6")
    parser.add_argument("--static", action="store_true")
    args = parser.parse_args()
    if args.static:
        case = CaseConfig(name="static", nx=60, tank_length=0.6, density_light=1000.0 * args.s)
    else:
        case = CaseConfig(nx=args.nx, density_light=1000.0 * args.s, density_heavy=1000.0)
    output = OutputConfig(t_star_end=8.0, snapshot_every=1.0)
    for variants in args.variants:
        for name, fields in variants.items():
            scheme = scheme_preset(args.scheme, **{"sound_speed_factor": 5.0, **fields})
            config = SimulationConfig(case=case, scheme=scheme, output=output)
            result = run(config)
            ds = result.dataset
            speeds = ""
            if result.completed and not args.static:
                fr = ds.froude_number
                kept = [kinetic_over_released_at(ds, t) for t in (2.55, 5.7)]
                speeds = (
                    f"Fr_H {float(fr.sel(current='dense')):.3f} / "
                    f"{float(fr.sel(current='light')):.3f}, KE {kept[0]:.3f} / {kept[1]:.3f}; "
                )
            print(
                f"{name}: {result.status[:90]}; {speeds}{lid_series(ds, config)}; "
                f"{result.wall_seconds:.0f} s",
                flush=True,
            )


if __name__ == "__main__":
    main()
