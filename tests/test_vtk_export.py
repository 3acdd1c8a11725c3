"""ParaView export: the files VTK's own readers read back hold the run file's values."""

import xml.etree.ElementTree as ElementTree

import numpy as np
import pytest
import vtk
import xarray as xr
from vtk.util.numpy_support import vtk_to_numpy

from taichi_sph.cli import main
from taichi_sph.result_dataset import write_dataset


@pytest.fixture(scope="module")
def exported(tiny_reference, tmp_path_factory):
    folder = tmp_path_factory.mktemp("vtk")
    run_file = write_dataset(tiny_reference, folder / "run.nc")
    assert main(["export", str(run_file), "--vtk", str(folder / "vtk")]) == 0
    with xr.open_dataset(run_file) as ds:
        return ds.load(), folder / "vtk"


def read(reader_class, path):
    reader = reader_class()
    reader.SetFileName(str(path))
    reader.Update()
    return reader.GetOutput()


def collection(path) -> list[tuple[float, str]]:
    sets = ElementTree.parse(path).getroot().iter("DataSet")
    return [(float(s.get("timestep")), s.get("file")) for s in sets]


def test_particle_files_hold_every_particle_with_its_state(exported):
    ds, folder = exported
    entries = collection(folder / "particles.pvd")
    assert [t for t, _ in entries] == [float(t) for t in ds.snapshot.values]
    for t, name in entries:
        snap = ds.sel(snapshot=t)
        keep = np.isfinite(snap.particle_x.values)
        data = read(vtk.vtkXMLPolyDataReader, folder / name)
        assert data.GetNumberOfPoints() == keep.sum() == data.GetNumberOfVerts()
        points = vtk_to_numpy(data.GetPoints().GetData())
        np.testing.assert_array_equal(points[:, 0], snap.particle_x.values[keep].astype("f4"))
        np.testing.assert_array_equal(points[:, 2], snap.particle_z.values[keep].astype("f4"))
        arrays = data.GetPointData()
        velocity = vtk_to_numpy(arrays.GetArray("velocity"))
        np.testing.assert_array_equal(velocity[:, 0], snap.particle_u.values[keep].astype("f4"))
        np.testing.assert_array_equal(velocity[:, 2], snap.particle_w.values[keep].astype("f4"))
        phase = vtk_to_numpy(arrays.GetArray("phase"))
        np.testing.assert_array_equal(phase, snap.particle_phase.values[keep])
        wall = vtk_to_numpy(arrays.GetArray("wall")) == 1
        assert wall.any() and np.array_equal(wall, phase == 2)
        for name in ("pressure", "density", "mass", "smoothing_length"):
            values = vtk_to_numpy(arrays.GetArray(name))
            expected = snap[f"particle_{name}"].values[keep].astype("f4")
            np.testing.assert_array_equal(values[~wall], expected[~wall])
            assert np.isnan(values[wall]).all()


def test_profile_files_hold_the_gridded_fields(exported):
    ds, folder = exported
    entries = collection(folder / "profiles.pvd")
    assert [t for t, _ in entries] == [float(t) for t in ds.t_star.values]
    for t, name in entries:
        image = read(vtk.vtkXMLImageDataReader, folder / name)
        assert image.GetDimensions() == (ds.sizes["x"] + 1, 1, ds.sizes["z"] + 1)
        x_low, _, z_low = image.GetOrigin()
        assert x_low == pytest.approx(0.0, abs=1e-12) and z_low == pytest.approx(0.0, abs=1e-12)
        for field in ("pressure", "dense_fraction"):
            cells = vtk_to_numpy(image.GetCellData().GetArray(field))
            stored = ds[field].sel(t_star=t).values.astype("f4").ravel()
            np.testing.assert_array_equal(cells, stored)


def test_a_file_where_the_folder_should_be_is_one_line(tiny_reference, tmp_path, one_line_error):
    run_file = write_dataset(tiny_reference, tmp_path / "run.nc")
    (tmp_path / "vtk").write_text("in the way")
    assert main(["export", str(run_file), "--vtk", str(tmp_path / "vtk")]) == 2
    assert "exists and is not a folder" in one_line_error()
    below = tmp_path / "vtk" / "below"
    assert main(["export", str(run_file), "--vtk", str(below)]) == 2
    assert "cannot write the VTK files into" in one_line_error()


def test_a_failed_runs_unreached_snapshots_are_not_exported(tiny_reference, tmp_path):
    failed = tiny_reference.copy(deep=True)
    failed["particle_x"].loc[{"snapshot": 0.2}] = np.nan
    failed.attrs["status"] = "failed: particles left the tank"
    run_file = write_dataset(failed, tmp_path / "run.nc")
    assert main(["export", str(run_file), "--vtk", str(tmp_path / "vtk")]) == 0
    assert collection(tmp_path / "vtk" / "particles.pvd") == [(0.0, "particles_t0000.000.vtp")]
