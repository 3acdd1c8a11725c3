"""The README's ParaView picture: a 200 x 20 lock exchange (s = 0.91, improved preset)
to t* = 3, exported with ``taichi-sph export``, read back by VTK's own XML reader and
drawn headless (matplotlib): particles coloured by speed, walls grey, velocity arrows.

    python validation/vtk_picture.py docs/figures/paraview_export_snapshot.png
"""

import subprocess
import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import vtk  # noqa: E402
from vtk.util.numpy_support import vtk_to_numpy  # noqa: E402


def main(picture: Path) -> None:
    with tempfile.TemporaryDirectory() as folder:
        run_file = Path(folder) / "run.nc"
        subprocess.run(
            [
                "taichi-sph",
                "run",
                "lock-exchange",
                "--scheme",
                "improved",
                "--nx",
                "200",
                "--t-star-end",
                "3",
                "--snapshots",
                "3",
                "--quiet",
                "--out",
                str(run_file),
            ],
            check=True,
        )
        subprocess.run(
            ["taichi-sph", "export", str(run_file), "--vtk", f"{folder}/vtk"], check=True
        )
        reader = vtk.vtkXMLPolyDataReader()
        reader.SetFileName(f"{folder}/vtk/particles_t0003.000.vtp")
        reader.Update()
        data = reader.GetOutput()
    points = vtk_to_numpy(data.GetPoints().GetData())
    velocity = vtk_to_numpy(data.GetPointData().GetArray("velocity"))
    wall = vtk_to_numpy(data.GetPointData().GetArray("wall")) == 1
    x, z, u, w = points[:, 0], points[:, 2], velocity[:, 0], velocity[:, 2]
    fig, ax = plt.subplots(figsize=(12, 2.2), constrained_layout=True)
    ax.scatter(x[wall], z[wall], s=1, c="0.6", linewidths=0)
    dots = ax.scatter(x[~wall], z[~wall], s=4, c=np.hypot(u, w)[~wall], cmap="viridis")
    every = np.flatnonzero(~wall)[::7]
    ax.quiver(x[every], z[every], u[every], w[every], scale=2.0, width=0.0012, color="w")
    fig.colorbar(dots, ax=ax, label="speed (m/s)", shrink=0.9, pad=0.01)
    ax.set_aspect("equal")
    ax.set_xlim(-0.05, 2.05)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.set_title(
        "particles_t0003.000.vtp as VTK's vtkXMLPolyDataReader reads it: 200 x 20, s = 0.91, "
        "improved preset, t* = 3",
        fontsize=9,
    )
    fig.savefig(picture, dpi=120)
    print(f"wrote {picture}")


if __name__ == "__main__":
    main(Path(sys.argv[1]))
