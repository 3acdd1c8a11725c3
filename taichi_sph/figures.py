"""The paper's figures from a study dataset (``study.nc``), each a function that
returns a matplotlib figure. Headless (Agg)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402

from .config import ConfigError  # noqa: E402
from .result_dataset import stored_time  # noqa: E402
from .theory import (  # noqa: E402
    BENJAMIN_MAX_DISSIPATION_DEPTH,
    shin_depth_over_lock,
    shin_froude,
)

SHAPE_T_STAR = 5.7
"""The paper shows the current at t* = 5.7 (its Figs. 3, 8, 10)."""


def require(ds: xr.Dataset, names: tuple[str, ...], what: str) -> None:
    """ConfigError naming the variables ``what`` needs and ``ds`` lacks."""
    missing = [n for n in names if n not in ds.variables]
    if missing:
        source = ds.encoding.get("source", "the dataset")
        raise ConfigError(f"{source} lacks {', '.join(missing)} needed for {what}")


def completed_points(ds: xr.Dataset):
    """Yield ``(density_ratio, resolution, depth_ratio, one_run)`` for completed runs."""
    for s in ds.density_ratio.values:
        for nx in ds.resolution.values:
            for d in ds.depth_ratio.values:
                one = ds.sel(density_ratio=s, resolution=nx, depth_ratio=d)
                if str(one.status.values) == "completed":
                    yield float(s), int(nx), float(d), one


def _full_depth(ds: xr.Dataset) -> xr.Dataset:
    depths = ds.depth_ratio.values
    chosen = 1.0 if 1.0 in depths else depths.max()
    return ds.sel(depth_ratio=chosen)


def current_shapes(ds: xr.Dataset, t_star: float = SHAPE_T_STAR) -> plt.Figure:
    """Dense-fluid fraction at ``t_star`` for each density ratio (rows) and resolution
    (columns), with the 1/2 and 0.347 lock-depth lines (Figs. 3, 10)."""
    require(ds, ("dense_fraction", "status"), "the current-shape figure")
    drawn = stored_time(ds.t_star.values, t_star, "output")
    full = _full_depth(ds)
    ratios, resolutions = full.density_ratio.values, full.resolution.values
    fig, axes = plt.subplots(
        len(ratios),
        len(resolutions),
        squeeze=False,
        sharex=True,
        sharey=True,
        figsize=(4.5 * len(resolutions), 0.75 * len(ratios) + 0.7),
        constrained_layout=True,
    )
    for i, s in enumerate(ratios):
        for j, nx in enumerate(resolutions):
            ax = axes[i, j]
            one = full.sel(density_ratio=s, resolution=nx)
            field = one.dense_fraction.sel(t_star=drawn)
            if str(one.status.values) == "completed":
                ax.pcolormesh(ds.x, ds.z, field, cmap="RdBu_r", vmin=0, vmax=1, shading="auto")
            else:
                ax.text(
                    0.5,
                    0.5,
                    str(one.status.values)[:40],
                    transform=ax.transAxes,
                    ha="center",
                    va="center",
                    fontsize=7,
                )
            depth = float(ds.z.max() + ds.z.min())
            for fraction, style in ((0.5, "--"), (BENJAMIN_MAX_DISSIPATION_DEPTH, ":")):
                ax.axhline(fraction * depth, color="k", lw=0.7, ls=style)
            ax.set_aspect("equal")
            ax.set_title(f"s = {s:g}, {nx} x {nx // 10}", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("x (m)")
    for ax in axes[:, 0]:
        ax.set_ylabel("z (m)")
    fig.suptitle(f"dense fraction at t* = {t_star:g} (dashed: H/2, dotted: 0.347 H)", fontsize=9)
    return fig


def front_convergence(ds: xr.Dataset) -> plt.Figure:
    """Dense-front distance against t* for each resolution, one panel per density ratio,
    with Shin's theoretical slope (Fig. 9)."""
    require(ds, ("front_position", "status"), "the convergence figure")
    full = _full_depth(ds)
    ratios = full.density_ratio.values
    depth_ratio = float(full.depth_ratio)
    fig, axes = plt.subplots(
        1,
        len(ratios),
        squeeze=False,
        sharey=True,
        figsize=(4.2 * len(ratios), 3.4),
        constrained_layout=True,
    )
    depth = tank_depth(ds)
    for ax, s in zip(axes[0], ratios, strict=True):
        for k, nx in enumerate(full.resolution.values):
            one = full.sel(density_ratio=s, resolution=nx)
            if str(one.status.values) == "completed":  # one colour per resolution throughout
                ax.plot(
                    ds.t_star,
                    one.front_position.sel(current="dense"),
                    color=f"C{k}",
                    label=f"{nx} x {nx // 10}",
                )
        t = ds.t_star.values
        ax.plot(
            t,
            float(shin_froude(depth_ratio)) * depth * t,
            "k--",
            lw=1,
            label=f"Shin et al. (Fr_H = {float(shin_froude(depth_ratio)):.3f})",
        )
        ax.set_title(f"s = {s:g}, D/H = {depth_ratio:g}", fontsize=9)
        ax.set_xlabel("t*")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("dense front from gate (m)")
    lines: dict = {}  # every resolution that completed somewhere, not just in the last panel
    for ax in axes[0]:
        for line, label in zip(*ax.get_legend_handles_labels(), strict=True):
            lines.setdefault(label, line)
    axes[0, -1].legend(list(lines.values()), list(lines), fontsize=7)
    return fig


def tank_depth(ds: xr.Dataset) -> float:
    """H from the profile grid (cell centres are symmetric in [0, H])."""
    return float(ds.z.max() + ds.z.min())


