"""``taichi-sph report STUDY_DIR``: the paper's figures and one table of measured
numbers beside the paper's and the theory's, as Markdown and offline HTML.

A study with swept fields beyond density ratio, resolution and depth ratio (for
example ``scheme`` in ``compare-schemes``) gets one table and one set of figures
per value of those fields, one after the other."""

from __future__ import annotations

import base64
import html
import itertools
import os
import re
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import xarray as xr

from . import figures
from .cases import CASE_CLASSES, Case
from .config import ConfigError
from .result_dataset import TimeNotStored, stored_time
from .study import STUDY_DIMS, open_study
from .theory import PAPER, shin_froude

TABLE_T_STAR = (2.55, 4.95)
"""t* of the front distances in the table (the paper's D/H = 0.5 comparison)."""
DEPTH_FROM_T_STAR = 3.0
"""Current depths are averaged over t* >= this (after the initial slump)."""


@dataclass(frozen=True)
class Row:
    """One completed grid point of the table (SI units)."""

    density_ratio: float
    resolution: int
    depth_ratio: float
    froude: float
    froude_light: float
    froude_theory: float
    froude_paper: float
    depth_over_h: float
    depth_over_h_theory: float
    front: tuple[float, float]
    front_paper: tuple[float, float]


def table_rows(ds: xr.Dataset) -> list[Row]:
    """Measured numbers of every completed run with the paper's and theory's values."""
    figures.require(
        ds, ("froude_number", "current_depth", "front_position", "status"), "the report table"
    )
    depth = figures.tank_depth(ds)
    rows = []
    for s, nx, d, one in figures.completed_points(ds):
        mean_depth = float(
            one.current_depth.sel(current="dense").where(ds.t_star >= DEPTH_FROM_T_STAR).mean()
        )
        fronts = tuple(_front_at(one, t) for t in TABLE_T_STAR)
        paper_fr, paper_front = _paper_values(s, d)
        froude = float(one.froude_number.sel(current="dense"))
        rows.append(
            Row(
                s,
                nx,
                d,
                froude,
                float(one.froude_number.sel(current="light")),
                float(shin_froude(d)),
                paper_fr,
                mean_depth / depth,
                0.5 * d,
                fronts,
                paper_front,
            )
        )
    return rows


def _front_at(one: xr.Dataset, t_star: float) -> float:
    """The dense front at ``t_star`` if that time was stored and reached, else NaN."""
    try:
        stored = stored_time(one.t_star.values, t_star, "output")
    except TimeNotStored:
        return float("nan")
    return float(one.front_position.sel(current="dense", t_star=stored))


def _paper_values(s: float, d: float) -> tuple[float, tuple[float, float]]:
    g_reduced_h = np.sqrt(9.81 * (1 - s) * 0.2)
    nan2 = (float("nan"), float("nan"))
    if abs(s - 0.91) > 1e-6:
        return float("nan"), nan2
    if d == 1.0:
        return PAPER["speed_full_depth"] / g_reduced_h, nan2
    if d == 0.5:
        fronts = PAPER["front_half_depth"]
        return PAPER["speed_half_depth"] / g_reduced_h, (fronts[2.55], fronts[4.95])
    return float("nan"), nan2


def _f(value: float, digits: int = 3) -> str:
    return "-" if not np.isfinite(value) else f"{value:.{digits}f}"


TABLE_HEADER = (
    "s",
    "nx",
    "D/H",
    "Fr_H",
    "Fr_H light",
    "Fr_H theory (Shin)",
    "Fr_H paper",
    "h/H",
    "h/H theory",
    "front t*=2.55 (m)",
    "paper",
    "front t*=4.95 (m)",
    "paper",
)


