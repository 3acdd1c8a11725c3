"""The tests' shared small cases (each runs in seconds on 2 cores) and helpers for
comparing runs. Fixtures built on them are in ``conftest.py``."""

import dataclasses
import signal
import struct
from pathlib import Path

import numpy as np
import xarray as xr

from taichi_sph.config import (
    CaseConfig,
    OutputConfig,
    SchemeConfig,
    SimulationConfig,
    scheme_preset,
)
from taichi_sph.initial_conditions import InitialState, build_initial_state
from taichi_sph.interruption import StopRequest
from taichi_sph.walls import TankWalls


def small_config(**sections) -> SimulationConfig:
    """A coarse configuration; ``sections`` override fields, e.g. ``case={"nx": 40}``."""
    base = SimulationConfig(
        case=CaseConfig(nx=100),
        scheme=SchemeConfig(settle_steps=500),
        output=OutputConfig(t_star_end=1.0, output_interval=0.1, snapshot_t_star=(0.0,)),
    )
    return base.replace(**sections)


def improved(config: SimulationConfig, **overrides) -> SimulationConfig:
    """``config`` with the improved preset (overrides on top)."""
    return dataclasses.replace(config, scheme=scheme_preset("improved", **overrides))


def narrow_tank(nx: int = 40, **scheme) -> SimulationConfig:
    """A single-fluid tank 0.4 m long and 0.2 m deep (dp = 0.01 m, 40 x 20 particles)."""
    config = small_config(case={"name": "tank", "nx": nx, "tank_length": 0.4})
    return dataclasses.replace(config, scheme=dataclasses.replace(config.scheme, **scheme))


def static_config(**scheme) -> SimulationConfig:
    """The static two-layer tank, 0.6 m x 0.2 m at 60 x 20, in f64."""
    config = small_config(case={"name": "static", "nx": 60, "tank_length": 0.6})
    return dataclasses.replace(
        config,
        scheme=dataclasses.replace(config.scheme, **scheme),
        runtime=dataclasses.replace(config.runtime, precision="f64"),
    )


def free_block(config: SimulationConfig, jitter: float, seed: int = 3) -> InitialState:
    """Two-phase particle block far from any wall (walls moved 1 m away, none built):
    positions jittered by up to ``jitter`` spacings, densities by up to 0.2 %."""
    base = build_initial_state(config)
    rng = np.random.default_rng(seed)
    dp = config.case.particle_spacing
    position = base.position + rng.uniform(-jitter, jitter, base.position.shape) * dp
    density = base.rest_density * (1 + rng.uniform(-2e-3, 2e-3, len(position)))
    return dataclasses.replace(
        base,
        position=position,
        density=density,
        repulsive_position=np.zeros((0, 2)),
        is_gate=np.zeros(0, bool),
        wall_position=np.zeros((0, 2)),
        tank_walls=TankWalls(left=-1.0, right=3.0, bed=-1.0, lid=1.2, top=1.2),
    )


TINY = small_config(
    case={"nx": 40},
    scheme={"settle_steps": 60},
    output={"t_star_end": 0.2, "output_interval": 0.1, "snapshot_t_star": (0.0, 0.2)},
)
"""160 particles, 60 settling steps, 120 steps in all: Shepard steps at 40, 80, 120."""
TINY_STEPS = 120


def tiny_args(out: Path, *more: str, settle_steps: int = 60) -> list[str]:
    """``taichi-sph run`` arguments that make :data:`TINY` (with ``settle_steps``
    settling steps), writing ``out``."""
    return [
        "run",
        "lock-exchange",
        "--nx",
        "40",
        "--settle-steps",
        str(settle_steps),
        "--t-star-end",
        "0.2",
        "--output-interval",
        "0.1",
        "--snapshots",
        "0,0.2",
        "--quiet",
        "--out",
        str(out),
        *more,
    ]


TINY_STUDY = """
description = "tiny test study"
cost = "seconds"

[base]
case = { name = "lock-exchange", nx = 40 }
scheme = { settle_steps = 20 }
output = { t_star_end = 0.2, output_interval = 0.1, snapshot_t_star = [0.0] }
"""
"""The ``[base]`` of the tests' study files: 40 x 4, 20 settling steps, to t* = 0.2."""

NOT_COMPARED = ("wall_time",)
"""The only attribute two runs of the same input may differ in."""


class StopAtStep(StopRequest):
    """A stop request that 'receives' SIGTERM after ``step`` steps of the run it is given
    to (of a resumed run: steps after its checkpoint)."""

    def __init__(self, step: int) -> None:
        super().__init__()
        self.step = step
        self.calls = 0

    def check(self) -> None:
        self.calls += 1  # once per step
        if self.calls == self.step:
            self(signal.SIGTERM)
        super().check()


def assert_same_run(first: xr.Dataset, second: xr.Dataset) -> None:
    """Every variable bitwise equal (NaN where NaN), every attribute but the wall time equal."""
    assert sorted(first.variables) == sorted(second.variables)
    for name in first.variables:
        a, b = first[name].values, second[name].values
        assert a.dtype == b.dtype and a.shape == b.shape, name
        if a.dtype.kind == "f":
            assert np.array_equal(a, b, equal_nan=True), name
        else:
            assert np.array_equal(a, b), name
    keep = {k: v for k, v in first.attrs.items() if k not in NOT_COMPARED}
    assert keep == {k: v for k, v in second.attrs.items() if k not in NOT_COMPARED}


def differences_besides_wall_time(first: Path, second: Path) -> list[int]:
    """Byte offsets where two run files of the same length differ, other than the 8
    bytes of the ``wall_time`` value and the 4-byte checksum HDF5 keeps of the
    metadata block holding it (empty: the files are the same but for the wall time)."""
    a, b = Path(first).read_bytes(), Path(second).read_bytes()
    assert len(a) == len(b)
    with xr.open_dataset(first, engine="netcdf4") as ds:
        at = a.find(struct.pack("<d", float(ds.attrs["wall_time"])))
    assert at >= 0
    rest = [k for k in range(len(a)) if a[k] != b[k] and not at <= k < at + 8]
    if rest and rest[-1] - rest[0] < 4:
        return []  # one checksum word
    return rest
