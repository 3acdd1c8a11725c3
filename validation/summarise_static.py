"""Print the stored interface disturbance of static two-layer run files as Markdown.

RMS departure of the dense-layer thickness from flat (in particle spacings) and
the share of particles across the initial interface, at t = 0, 6 s and 12.2 s
and the worst up to 12.2 s. Files written before the interface columns were
fixed (the 1 cm profile columns alias at dp = 6.7 mm) hold an inflated RMS
departure: recompute it from their snapshots with validation/static_snapshots.py.

python validation/summarise_static.py results/paper-static/runs/*.nc
"""

import sys

import numpy as np
import xarray as xr

TIMES = (0.0, 6.0, 12.2)
"""Seconds after the start (after settling, where there is any)."""


def main(paths: list[str]) -> None:
    print(
        "| run | scheme | s | nx x nz | "
        + " | ".join(f"t = {t:g} s" for t in TIMES)
        + " | worst to 12.2 s | steps | wall (s) |"
    )
    print("|---|---|---|---|" + "---|" * len(TIMES) + "---|---|---|")
    for path in paths:
        ds = xr.open_dataset(path)
        a = ds.attrs
        dp = a["tank_length"] / a["nx"]
        seconds = ds.time.values
        cells = []
        for t in TIMES:
            k = int(np.argmin(np.abs(seconds - t)))
            cells.append(
                f"{float(ds.interface_rms_departure[k]) / dp:.2f} dp / "
                f"{100 * float(ds.crossed_fraction[k]):.1f} %"
            )
        within = seconds <= TIMES[-1] + 0.3
        worst = (
            f"{float(ds.interface_rms_departure[within].max()) / dp:.2f} dp / "
            f"{100 * float(ds.crossed_fraction[within].max()):.1f} %"
        )
        print(
            f"| {path.split('/')[-1]} | {a['scheme']} | {a['density_ratio']:.3f} | "
            f"{a['nx']} x {a['nz']} | " + " | ".join(cells) + f" | {worst} | {a['steps']} | "
            f"{a['wall_time']:.0f} |"
        )


if __name__ == "__main__":
    main(sys.argv[1:])
