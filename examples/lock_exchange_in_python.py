# %% [markdown]
# # A lock exchange from Python
#
# The same run as `taichi-sph run lock-exchange --scheme improved`, from a notebook
# or a script: build the configuration, run it with a progress bar, and query the
# result with xarray. It is small (80 x 8 particles to t* = 1.5: seconds on a
# laptop); raise `nx` and `t_star_end` for results worth keeping.
#
# Open it as a notebook with jupytext, or run it: `python examples/lock_exchange_in_python.py`.

# %%
import matplotlib

matplotlib.use("Agg")  # headless; drop this line in a notebook

import taichi_sph
from taichi_sph import CaseConfig, OutputConfig, SimulationConfig, scheme_preset

config = SimulationConfig(
    case=CaseConfig(nx=80, density_light=910.0, density_heavy=1000.0),
    scheme=scheme_preset("improved"),
    output=OutputConfig(t_star_end=1.5, output_interval=0.1, snapshot_t_star=(0.0, 1.5)),
)
result = taichi_sph.run(config, progress=True)
ds = result.dataset
print(result.status, f"{result.steps} steps in {result.wall_seconds:.1f} s")

# %% [markdown]
# Every variable has its units and meaning in its attributes; fronts are metres from
# the gate, along the dimensionless time `t_star`.

# %%
print(ds.front_position.attrs["long_name"], "in", ds.front_position.attrs["units"])
dense_front = ds.front_position.sel(current="dense")
print(dense_front.to_pandas().tail())

# %%
axes = ds.front_position.plot.line(x="t_star", hue="current")
axes[0].figure.savefig("fronts.png", dpi=100)

# %% [markdown]
# The stored particle states draw as a picture of the tank (coloured by speed here).

# %%
figure = taichi_sph.snapshot_figure(ds, 1.5, colour="speed")
figure.savefig("snapshot.png", dpi=100)

# %% [markdown]
# Results save as netCDF (CF-1.10), readable by xarray, ParaView's NetCDF reader and
# the rest of the field's tools; `taichi-sph export` turns them into VTK files.

# %%
taichi_sph.write_dataset(ds, "lock_exchange.nc")
