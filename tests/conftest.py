"""Fixtures shared by the tests (the small cases themselves are in ``helpers.py``)."""

import os

import pytest
import xarray as xr

from taichi_sph import runtime
from taichi_sph.config import RuntimeConfig
from taichi_sph.simulation import run

from .helpers import TINY, TINY_STEPS

# The suite runs two processes on the cores at once (pytest-xdist), each with runs of two
# threads: pinned pools would wait on each other there (runtime.PIN_THREADS_ENV; two
# 300 x 30 runs side by side took 7.4 ms a step pinned, 6.1 unpinned, medians).
# tests/test_thread_pinning.py pins.
os.environ.setdefault(runtime.PIN_THREADS_ENV, "0")


@pytest.fixture
def taichi_f64():
    """Taichi started on the CPU in double precision (for operator and kernel tests)."""
    runtime.init(RuntimeConfig(precision="f64"))


@pytest.fixture
def one_line_error(capsys):
    """A function returning the one line the CLI wrote to standard error (asserted to
    be one ``taichi-sph: error:`` line)."""

    def read() -> str:
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("taichi-sph: error:"), err
        return err[0]

    return read


@pytest.fixture(scope="session")
def tiny_reference() -> xr.Dataset:
    """The dataset of :data:`~tests.helpers.TINY` run once without interruption."""
    result = run(TINY)
    assert result.completed and result.steps == TINY_STEPS
    return result.dataset