def depth_and_froude(ds: xr.Dataset, t_star_from: float = 3.0) -> plt.Figure:
    """Current depth h/D (Fig. 6) and Froude number (Fig. 7) against D/H, the depth
    averaged over t* >= ``t_star_from``, against Shin's and Benjamin's theory."""
    require(ds, ("current_depth", "froude_number", "status"), "the depth and Froude figure")
    lock_fraction = ds.depth_ratio
    depth = ds.current_depth.sel(current="dense").where(ds.t_star >= t_star_from).mean("t_star")
    h_over_d = depth / (lock_fraction * tank_depth(ds))
    fr = ds.froude_number.sel(current="dense")
    a = np.linspace(0.05, 1.0, 100)
    fig, (left, right) = plt.subplots(1, 2, figsize=(9, 3.6), constrained_layout=True)
    for s in ds.density_ratio.values:
        for nx in ds.resolution.values:
            sel = dict(density_ratio=s, resolution=nx)
            ok = (ds.status.sel(**sel) == "completed").values
            if ok.any():
                left.plot(ds.depth_ratio[ok], h_over_d.sel(**sel)[ok], "o", label=f"s={s:g}, {nx}")
                right.plot(ds.depth_ratio[ok], fr.sel(**sel)[ok], "o", label=f"s={s:g}, {nx}")
    left.plot(a, shin_depth_over_lock(a), "k--", label="Shin et al. / Benjamin: h = D/2")
    left.set_xlabel("D/H")
    left.set_ylabel("h / D")
    left.set_ylim(0, 1)
    right.plot(a, shin_froude(a), "k--", label="Shin et al.: Fr_H = sqrt(a(2-a))/2")
    right.plot([1.0], [0.5], "k*", ms=10, label="Benjamin: Fr_H = 1/2")
    right.set_xlabel("D/H")
    right.set_ylabel("Fr_H = U / sqrt(g' H)")
    right.set_ylim(0, 0.7)
    for ax in (left, right):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6)
    return fig


def hydrostatic_pressure(
    ds: xr.Dataset, density_light: float, density_heavy: float, gravity: float = 9.81
) -> xr.DataArray:
    """Column-wise hydrostatic pressure implied by the dense fraction, matched to the
    measured pressure in the top cell of each column (Pa)."""
    rho = density_light + (density_heavy - density_light) * ds.dense_fraction.fillna(0.0)
    dz = float(ds.z.diff("z").mean())
    weight_above = (rho * gravity * dz).isel(z=slice(None, None, -1)).cumsum("z")
    weight_above = weight_above.isel(z=slice(None, None, -1)) - 0.5 * rho * gravity * dz
    top = ds.pressure.isel(z=-1)
    return top + weight_above - weight_above.isel(z=-1)


def pressure_field(
    ds: xr.Dataset, density_ratio: float | None = None, t_star: float = SHAPE_T_STAR
) -> plt.Figure:
    """Pressure at ``t_star`` and its departure from hydrostatic (Fig. 8), for the finest
    completed full-depth run of ``density_ratio`` (default: the smallest ratio)."""
    require(
        ds,
        ("pressure", "dense_fraction", "density_light", "density_heavy", "status"),
        "the pressure figure",
    )
    full = _full_depth(ds)
    s = float(density_ratio if density_ratio is not None else full.density_ratio.min())
    runs = full.sel(density_ratio=s)
    done = [
        nx
        for nx in runs.resolution.values
        if str(runs.sel(resolution=nx).status.values) == "completed"
    ]
    if not done:
        raise ConfigError(f"no completed full-depth run at s = {s:g} for the pressure figure")
    one = runs.sel(resolution=max(done)).sel(t_star=stored_time(ds.t_star.values, t_star, "output"))
    hydro = hydrostatic_pressure(one, float(one.density_light), float(one.density_heavy))
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 4.2), sharex=True, constrained_layout=True)
    mesh = top.pcolormesh(ds.x, ds.z, one.pressure, shading="auto", cmap="viridis")
    fig.colorbar(mesh, ax=top, label="pressure (Pa)")
    deviation = one.pressure - hydro
    finite = np.abs(deviation.values[np.isfinite(deviation.values)])
    limit = (float(np.percentile(finite, 98)) if finite.size else 0.0) or 1.0
    mesh = bottom.pcolormesh(
        ds.x, ds.z, deviation, shading="auto", cmap="RdBu_r", vmin=-limit, vmax=limit
    )
    fig.colorbar(mesh, ax=bottom, label="p - p_hydrostatic (Pa)")
    for ax in (top, bottom):
        ax.set_aspect("equal")
        ax.set_ylabel("z (m)")
    bottom.set_xlabel("x (m)")
    top.set_title(
        f"s = {s:g}, {max(done)} x {max(done) // 10}, t* = {float(one.t_star):.2f}", fontsize=9
    )
    return fig


def static_interface(ds: xr.Dataset) -> plt.Figure:
    """Static two-layer test (Fig. 11): interface RMS departure and the share of
    particles across it, against time, one line per density ratio."""
    require(
        ds,
        ("interface_rms_departure", "crossed_fraction", "time", "status"),
        "the static-interface figure",
    )
    fig, (left, right) = plt.subplots(1, 2, figsize=(9, 3.4), constrained_layout=True)
    for s, nx, _, one in completed_points(ds):
        label = f"s = {s:g}, {nx} x {nx // 10}"
        left.plot(one.time, one.interface_rms_departure * 1000, label=label)
        right.plot(one.time, one.crossed_fraction * 100, label=label)
    left.set_ylabel("RMS interface departure (mm)")
    right.set_ylabel("particles across the interface (%)")
    for ax in (left, right):
        ax.set_xlabel("t (s)")
        ax.axvline(12.2, color="k", ls=":", lw=0.8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return fig
