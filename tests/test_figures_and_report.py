"""The paper's figures and the study report, on a synthetic study dataset of the
DATASET.md schema with known numbers, and on a tiny real study."""

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from taichi_sph import figures
from taichi_sph.cli import main
from taichi_sph.config import ConfigError
from taichi_sph.report import table_rows
from taichi_sph.result_dataset import write_dataset
from taichi_sph.study import run_study

RATIOS = [0.91, 0.95]
RESOLUTIONS = [200, 300]
DEPTHS = [0.5, 1.0]
H = 0.2


def synthetic_study(case: str = "lock-exchange") -> xr.Dataset:
    """Fronts moving at Fr_H = 0.4 (D/H = 1) and 0.3 (D/H = 0.5); depth 0.45 D."""
    t_star = np.round(np.arange(0, 8.01, 0.05), 10)
    x = np.arange(0.005, 2.0, 0.01)
    z = np.arange(0.005, 0.2, 0.01)
    shape = (len(RATIOS), len(RESOLUTIONS), len(DEPTHS))
    fr = np.broadcast_to(np.array([0.3, 0.4]), shape)
    front = fr[..., None, None] * H * t_star * np.ones((2, 1))
    depth = np.broadcast_to(0.45 * np.array(DEPTHS)[:, None, None] * H, (*shape, 2, len(t_star)))
    dense = (x[None, :] < 1.0 + 0.08 * 5.7 * 0.4) & (z[:, None] < 0.09)
    dense_fraction = np.broadcast_to(dense.astype(float), (*shape, len(t_star), len(z), len(x)))
    pressure = 1000 * 9.81 * (0.2 - z)[:, None] * np.ones(len(x))
    status = np.full(shape, "completed", dtype=object)
    status[1, 1, 0] = "failed: density deviates"
    time_scale = np.sqrt(H / (9.81 * (1 - np.array(RATIOS))))
    ds = xr.Dataset(
        {
            "front_position": (
                ("density_ratio", "resolution", "depth_ratio", "current", "t_star"),
                front,
            ),
            "current_depth": (
                ("density_ratio", "resolution", "depth_ratio", "current", "t_star"),
                depth,
            ),
            "froude_number": (
                ("density_ratio", "resolution", "depth_ratio", "current"),
                np.stack([fr, fr], axis=-1),
            ),
            "dense_fraction": (
                ("density_ratio", "resolution", "depth_ratio", "t_star", "z", "x"),
                dense_fraction,
            ),
            "pressure": (
                ("density_ratio", "resolution", "depth_ratio", "t_star", "z", "x"),
                np.broadcast_to(pressure, dense_fraction.shape),
            ),
            "interface_rms_departure": (
                ("density_ratio", "resolution", "depth_ratio", "t_star"),
                np.broadcast_to(1e-4 * t_star, (*shape, len(t_star))),
            ),
            "crossed_fraction": (
                ("density_ratio", "resolution", "depth_ratio", "t_star"),
                np.broadcast_to(1e-3 * t_star, (*shape, len(t_star))),
            ),
            "density_light": (
                ("density_ratio", "resolution", "depth_ratio"),
                np.broadcast_to(1000 * np.array(RATIOS)[:, None, None], shape),
            ),
            "density_heavy": (
                ("density_ratio", "resolution", "depth_ratio"),
                np.full(shape, 1000.0),
            ),
            "status": (("density_ratio", "resolution", "depth_ratio"), status.astype(str)),
        },
        coords={
            "density_ratio": RATIOS,
            "resolution": RESOLUTIONS,
            "depth_ratio": DEPTHS,
            "current": ["dense", "light"],
            "t_star": t_star,
            "x": x,
            "z": z,
            "time": (("density_ratio", "t_star"), time_scale[:, None] * t_star),
        },
        attrs={"study": "synthetic", "case": case, "description": "synthetic", "runs": 8},
    )
    for name in ds.variables:
        ds[name].attrs.setdefault("units", "1")
        ds[name].attrs.setdefault("long_name", name)
    ds["time"] = ds.time.broadcast_like(ds.status).transpose(*ds.status.dims, "t_star")
    return ds.set_coords("time")


@pytest.mark.parametrize(
    "name",
    [
        "current_shapes",
        "front_convergence",
        "depth_and_froude",
        "pressure_field",
        "static_interface",
    ],
)
def test_each_figure_draws_on_a_synthetic_study(name):
    fig = getattr(figures, name)(synthetic_study())
    assert fig.axes and all(ax.has_data() for ax in fig.axes if ax.get_label() != "<colorbar>")


