"""Two result files of the same lock exchange (e.g. one on a GPU, one on the CPU): the
front positions and Froude numbers of each, and their largest difference, in m and in
particle spacings. Exits 1 if the fronts differ by more than ``--tolerance`` spacings.

    python benchmarks/compare_runs.py lock-cuda.nc lock-cpu.nc --tolerance 2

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
    args = parser.parse_args()
    with xr.open_dataset(args.first) as a, xr.open_dataset(args.second) as b:
        spacing = float(a.attrs["particle_spacing"])
        worst = 0.0
        for current in range(a.sizes["current"]):
            fa = a["front_position"].isel(current=current).values
            fb = b["front_position"].isel(current=current).values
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
    return 0 if verdict == "within" else 1


if __name__ == "__main__":
    sys.exit(main())
