"""Energy budget of lock-exchange run files: kinetic over released buoyancy energy.

For each completed full-depth run file under the given study folders, prints the
share of the released buoyancy energy that is kinetic energy at the snapshot
times (1: none lost) and Benjamin's front condition for the measured current
depth (the speed a current of that depth would have without a drag on its
head), and optionally plots the share against resolution.

python validation/energy_budget.py results/compare-schemes results/improved-convergence \\
    --figure docs/figures/energy_budget.png
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import xarray as xr

from taichi_sph import diagnostics as diag
from taichi_sph.report import DEPTH_FROM_T_STAR
from taichi_sph.theory import benjamin_front_froude

SHOWN = (2.55, 5.7)
"""Snapshot times (t*) shown in the table and the figure."""


def buoyancy_energy(ds: xr.Dataset) -> xr.DataArray:
    """The run's ``buoyancy_energy`` along ``t_star`` (J m-1), or, for run files written
    before it existed (version 0.3.0 and older), along ``snapshot`` from the stored
    particle positions, with rest-density masses ``rho2 dp^2`` (within 0.5 % of the
    particles' own)."""
    if "buoyancy_energy" in ds:
        return ds.buoyancy_energy
    a = ds.attrs
    dense = ds.particle_phase.isel(snapshot=0).values == 1
    mass = np.full(int(dense.sum()), a["density_heavy"] * a["particle_spacing"] ** 2)
    values = [
        diag.buoyancy_energy(
            mass, z[dense], np.ones_like(mass, bool), a["density_ratio"], a["gravity"]
        )
        for z in ds.particle_z.values
    ]
    return xr.DataArray(values, coords={"t_star": ds.snapshot.values}, dims="t_star")


def kinetic_over_released_at(ds: xr.Dataset, t_star: float) -> float:
    """Kinetic energy over the buoyancy energy released by ``t_star`` (a snapshot time)."""
    buoyancy = buoyancy_energy(ds)
    kinetic = ds.kinetic_energy.sel(t_star=buoyancy.t_star)
    ratio = diag.kinetic_over_released(kinetic.values, buoyancy.values)
    return float(ratio[list(buoyancy.t_star.values).index(t_star)])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("studies", nargs="+", type=Path, help="study output folders")
    parser.add_argument("--figure", type=Path, help="PNG of the share against resolution")
    args = parser.parse_args()
    rows: dict[tuple[str, float, int], tuple[float, ...]] = {}
    for folder in args.studies:
        for path in sorted((folder / "runs").glob("*.nc")):
            with xr.open_dataset(path) as ds:
                a = ds.attrs
                if a["status"] != "completed" or a["depth_ratio"] != 1.0:
                    continue
                key = (a["scheme"], round(a["density_ratio"], 3), int(a["nx"]))
                depth = ds.current_depth.sel(current="dense").where(ds.t_star >= DEPTH_FROM_T_STAR)
                depth_ratio = float(depth.mean()) / a["tank_depth"]
                rows[key] = (
                    float(ds.froude_number.sel(current="dense")),
                    depth_ratio,
                    float(benjamin_front_froude(depth_ratio)),
                    *(kinetic_over_released_at(ds, t) for t in SHOWN),
                )
    shares = " | ".join(f"KE / released, t* = {t}" for t in SHOWN)
    print(f"| scheme | s | nx | Fr_H dense | h/H | Benjamin's Fr_H at that h | {shares} |")
    print("|---|---|---|---|---|---|" + "---|" * len(SHOWN))
    for (scheme, s, nx), (fr, depth, front, *kept) in sorted(rows.items()):
        cells = " | ".join(f"{v:.2f}" for v in kept)
        print(f"| {scheme} | {s} | {nx} | {fr:.3f} | {depth:.2f} | {front:.3f} | {cells} |")
    if args.figure:
        figure, axes = plt.subplots(1, len(SHOWN), figsize=(9, 3.5), sharey=True)
        for ax, (k, t) in zip(axes, enumerate(SHOWN), strict=True):
            for s in sorted({key[1] for key in rows if key[0] == "improved"}):
                nx = sorted(key[2] for key in rows if key[:2] == ("improved", s))
                ax.plot(nx, [rows[("improved", s, n)][3 + k] for n in nx], "o-", label=f"s = {s}")
            ax.axhline(1.0, color="k", ls="--", lw=0.8)
            ax.set(title=f"t* = {t}", xlabel="particles along the tank (nx)")
        axes[0].set_ylabel("kinetic / released buoyancy energy")
        axes[0].legend()
        figure.suptitle("Improved preset, full depth: energy kept by the currents (1: none lost)")
        figure.tight_layout()
        figure.savefig(args.figure, dpi=120)
        print(f"wrote {args.figure}")


if __name__ == "__main__":
    main()
