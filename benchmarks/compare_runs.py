"""Two result files of the same lock exchange (e.g. one on a GPU, one on the CPU): the
front positions and Froude numbers of each, and their largest difference, in m and in
particle spacings. Exits 1 if the fronts differ by more than ``--tolerance`` spacings,
or, with ``--exact``, if any data variable differs at all (two runs on one machine).

    python benchmarks/compare_runs.py lock-cuda.nc lock-cpu.nc --tolerance 2
    python benchmarks/compare_runs.py lock-cuda.nc lock-cuda-again.nc --exact

Runs on two architectures do not give the same bits (other compilers, other orders of
the sums' round-off), and a lock exchange amplifies round-off into particle-scale
differences of the front; the scheme is the same if the fronts stay within a couple
of particle spacings and the Froude numbers within a few per cent.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import xarray as xr


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("first")
    parser.add_argument("second")
    parser.add_argument(
        "--tolerance", type=float, default=2.0, help="particle spacings (default 2)"
    )
    parser.add_argument(
        "--exact", action="store_true", help="also require every data variable to be equal"
    )
    args = parser.parse_args()
    with xr.open_dataset(args.first) as a, xr.open_dataset(args.second) as b:
        differing = [
            name
            for name in a.data_vars
            if name not in b or not np.array_equal(a[name].values, b[name].values, equal_nan=True)
        ]
        print(f"data variables that differ: {', '.join(differing) or 'none'}")
        spacing = float(a.attrs["particle_spacing"])
        common = np.intersect1d(a["t_star"].values, b["t_star"].values)
        worst = 0.0
        for current in range(a.sizes["current"]):
            fa = a["front_position"].isel(current=current).sel(t_star=common).values
            fb = b["front_position"].isel(current=current).sel(t_star=common).values
            both = np.isfinite(fa) & np.isfinite(fb)
            gap = float(np.max(np.abs(fa[both] - fb[both]))) if both.any() else np.nan
            worst = max(worst, gap)
            print(
                f"current {current}: {both.sum()} common output times, largest front "
                f"difference {gap:.4f} m = {gap / spacing:.2f} dp; Froude number "
                f"{float(a['froude_number'][current]):.4f} and "
                f"{float(b['froude_number'][current]):.4f}"
            )
    verdict = "within" if worst <= args.tolerance * spacing else "BEYOND"
    print(f"{verdict} {args.tolerance:g} particle spacings ({spacing:.4f} m)")
    return 0 if verdict == "within" and not (args.exact and differing) else 1


if __name__ == "__main__":
    sys.exit(main())