def test_table_matches_the_dataset():
    ds = synthetic_study()
    rows = table_rows(ds)
    assert len(rows) == 7  # eight points, one failed
    full = next(
        r for r in rows if (r.density_ratio, r.resolution, r.depth_ratio) == (0.91, 300, 1.0)
    )
    assert full.froude == pytest.approx(0.4)
    assert full.froude_theory == pytest.approx(0.5)
    assert full.depth_over_h == pytest.approx(0.45)
    assert full.front[0] == pytest.approx(0.4 * H * 2.55)
    half = next(
        r for r in rows if (r.density_ratio, r.resolution, r.depth_ratio) == (0.91, 300, 0.5)
    )
    assert half.front_paper == (0.211, 0.388)
    assert half.depth_over_h == pytest.approx(0.45 * 0.5)


def test_missing_variables_are_named():
    ds = synthetic_study().drop_vars("front_position")
    with pytest.raises(ConfigError, match="lacks front_position"):
        figures.front_convergence(ds)


def test_report_from_a_tiny_real_study(tmp_path, capsys):
    study = tmp_path / "tiny.toml"
    study.write_text(
        'description = "tiny"\ncost = "seconds"\n[base]\n'
        'case = { name = "lock-exchange", nx = 40 }\nscheme = { settle_steps = 20 }\n'
        "output = { t_star_end = 0.3, output_interval = 0.1, snapshot_t_star = [0.0] }\n"
        '[axes]\n"case.depth_ratio" = [0.5, 1.0]\n'
    )
    run_study(study, out=tmp_path / "out", progress=False)
    assert main(["report", str(tmp_path / "out")]) == 0
    report = tmp_path / "out" / "report"
    text = (report / "index.md").read_text()
    assert "| 0.91 | 40 | 1 |" in text
    for png in ("front_convergence", "depth_and_froude"):
        assert (report / f"{png}.png").stat().st_size > 5000
    # the runs end at t* = 0.3: nothing of t* = 5.7 is drawn or tabulated in its place
    assert text.count("Not drawn: no output at t* = 5.7; stored at t* = 0, 0.1, 0.2, 0.3") == 2
    assert not (report / "current_shapes.png").exists()
    row = next(line for line in text.splitlines() if line.startswith("| 0.91 | 40 | 1 |"))
    assert row.rstrip(" |").endswith("- | - | - | -")  # fronts at t* = 2.55 and 4.95
    page = (report / "index.html").read_text()
    assert page.count("data:image/png;base64,") == 2


def test_report_splits_a_swept_scheme(tmp_path):
    # compare-schemes sweeps scheme.name: one table and one figure set per scheme
    paper = synthetic_study()
    better = paper.copy(deep=True)
    better["froude_number"] = better.froude_number * 1.2
    ds = xr.concat([paper, better], dim=pd.Index(["paper", "improved"], name="scheme"))
    ds["status"] = ds.status.transpose(..., "scheme")
    write_dataset(ds, tmp_path / "study.nc")
    assert main(["report", str(tmp_path)]) == 0
    text = (tmp_path / "report" / "index.md").read_text()
    assert "## scheme = paper" in text and "## scheme = improved" in text
    assert text.count("| 0.91 | 300 | 1 | 0.400 |") == 1
    assert text.count("| 0.91 | 300 | 1 | 0.480 |") == 1
    assert (tmp_path / "report" / "current_shapes_scheme-improved.png").is_file()


def test_report_of_something_else_is_one_line(tmp_path, capsys):
    run = tmp_path / "study.nc"
    write_dataset(xr.Dataset({"a": ("x", [1.0])}), run)
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is not a study dataset" in err[0]


def test_the_report_counts_the_studys_points_by_how_they_ended(tmp_path):
    # two runs failed for different reasons count as two; a combination of the
    # coordinates that is no point of the study (empty run_id) is not a missing run
    ds = synthetic_study()
    ds["status"] = ds.status.copy(data=ds.status.values.copy())
    ds["status"][0, 0, 0] = "failed: particles left the tank"
    ds["status"][0, 1, 1] = "missing"
    run_ids = np.full(ds.status.shape, "run", dtype=object)
    run_ids[0, 1, 1] = ""
    ds["run_id"] = (ds.status.dims, run_ids.astype(str))
    write_dataset(ds, tmp_path / "study.nc")
    assert main(["report", str(tmp_path)]) == 0
    text = (tmp_path / "report" / "index.md").read_text()
    expected = "Runs: completed: 5, failed: 2 (1 other combination(s) of the coordinates are not"
    assert expected in text
