"""ParaView/VTK export of a run file: one PolyData file (``.vtp``) per stored particle
state and one ImageData file (``.vti``) of the gridded profiles per output time, each
series with a ``.pvd`` collection ParaView opens as a time series.

The tank's vertical plane is VTK's x-z plane (``y = 0``), so ``z`` stays up. Particle
files hold every fluid and wall particle as a vertex, with point data ``phase``
(0 light, 1 dense, 2 wall), ``wall`` (1 for wall particles), ``pressure`` (Pa),
``density`` (kg m-3), ``velocity`` (m s-1, a vector), ``mass`` (kg m-1) and
``smoothing_length`` (m); walls have NaN pressure, density, mass and smoothing length.
Profile files hold ``pressure`` and ``dense_fraction`` as cell data of the fixed
profile grid. Timesteps in the ``.pvd`` files are t*. Written by hand (VTK's XML
format, base64 binary), so exporting needs no VTK installation.
"""

from __future__ import annotations

import base64
import os
from pathlib import Path

import numpy as np
import xarray as xr

from .errors import ConfigError
from .particle_kinds import ParticleKind
from .result_dataset import PARTICLE_VARIABLES, reached_snapshots, write_bytes_atomic

_VTK_TYPES = {
    np.dtype(np.float32): "Float32",
    np.dtype(np.float64): "Float64",
    np.dtype(np.int8): "Int8",
    np.dtype(np.int32): "Int32",
    np.dtype(np.int64): "Int64",
}


def _data_array(name: str, values: np.ndarray, components: int = 1) -> str:
    """A DataArray in inline binary: base64 of a UInt32 byte count, then the data."""
    values = np.ascontiguousarray(values)
    raw = values.astype(values.dtype.newbyteorder("<"), copy=False).tobytes()
    payload = base64.b64encode(np.uint32(len(raw)).tobytes() + raw).decode("ascii")
    return (
        f'<DataArray type="{_VTK_TYPES[values.dtype]}" Name="{name}" '
        f'NumberOfComponents="{components}" format="binary">{payload}</DataArray>'
    )


def _vtk_file(kind: str, body: str) -> bytes:
    return (
        '<?xml version="1.0"?>\n'
        f'<VTKFile type="{kind}" version="1.0" byte_order="LittleEndian" '
        f'header_type="UInt32">\n{body}\n</VTKFile>\n'
    ).encode()


def particles_vtp(snapshot: xr.Dataset) -> bytes:
    """The ``.vtp`` file of one stored particle state (one ``snapshot`` of a run file)."""
    present = np.isfinite(snapshot.particle_x.values) & (snapshot.particle_phase.values >= 0)
    pick = {name: snapshot[name].values[present] for name in PARTICLE_VARIABLES}
    n = int(present.sum())
    points = np.stack([pick["particle_x"], np.zeros(n), pick["particle_z"]], axis=1)
    velocity = np.stack([pick["particle_u"], np.zeros(n), pick["particle_w"]], axis=1)
    phase = pick["particle_phase"].astype(np.int8)
    point_data = "".join(
        [
            _data_array("phase", phase),
            _data_array("wall", (phase == ParticleKind.BOUNDARY).astype(np.int8)),
            _data_array("pressure", pick["particle_pressure"].astype(np.float32)),
            _data_array("density", pick["particle_density"].astype(np.float32)),
            _data_array("velocity", velocity.astype(np.float32), 3),
            _data_array("mass", pick["particle_mass"].astype(np.float32)),
            _data_array("smoothing_length", pick["particle_smoothing_length"].astype(np.float32)),
        ]
    )
    body = (
        f'<PolyData><Piece NumberOfPoints="{n}" NumberOfVerts="{n}">'
        f"<Points>{_data_array('points', points.astype(np.float32), 3)}</Points>"
        f"<Verts>{_data_array('connectivity', np.arange(n, dtype=np.int64))}"
        f"{_data_array('offsets', np.arange(1, n + 1, dtype=np.int64))}</Verts>"
        f'<PointData Scalars="phase" Vectors="velocity">{point_data}</PointData>'
        "</Piece></PolyData>"
    )
    return _vtk_file("PolyData", body)


def profiles_vti(ds: xr.Dataset, t_star: float) -> bytes:
    """The ``.vti`` file of the gridded profiles at output time ``t_star``."""
    x, z = ds.x.values, ds.z.values
    dx = float(x[1] - x[0]) if len(x) > 1 else 1.0
    dz = float(z[1] - z[0]) if len(z) > 1 else 1.0
    one = ds.sel(t_star=t_star)
    extent = f"0 {len(x)} 0 0 0 {len(z)}"
    cell_data = "".join(
        _data_array(name, one[name].values.astype(np.float32).ravel())
        for name in ("pressure", "dense_fraction")
    )
    body = (
        f'<ImageData WholeExtent="{extent}" Origin="{x[0] - dx / 2} 0 {z[0] - dz / 2}" '
        f'Spacing="{dx} 1 {dz}"><Piece Extent="{extent}">'
        f'<CellData Scalars="dense_fraction">{cell_data}</CellData></Piece></ImageData>'
    )
    return _vtk_file("ImageData", body)


def _collection(entries: list[tuple[float, str]]) -> bytes:
    sets = "\n".join(
        f'<DataSet timestep="{t!r}" group="" part="0" file="{name}"/>' for t, name in entries
    )
    return _vtk_file("Collection", f"<Collection>\n{sets}\n</Collection>")


def export_vtk(run_file: str | os.PathLike, folder: str | os.PathLike) -> list[Path]:
    """Write ``folder/particles_t<t*>.vtp`` per snapshot with ``particles.pvd``, and
    ``folder/profiles_t<t*>.vti`` per output time with ``profiles.pvd``; returns the
    ``.pvd`` files (then the others)."""
    with xr.open_dataset(run_file, engine="netcdf4") as ds:
        ds = ds.load()
    missing = [name for name in ("particle_u", "particle_mass") if name not in ds]
    if missing:
        raise ConfigError(
            f"{run_file} stores no {', '.join(missing)} (made before version 0.4.0): "
            "rerun it to export its particles"
        )
    folder = Path(folder)
    written: list[Path] = []
    series = {"particles": [], "profiles": []}
    for t in reached_snapshots(ds):
        name = f"particles_t{t:08.3f}.vtp"
        written.append(write_bytes_atomic(particles_vtp(ds.sel(snapshot=t)), folder / name))
        series["particles"].append((t, name))
    finished = np.isfinite(ds.kinetic_energy.values)
    for t in ds.t_star.values[finished]:
        name = f"profiles_t{float(t):08.3f}.vti"
        written.append(write_bytes_atomic(profiles_vti(ds, float(t)), folder / name))
        series["profiles"].append((float(t), name))
    collections = [
        write_bytes_atomic(_collection(entries), folder / f"{kind}.pvd")
        for kind, entries in series.items()
    ]
    return collections + written
