"""Helpers for the checkpoint, restart and determinism tests."""

import signal
import struct
from pathlib import Path

import numpy as np
import xarray as xr

from taichi_sph.interruption import StopRequest

from .helpers import small_config

TINY = small_config(
    case={"nx": 40},
    scheme={"settle_steps": 60},
    output={"t_star_end": 0.2, "output_interval": 0.1, "snapshot_t_star": (0.0, 0.2)},
)
"""160 particles, 60 settling steps, 120 steps in all: Shepard steps at 40, 80, 120."""
TINY_STEPS = 120
NOT_COMPARED = ("wall_time",)
"""The only attribute two runs of the same input may differ in."""


class StopAtStep(StopRequest):
    """A stop request that 'receives' SIGTERM after ``step`` steps of a fresh run."""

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
