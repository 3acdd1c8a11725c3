"""Print the headline numbers of run files as a Markdown table.

python validation/summarise_runs.py results/*.nc
"""

import sys

import xarray as xr

from taichi_sph.theory import shin_froude

DEPTH_FROM_T_STAR = 3.0


def main(paths: list[str]) -> None:
    print(
        "| run | s | nx x nz | D/H | Fr_H dense | Fr_H light | Shin Fr_H | h/H dense | h/D dense "
        "| front t*=2.55 (m) | front t*=4.95 (m) | steps | wall (s) | status |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for path in paths:
        ds = xr.open_dataset(path)
        a = ds.attrs
        depth = ds.current_depth.sel(current="dense").where(ds.t_star >= DEPTH_FROM_T_STAR).mean()
        h = float(depth)
        front = ds.front_position.sel(current="dense")
        fr = ds.froude_number
        print(
            f"| {path.split('/')[-1]} | {a['density_ratio']:.3f} | {a['nx']} x {a['nz']} | "
            f"{a['depth_ratio']:g} | {float(fr.sel(current='dense')):.3f} | "
            f"{float(fr.sel(current='light')):.3f} | {float(shin_froude(a['depth_ratio'])):.3f} | "
            f"{h / a['tank_depth']:.3f} | {h / a['lock_depth']:.3f} | "
            f"{float(front.sel(t_star=2.55)):.3f} | {float(front.sel(t_star=4.95)):.3f} | "
            f"{a['steps']} | {a['wall_time']:.0f} | {a['status']} |"
        )


if __name__ == "__main__":
    main(sys.argv[1:])
