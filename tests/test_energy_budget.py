"""The energy budget closes: the terms of ``term_work`` sum to the change of the fluid's
kinetic plus potential energy, for both presets (every force term, the hydrostatic
split, particle shifting), so no term of the scheme goes unbooked."""

import dataclasses

import numpy as np
import pytest

from taichi_sph import run
from taichi_sph.config import RuntimeConfig
from taichi_sph.energy_budget import PARTICLE_TERMS, TERMS, with_residual

from .helpers import TINY, improved

CLOSURE = 1e-9
"""Largest residual allowed, relative to the sum of the terms' magnitudes. Each term is
booked by an identity that is exact in exact arithmetic (the kick's work, the drift's
potential energy), so in f64 the residual is round-off: measured at most 1.5e-12
(improved, 40 x 4 to t* = 0.5) and 2e-14 (paper). A term left out would leave a
residual of its own size, 1e-3 of the sum or more in these runs."""


def budget(config):
    ds = run(dataclasses.replace(config, runtime=RuntimeConfig(precision="f64"))).dataset
    work = ds.term_work.sel(term=list(PARTICLE_TERMS)).values
    residual = ds.term_work.sel(term="residual").values
    return ds, work, residual


@pytest.mark.parametrize("preset", ["paper", "improved"])
def test_the_terms_sum_to_the_change_of_kinetic_plus_potential_energy(preset):
    config = TINY if preset == "paper" else improved(TINY)
    ds, work, residual = budget(config)
    assert list(ds.term.values) == list(TERMS)
    assert ds.term_work.attrs["units"] == "J m-1"
    assert np.all(work[:, 0] == 0.0), "cumulative from gate removal (the first output)"
    scale = np.abs(work).sum(axis=0)
    assert np.all(scale[1:] > 0.0)
    assert np.all(np.abs(residual) <= CLOSURE * scale)
    energy = ds.kinetic_energy + ds.potential_energy
    assert np.allclose(work.sum(axis=0) + residual, energy - energy[0], rtol=0, atol=1e-12)
    by_term = dict(zip(PARTICLE_TERMS, work[:, -1], strict=True))
    assert by_term["pressure"] != 0.0 and by_term["walls"] != 0.0
    assert by_term["viscosity"] < 0.0, "artificial viscosity only dissipates"
    if preset == "paper":  # plain gravity, no shifting: nothing to book
        assert by_term["hydrostatic"] == 0.0 and by_term["shifting"] == 0.0
    else:
        assert by_term["hydrostatic"] != 0.0 and by_term["shifting"] != 0.0


def test_the_residual_is_the_change_the_terms_miss():
    # Two output times; the terms account for all but 0.5 J/m of a 3 J/m change.
    work = np.zeros((len(PARTICLE_TERMS), 2))
    work[0, 1], work[3, 1] = 2.0, 0.5
    full = with_residual(work, kinetic=np.array([1.0, 3.0]), potential=np.array([5.0, 6.0]))
    assert full.shape == (len(TERMS), 2)
    assert np.array_equal(full[-1], [0.0, 0.5])


def test_without_the_budget_the_file_has_no_term_work_and_the_same_flow(tiny_reference):
    # Booking the budget reads the state and writes only its own fields: switched off,
    # the flow is bitwise the same (for this configuration: fast math may regroup the
    # momentum sum of others at round-off, see tests/data/golden_hashes.json).
    off = run(TINY.replace(output={"energy_budget": False})).dataset
    assert "term_work" not in off and "term" not in off.coords
    for name in off.data_vars:
        assert np.array_equal(off[name].values, tiny_reference[name].values, equal_nan=True), name
