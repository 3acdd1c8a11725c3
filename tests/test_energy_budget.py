"""The energy budget closes: the terms of ``term_work`` sum to the change of the fluid's
kinetic, potential and compression energy, for both presets and with density
diffusion and the shifting's velocity correction (every force term, the hydrostatic
split, particle shifting, the Shepard filter, the continuity equation and the
diffusion's density changes), so no term of the scheme goes unbooked."""

import dataclasses

import numpy as np
import pytest

from taichi_sph import run
from taichi_sph.config import RuntimeConfig, scheme_preset
from taichi_sph.energy_budget import (
    COMPRESSION_TERMS,
    MECHANICAL_TERMS,
    PARTICLE_TERMS,
    TERMS,
    with_residual,
)

from .helpers import TINY, improved

CLOSURE = 1e-9
"""Largest residual of the kinetic plus potential energy allowed, relative to the sum of
those terms' magnitudes. Each is booked by an identity that is exact in exact arithmetic
(the kick's work, the drift's potential energy), so in f64 the residual is round-off:
measured at most 1.5e-12 (improved, 40 x 4 to t* = 0.5) and 2e-14 (paper). A term left
out would leave a residual of its own size, 1e-3 of the sum or more in these runs."""
COMPRESSION_CLOSURE = 2e-5
"""Largest residual of the compression energy allowed, relative to the sum of all the
terms' magnitudes: the trapezoidal rule for ``int p/rho^2 drho`` over each half step
errs at third order in the density change, measured 9.5e-6 (paper, whose repulsive
walls jolt the densities), 8e-9 (improved). Halving dt shrinks it
(:func:`test_the_compression_residual_is_the_trapezoids_error`); a term left out (the
Shepard filter's, 0.2-0.6 of the sum here) would exceed it by far."""


def budget(config):
    ds = run(dataclasses.replace(config, runtime=RuntimeConfig(precision="f64"))).dataset
    work = ds.term_work.sel(term=list(PARTICLE_TERMS)).values
    residual = ds.term_work.sel(term="residual").values
    return ds, work, residual


def split_residuals(ds) -> tuple[np.ndarray, np.ndarray]:
    """The residuals of the kinetic plus potential energy and of the compression
    energy, each against its own terms (J m-1, along t_star)."""
    mechanical = ds.kinetic_energy + ds.potential_energy
    compression = ds.compression_energy
    by_group = [
        (energy - energy[0] - ds.term_work.sel(term=list(terms)).sum("term")).values
        for energy, terms in ((mechanical, MECHANICAL_TERMS), (compression, COMPRESSION_TERMS))
    ]
    return by_group[0], by_group[1]


@pytest.mark.parametrize(
    "preset", ["paper", "improved", "improved-0.6", "improved-0.6+velocity correction"]
)
def test_the_terms_sum_to_the_change_of_kinetic_potential_and_compression_energy(preset):
    old = scheme_preset("improved-0.6")
    config = {
        "paper": TINY,
        # density diffusion on; at half the sound speed it takes to t* = 0.4 (about 60
        # steps) to pass a Shepard step
        "improved": improved(TINY).replace(output={"t_star_end": 0.4}),
        "improved-0.6": dataclasses.replace(TINY, scheme=old),
        "improved-0.6+velocity correction": dataclasses.replace(
            TINY, scheme=dataclasses.replace(old, shifting_velocity_correction=True)
        ),
    }[preset]
    ds, work, residual = budget(config)
    assert list(ds.term.values) == list(TERMS)
    assert ds.term_work.attrs["units"] == "J m-1"
    assert np.all(work[:, 0] == 0.0), "cumulative from gate removal (the first output)"
    scale = np.abs(work).sum(axis=0)
    assert np.all(scale[1:] > 0.0)
    mechanical, compression = split_residuals(ds)
    mechanical_scale = np.abs(ds.term_work.sel(term=list(MECHANICAL_TERMS)).values).sum(axis=0)
    assert np.all(np.abs(mechanical) <= CLOSURE * mechanical_scale)
    assert np.all(np.abs(compression) <= COMPRESSION_CLOSURE * scale)
    energy = ds.kinetic_energy + ds.potential_energy + ds.compression_energy
    assert np.allclose(work.sum(axis=0) + residual, energy - energy[0], rtol=0, atol=1e-12)
    by_term = dict(zip(PARTICLE_TERMS, work[:, -1], strict=True))
    assert by_term["pressure"] != 0.0 and by_term["walls"] != 0.0
    assert by_term["viscosity"] < 0.0, "artificial viscosity only dissipates"
    assert by_term["compression"] != 0.0 and by_term["shepard"] != 0.0
    assert (by_term["density_diffusion"] != 0.0) == (config.scheme.density_diffusion > 0.0)
    if preset == "paper":  # plain gravity, no shifting: nothing to book
        assert by_term["hydrostatic"] == 0.0 and by_term["shifting"] == 0.0
    else:
        assert by_term["hydrostatic"] != 0.0 and by_term["shifting"] != 0.0


def test_the_compression_residual_is_the_trapezoids_error():
    # The paper preset's (the larger) compression residual at the end of the run falls
    # by more than 3 times when dt is halved (measured 4.4 times: third order per step,
    # second over the run, less the longer run's extra steps): it is the quadrature's
    # error, not a term left out, which would not shrink with dt.
    ends = []
    for factor in (1.0, 0.5):
        ds, _, _ = budget(TINY.replace(scheme={"courant_factor": factor}))
        ends.append(abs(split_residuals(ds)[1][-1]))
    assert ends[1] < ends[0] / 3.0


def test_the_residual_is_the_change_the_terms_miss():
    # Two output times; the terms account for all but 0.5 J/m of a 3 J/m change.
    work = np.zeros((len(PARTICLE_TERMS), 2))
    work[0, 1], work[3, 1] = 2.0, 0.5
    full = with_residual(
        work,
        kinetic=np.array([1.0, 3.0]),
        potential=np.array([5.0, 6.0]),
        compression=np.array([0.5, 0.5]),
    )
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