def table_cells(r: Row) -> list[str]:
    """One row of the table as text, in :data:`TABLE_HEADER` order."""
    return [
        f"{r.density_ratio:g}",
        str(r.resolution),
        f"{r.depth_ratio:g}",
        _f(r.froude),
        _f(r.froude_light),
        _f(r.froude_theory),
        _f(r.froude_paper),
        _f(r.depth_over_h),
        _f(r.depth_over_h_theory),
        _f(r.front[0]),
        _f(r.front_paper[0]),
        _f(r.front[1]),
        _f(r.front_paper[1]),
    ]


def markdown_table(rows: list[Row]) -> str:
    """The table as Markdown."""
    head = "| " + " | ".join(TABLE_HEADER) + " |\n" + "|---" * len(TABLE_HEADER) + "|\n"
    lines = ["| " + " | ".join(table_cells(r)) + " |" for r in rows]
    return head + "\n".join(lines) + "\n"


FIGURE_TITLES = {
    "current_shapes": "Current shape at t* = 5.7 (Figs. 3, 10)",
    "front_convergence": "Dense-front distance against t* (Fig. 9)",
    "depth_and_froude": "Current depth and Froude number against D/H (Figs. 6, 7)",
    "pressure_field": "Pressure at t* = 5.7 and departure from hydrostatic (Fig. 8)",
    "static_interface": "Static two-layer tank: interface disturbance (Fig. 11)",
}
"""Title of each :mod:`taichi_sph.figures` function a case may ask for."""


def _cases_of(ds: xr.Dataset) -> list[type[Case]]:
    names = str(ds.attrs.get("case", "lock-exchange")).split(",")
    return [CASE_CLASSES[name] for name in names if name in CASE_CLASSES]


def _figures_for(ds: xr.Dataset) -> dict[str, tuple[str, object]]:
    """The figures the study's cases ask for (``Case.report_figures``), by name."""
    return {
        name: (FIGURE_TITLES[name], getattr(figures, name))
        for case in _cases_of(ds)
        for name in case.report_figures
    }


def study_subsets(ds: xr.Dataset) -> list[tuple[str, xr.Dataset]]:
    """``(label, subset)`` for every combination of the swept fields beyond the
    base dimensions (one ``("", ds)`` when there are none), e.g. ``"scheme = paper"``."""
    extra = [d for d in ds.status.dims if d not in STUDY_DIMS]
    if not extra:
        return [("", ds)]
    subsets = []
    for combo in itertools.product(*(ds[d].values.tolist() for d in extra)):
        where = dict(zip(extra, combo, strict=True))
        label = ", ".join(f"{d} = {v}" for d, v in where.items())
        subsets.append((label, ds.sel(where)))
    return subsets


@dataclass(frozen=True)
class Part:
    """The table and figures of one subset of a study."""

    label: str
    rows: list[Row]
    figures: list[tuple[str, Path | None, str]]
    """``(title, png or None, why not drawn)``."""


def _part(label: str, ds: xr.Dataset, out: Path) -> Part:
    slug = re.sub(r"[^A-Za-z0-9.]+", "-", label).strip("-")
    drawn = []
    for name, (title, make) in _figures_for(ds).items():
        try:
            fig = make(ds)
        except ConfigError as error:
            drawn.append((title, None, str(error)))
            continue
        png = out / (f"{name}_{slug}.png" if slug else f"{name}.png")
        fig.savefig(png, dpi=110)
        plt.close(fig)
        drawn.append((title, png, ""))
    rows = table_rows(ds) if any(case.report_table for case in _cases_of(ds)) else []
    return Part(label, rows, drawn)


