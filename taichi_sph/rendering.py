"""Headless pictures of stored particle states (matplotlib's Agg backend: no
display, GPU or Vulkan needed)."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402
from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter  # noqa: E402

from .config import ConfigError  # noqa: E402
from .figures import require  # noqa: E402
from .parameters import derive  # noqa: E402
from .particle_kinds import ParticleKind  # noqa: E402
from .result_dataset import (  # noqa: E402
    config_attributes,
    reached_snapshots,
    snapshot_time,
)
from .theory import BENJAMIN_MAX_DISSIPATION_DEPTH  # noqa: E402

PHASE_COLOURS = {
    ParticleKind.LIGHT: "#4a90d9",
    ParticleKind.DENSE: "#c0392b",
    ParticleKind.BOUNDARY: "#7f7f7f",
}
"""Light fluid blue, dense fluid red, boundary grey."""
COLOUR_FIELDS = {
    "phase": ("particle_phase", None, None),
    "pressure": ("particle_pressure", "pressure", "Pa"),
    "speed": ("particle_speed", "speed", "m s-1"),
    "density": ("particle_density", "density", "kg m-3"),
}
FIGURE_WIDTH = 12.0
"""Inches; the tank is drawn at equal aspect across this width."""


def case_title(ds: xr.Dataset) -> str:
    """Case line: densities, s, D/H, resolution."""
    a = ds.attrs
    return (
        f"{a.get('case', 'run')}: rho1 = {a.get('density_light', float('nan')):g}, "
        f"rho2 = {a.get('density_heavy', float('nan')):g} kg m-3, "
        f"s = {a.get('density_ratio', float('nan')):.3f}, D/H = {a.get('depth_ratio', 1):g}, "
        f"{a.get('nx', '?')} x {a.get('nz', '?')}"
    )


def snapshot_figure(ds: xr.Dataset, t_star: float, colour: str = "phase") -> plt.Figure:
    """Particles of the snapshot at ``t_star`` (:class:`TimeNotStored` if there is none)
    as dots sized to the resolution."""
    if colour not in COLOUR_FIELDS:
        raise ConfigError(f"colour must be one of {', '.join(COLOUR_FIELDS)}, got {colour!r}")
    variable, label, units = COLOUR_FIELDS[colour]
    require(ds, ("particle_x", "particle_z", "particle_phase", variable), "a snapshot")
    if "snapshot" not in ds.dims or ds.sizes["snapshot"] == 0:
        raise ConfigError("the run stored no particle snapshots")
    snap = ds.sel(snapshot=snapshot_time(ds, t_star))
    x = snap.particle_x.values
    z = snap.particle_z.values
    phase = snap.particle_phase.values
    keep = np.isfinite(x) & (phase >= 0)
    x, z, phase = x[keep], z[keep], phase[keep]
    length = float(ds.attrs.get("tank_length", np.nanmax(x)))
    depth = float(ds.attrs.get("tank_depth", np.nanmax(z)))
    dp = float(ds.attrs.get("particle_spacing", length / 100))
    height = max(2.0, FIGURE_WIDTH * depth / length * 1.6 + 1.2)
    fig, ax = plt.subplots(figsize=(FIGURE_WIDTH, height), constrained_layout=True)
    ax.set_xlim(-0.02 * length, 1.02 * length)
    ax.set_ylim(-0.1 * depth, 1.1 * depth)
    ax.set_aspect("equal")
    points_per_metre = 72.0 * FIGURE_WIDTH * 0.9 / (1.04 * length)
    size = (0.9 * dp * points_per_metre) ** 2
    boundary = phase == ParticleKind.BOUNDARY
    ax.scatter(
        x[boundary], z[boundary], s=size / 9, c=PHASE_COLOURS[ParticleKind.BOUNDARY], linewidths=0
    )
    fluid = ~boundary
    if colour == "phase":
        for kind in (ParticleKind.LIGHT, ParticleKind.DENSE):
            chosen = phase == kind
            ax.scatter(
                x[chosen],
                z[chosen],
                s=size,
                c=PHASE_COLOURS[kind],
                linewidths=0,
                label=kind.name.lower(),
            )
        ax.legend(loc="upper right", fontsize=8, markerscale=2, framealpha=0.8)
    else:
        values = snap[variable].values[keep][fluid]
        dots = ax.scatter(x[fluid], z[fluid], s=size, c=values, cmap="viridis", linewidths=0)
        fig.colorbar(dots, ax=ax, label=f"{label} ({units})", shrink=0.8)
    lock = float(ds.attrs.get("lock_depth", depth))
    for fraction, style in ((0.5, "--"), (BENJAMIN_MAX_DISSIPATION_DEPTH, ":")):
        ax.axhline(fraction * lock, color="k", lw=0.8, ls=style, alpha=0.7)
        ax.text(0.005 * length, fraction * lock, f" {fraction:g} D", va="bottom", fontsize=7)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.set_title(f"{case_title(ds)}, t* = {float(snap.snapshot):.2f}", fontsize=10)
    return fig


def frame_dataset(config, t_star: float, arrays: dict[str, np.ndarray]) -> xr.Dataset:
    """A one-snapshot dataset of particle arrays, enough for :func:`snapshot_figure`."""
    data = {name: (("snapshot", "particle"), values[None, :]) for name, values in arrays.items()}
    attrs = config_attributes(config, derive(config))
    return xr.Dataset(data, coords={"snapshot": [t_star]}, attrs=attrs)


class FrameWriter:
    """Writes a PNG of each snapshot while a run goes (``taichi-sph run --frames DIR``)."""

    def __init__(self, config, out_dir: str | os.PathLike, colour: str = "phase") -> None:
        self.config = config
        self.out_dir = Path(out_dir)
        self.colour = colour
        self.written: list[Path] = []

    def __call__(self, t_star: float, arrays: dict[str, np.ndarray]) -> None:
        fig = snapshot_figure(frame_dataset(self.config, t_star, arrays), t_star, self.colour)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        path = self.out_dir / f"frame_{self.colour}_t{t_star:05.2f}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        self.written.append(path)


def save_snapshots(
    run_path: str | os.PathLike,
    out_dir: str | os.PathLike,
    t_star: float | None = None,
    colour: str = "phase",
    movie: str | os.PathLike | None = None,
) -> list[Path]:
    """Render the snapshot at ``t_star`` (:class:`TimeNotStored` if there is none) or all
    of them to PNG files in the folder ``out_dir``, named with the time drawn; or, for
    one ``t_star``, to ``out_dir`` itself if it names a ``.png`` file that is not a
    folder. With ``movie``, also an animated GIF of all snapshots. Returns the files
    written."""
    out_dir = Path(out_dir)
    one_file = out_dir.suffix.lower() == ".png" and not out_dir.is_dir()
    if one_file and t_star is None:
        raise ConfigError(
            f"{out_dir} names one PNG file: give --t-star for one snapshot, or a folder"
            " for all of them"
        )
    with xr.open_dataset(run_path, engine="netcdf4") as ds:
        require(ds, ("particle_x", "particle_z", "particle_phase"), "snapshots")
        ds = ds.load()
    if "snapshot" not in ds.dims:
        raise ConfigError("the run stored no particle snapshots")
    times = reached_snapshots(ds) if t_star is None else [snapshot_time(ds, t_star)]
    if not times:
        raise ConfigError(f"the run reached none of its snapshots: {ds.attrs.get('status')}")
    (out_dir.parent if one_file else out_dir).mkdir(parents=True, exist_ok=True)
    stem = Path(run_path).stem
    written = []
    for t in times:
        fig = snapshot_figure(ds, t, colour)
        path = out_dir if one_file else out_dir / f"{stem}_{colour}_t{t:05.2f}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    if movie is not None:
        written.append(save_movie(ds, Path(movie), colour))
    return written


def _movie_writer(path: Path, fps: float):
    """GIF through Pillow; MP4 (H.264) through the ffmpeg that imageio-ffmpeg ships."""
    suffix = path.suffix.lower()
    if suffix == ".gif":
        return PillowWriter(fps=fps)
    if suffix == ".mp4":
        try:
            import imageio_ffmpeg
        except ModuleNotFoundError as error:
            raise ConfigError(
                "MP4 movies need imageio-ffmpeg (pip install 'taichi-sph[movies]'); or give a .gif"
            ) from error
        plt.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
        return FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])
    raise ConfigError(f"movies are written as .gif or .mp4; got {path.name}")


def save_movie(ds: xr.Dataset, path: Path, colour: str = "phase", fps: float = 2.0) -> Path:
    """A movie of every stored snapshot (``.gif``, or ``.mp4`` with imageio-ffmpeg);
    ``--snapshot-every`` stores enough of them to animate."""
    writer = _movie_writer(path, fps)
    frames = []
    for t in reached_snapshots(ds):
        fig = snapshot_figure(ds, t, colour)
        fig.canvas.draw()
        frames.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
        plt.close(fig)
    height, width = frames[0].shape[:2]
    fig = plt.figure(figsize=(width / 100, height / 100), dpi=100)
    axes = fig.add_axes((0, 0, 1, 1))
    axes.axis("off")
    image = axes.imshow(frames[0])

    def show(k: int):
        image.set_data(frames[k])
        return (image,)

    animation = FuncAnimation(fig, show, frames=len(frames), blit=True)
    path.parent.mkdir(parents=True, exist_ok=True)
    animation.save(path, writer=writer)
    plt.close(fig)
    return path
