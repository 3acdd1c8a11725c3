"""The paper's static two-layer test (its Fig. 11), briefly, in a 0.6 m tank.

The paper finds that this tank does not stay flat; ours does not either: the
walls stir the layers (docs/validation.md). Measured at 60 x 20, s = 0.91:
RMS interface departure 0.3 dp after settling and 2.8 dp at t* = 2, with 5 % and
11 % of the particles across the initial interface.
"""

import numpy as np
import pytest

from taichi_sph.simulation import run

from .helpers import small_config


@pytest.fixture(scope="module")
def static_run():
    config = small_config(
        case={"name": "static", "nx": 60, "tank_length": 0.6},
        scheme={"settle_steps": 1000},
        output={"t_star_end": 2.0, "output_interval": 0.5, "snapshot_t_star": (0.0,)},
    )
    return config, run(config)


def test_static_case_runs_and_records_its_interface(static_run):
    config, result = static_run
    ds = result.dataset
    assert result.completed
    assert ds.attrs["case"] == "static"
    # both layers present in the profile: dense fraction 1 at the bottom, 0 at the top
    first = ds.dense_fraction.isel(t_star=0)
    assert float(first.isel(z=0).mean()) > 0.9 and float(first.isel(z=-1).mean()) < 0.1
    assert np.isfinite(ds.interface_rms_departure).all()
    assert ((ds.crossed_fraction >= 0) & (ds.crossed_fraction <= 1)).all()
    # the layers hold their place on average: the dense layer stays 0.1 m thick
    assert float(ds.interface_height.mean()) == pytest.approx(0.1, abs=config.case.particle_spacing)


@pytest.mark.xfail(
    strict=True,
    reason="paper's scheme: the walls stir the two layers "
    "(measured 2.8 dp RMS, 11 % crossed at t* = 2); the improved preset keeps it flat "
    "(tests/test_improved_scheme.py)",
)
def test_static_two_layer_tank_stays_flat(static_run):
    # Issue 7's target: RMS departure below one particle spacing and under 1 % of
    # the particles across the interface.
    config, result = static_run
    ds = result.dataset
    assert float(ds.interface_rms_departure.max()) < config.case.particle_spacing
    assert float(ds.crossed_fraction.max()) < 0.01