def write_report(study_dir: str | os.PathLike) -> Path:
    """Write ``STUDY_DIR/report/index.md`` and ``index.html`` with PNG figures."""
    study_dir = Path(study_dir)
    path = study_dir / "study.nc" if study_dir.is_dir() else study_dir
    if not path.is_file():
        raise ConfigError(f"{path} does not exist; run the study first")
    try:
        ds = open_study(path).load()
    except (OSError, ValueError) as error:
        raise ConfigError(f"{path} is not a study dataset ({error})") from error
    if "status" not in ds or "density_ratio" not in ds.dims:
        raise ConfigError(f"{path} is not a study dataset (no status or density_ratio)")
    out = path.parent / "report"
    out.mkdir(parents=True, exist_ok=True)
    parts = [_part(label, subset, out) for label, subset in study_subsets(ds)]
    study = ds.attrs.get("study", path.parent.name)
    status = _status_line(ds)
    legend = (
        "Fr_H = U / sqrt(g' H) of the dense front (and of the light one); h/H is the dense "
        f"current's mean depth over t* >= {DEPTH_FROM_T_STAR:g}. Theory: Shin, Dalziel & "
        "Linden (2004), h = D/2; paper: its s = 0.91 values at 300 x 30 (SCHEME.md section 4). "
        "A dash: not measured (e.g. a front at a t* the runs did not store or reach)."
    )
    md = [f"# Study `{study}`\n", f"{ds.attrs.get('description', '')}\n", f"Runs: {status}.\n"]
    for part in parts:
        level = "##" if not part.label else "###"
        if part.label:
            md.append(f"## {part.label}\n")
        md.append(f"{level} Measured numbers\n")
        md.append(legend + "\n")
        md.append(markdown_table(part.rows) if part.rows else "No completed lock-exchange runs.\n")
        for title, png, error in part.figures:
            md.append(f"{level} {title}\n")
            md.append(f"![{title}]({png.name})\n" if png else f"Not drawn: {error}\n")
    (out / "index.md").write_text("\n".join(md))
    (out / "index.html").write_text(_html(str(study), md[1], md[2], legend, parts))
    return out / "index.md"


def _status_line(ds: xr.Dataset) -> str:
    """How many of the study's points ended how (``failed: <reason>`` counted as
    ``failed``), and how many combinations of its coordinates are no point of it (an
    empty ``run_id``: a grid with ``[[extra]]`` points is sparse)."""
    statuses = ds.status.values.astype(str).ravel()
    points = np.ones(statuses.shape, dtype=bool)
    if "run_id" in ds:
        points = ds.run_id.values.astype(str).ravel() != ""
    counts = Counter(status.split(":")[0] for status in statuses[points])
    line = ", ".join(f"{status}: {count}" for status, count in sorted(counts.items()))
    others = int((~points).sum())
    if others:
        line += f" ({others} other combination(s) of the coordinates are not in the study)"
    return line


def _html(study: str, description: str, status: str, legend: str, parts: list[Part]) -> str:
    html_parts = [
        f"<html><head><meta charset='utf-8'><title>{html.escape(study)}</title>"
        "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}"
        "table{border-collapse:collapse}td,th{border:1px solid #999;padding:2px 6px}"
        "img{max-width:100%}</style></head><body>",
        f"<h1>Study {html.escape(study)}</h1>",
        f"<p>{html.escape(description)}</p>",
        f"<p>{html.escape(status)}</p>",
    ]
    for part in parts:
        if part.label:
            html_parts.append(f"<h2>{html.escape(part.label)}</h2>")
        html_parts.append(f"<h3>Measured numbers</h3><p>{html.escape(legend)}</p>")
        if part.rows:
            html_parts.append(
                "<table><tr>" + "".join(f"<th>{h}</th>" for h in TABLE_HEADER) + "</tr>"
            )
            for r in part.rows:
                cells = table_cells(r)
                html_parts.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
            html_parts.append("</table>")
        for title, png, error in part.figures:
            html_parts.append(f"<h3>{html.escape(title)}</h3>")
            if png:
                data = base64.b64encode(png.read_bytes()).decode()
                html_parts.append(
                    f"<img alt='{html.escape(title)}' src='data:image/png;base64,{data}'>"
                )
            else:
                html_parts.append(f"<p>Not drawn: {html.escape(error)}</p>")
    html_parts.append("</body></html>")
    return "\n".join(html_parts)
