"""A lid that density diffusion cannot open (``wall_pressure_floor``).

The leak, reproduced in the conditions of a real run: a full-depth lock exchange at
s = 0.976, 200 x 20, the improved preset of 0.6 at ``sound_speed_factor = 5`` with
density diffusion 0.1 and no Shepard filter (the 0.7 preset is that with the Shepard
filter and the floor). Diffusion and shifting together let the tank's
mean density drift down (0.95 % above rest at the start, 0.59 % at t* = 7), so the
pressure under the lid falls towards ``-p_b``, where the pair sums see zero; the lid's
dummy walls, which push but never pull, then stop pushing, and a particle leaves
the tank through the lid. When it leaves is chaotic, set by round-off: step 9,728,
t = 6.82 s (t* = 7.4) on the Intel Xeon VM; 10,053, 7.05 s (t* = 7.6) on the AMD EPYC
VM; 10,771, 7.56 s (t* = 8.2) there with version 0.8.0, whose pair sums round
otherwise. So both runs go to t* = 10 (the same run with
``wall_pressure_floor = 0.05`` completes it, its top particles at least 0.24 dp under
the lid). Measurements: docs/validation.md 4.10.
"""

import dataclasses
import re

import numpy as np
import pytest

from taichi_sph.config import OutputConfig, SimulationConfig, scheme_preset
from taichi_sph.particle_kinds import ParticleKind
from taichi_sph.simulation import run

from .helpers import small_config


def leaky_lock(**overrides) -> SimulationConfig:
    """The reproduction above, to t* = 10 (``overrides`` on its scheme)."""
    config = small_config(case={"nx": 200, "density_light": 976.0, "density_heavy": 1000.0})
    scheme = scheme_preset(
        "improved-0.6",
        sound_speed_factor=5.0,
        density_diffusion=0.1,
        shepard_interval=0,
        **overrides,
    )
    output = OutputConfig(t_star_end=10.0, snapshot_every=1.0, energy_budget=False)
    return dataclasses.replace(config, scheme=scheme, output=output)


@pytest.fixture(scope="module")
def without_floor():
    return run(leaky_lock())


@pytest.fixture(scope="module")
def with_floor():
    config = leaky_lock(wall_pressure_floor=0.05)
    return config, run(config)


def test_the_lid_leaks_where_the_walls_stop_pushing(without_floor):
    # The reproduction comes first: without a floor a particle leaves through the
    # lid, where the pressure the sums see has fallen to about zero.
    assert not without_floor.completed
    assert "left the tank" in without_floor.status
    first = re.search(r"\(x, z\) = \(([-0-9.]+), ([-0-9.]+)\) m", without_floor.status)
    # through the lid: at its height (the status prints positions to 0.1 mm)
    assert first is not None and float(first.group(2)) >= leaky_lock().case.tank_depth - 0.5e-4


def test_a_pressure_floor_keeps_the_lid_shut(with_floor):
    # With the floor the same run reaches t* = 10 and every fluid particle stays
    # inside, below the lid: the top particles' centres stay at least 0.1 dp under
    # it in every snapshot (a particle at rest sits 0.5 dp under it; measured at
    # least 0.24 dp). The floor is 98 Pa against p_b = 392 Pa here, so it acts only
    # where the lid's pressure has fallen by three quarters of p_b.
    config, result = with_floor
    assert result.completed, result.status
    ds = result.dataset
    depth, dp = config.case.tank_depth, config.case.particle_spacing
    for k in range(ds.sizes["snapshot"]):
        phase = ds.particle_phase[k].values
        fluid = (phase == ParticleKind.LIGHT) | (phase == ParticleKind.DENSE)
        z = ds.particle_z[k].values[fluid]
        assert np.isfinite(z).all() and fluid.sum() == config.case.nx * config.case.nz
        assert depth - z.max() > 0.1 * dp
