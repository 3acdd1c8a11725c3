"""Interface disturbance of static two-layer runs recomputed from their particle
snapshots, on columns a whole number of particle spacings wide (about 2 cm).

Run files written before this was fixed took ``interface_rms_departure`` on the
fixed 1 cm profile columns; at 300 x 30 (dp = 6.67 mm) those hold one or two particle
columns in turn, which reads as several dp of departure even for a flat lattice.

python validation/static_snapshots.py results/paper-static/runs/*.nc
"""

import sys

import numpy as np
import xarray as xr

from taichi_sph import diagnostics as diag
from taichi_sph.particle_kinds import ParticleKind


def main(paths: list[str]) -> None:
    print("| run | scheme | s | t (s) | RMS departure (dp) | crossed (%) |")
    print("|---|---|---|---|---|---|")
    for path in paths:
        ds = xr.open_dataset(path)
        a = ds.attrs
        dp = a["tank_length"] / a["nx"]
        edges = diag.interface_columns(a["tank_length"], dp)
        interface = (a["nz"] // 2) * dp
        for t_star in ds.snapshot.values:
            one = ds.sel(snapshot=t_star)
            seconds = float(t_star) * float(ds.attrs["time_scale"])
            if not np.isfinite(one.particle_x.values).all():  # a run that failed before it
                print(
                    f"| {path.split('/')[-1]} | {a['scheme']} | {a['density_ratio']:.3f} | "
                    f"{seconds:.1f} | - | - (not reached: {a['status'][:60]}) |"
                )
                continue
            phase = one.particle_phase.values
            fluid = phase != ParticleKind.BOUNDARY
            x, z = one.particle_x.values[fluid], one.particle_z.values[fluid]
            dense = phase[fluid] == ParticleKind.DENSE
            rest = np.where(dense, a["density_heavy"], a["density_light"])
            volume = rest * dp * dp / one.particle_density.values[fluid]
            rms, crossed = diag.interface_departure(x, z, volume, dense, interface, edges)
            print(
                f"| {path.split('/')[-1]} | {a['scheme']} | {a['density_ratio']:.3f} | "
                f"{seconds:.1f} | {rms / dp:.2f} | {100 * crossed:.1f} |"
            )


if __name__ == "__main__":
    main(sys.argv[1:])
