"""Internal forces conserve momentum; Shepard works per phase; mass is conserved."""

import dataclasses

import numpy as np
import pytest

from taichi_sph.particle_kinds import ParticleKind
from taichi_sph.solver import Solver

from .helpers import free_block, static_config


def test_internal_forces_conserve_momentum():
    # Pairwise antisymmetric terms: sum_i m_i (F_i - g) vanishes up to f64 round-off
    # of sums of terms of size m |F| ~ 1e-2 N/m, i.e. below 1e-12 relative.
    config = static_config()
    solver = Solver(config, free_block(config, jitter=0.3))
    solver.fluid.velocity.from_numpy(
        np.random.default_rng(5).normal(scale=0.05, size=(solver.n_fluid, 2))
    )
    solver.update_equation_of_state()
    solver.compute_forces()
    acc = solver.fluid.acceleration.to_numpy()
    mass = solver.fluid.mass.to_numpy()
    internal = mass[:, None] * (acc - np.array([0.0, -config.case.gravity]))
    scale = np.abs(internal).sum()
    assert scale > 0
    assert np.abs(internal.sum(axis=0)).max() < 1e-12 * scale


def test_shepard_keeps_uniform_phases_and_never_blends_them():
    # Each phase at its own uniform density: the same-phase Shepard average must
    # return exactly that density (to f64 round-off), right up to the interface.
    config = static_config()
    state = free_block(config, jitter=0.2)
    state = dataclasses.replace(state, density=state.rest_density * 1.001)
    solver = Solver(config, state)
    solver.shepard_reinitialise()
    snap = solver.snapshot()
    expected = np.where(snap.phase == ParticleKind.DENSE, 1000.0 * 1.001, 910.0 * 1.001)
    np.testing.assert_allclose(snap.density, expected, rtol=1e-12)


def test_shepard_smooths_noise():
    # Contrast with the test above: the filter does act on a noisy field.
    config = static_config()
    solver = Solver(config, free_block(config, jitter=0.0))
    before = solver.snapshot().density
    solver.shepard_reinitialise()
    after = solver.snapshot().density
    interior = np.abs(solver.snapshot().x - 0.3) < 0.2
    assert np.std(after[interior] / solver.snapshot().rest_density[interior]) < 0.5 * np.std(
        before[interior] / solver.snapshot().rest_density[interior]
    )


def test_each_phase_keeps_its_mass_and_particles():
    # Particles carry fixed masses; reordering by cell must never mix up which
    # particle has which phase, mass or rest density.
    config = static_config(settle_steps=60)
    solver = Solver(config)
    first = solver.snapshot()
    solver.settle()
    last = solver.snapshot()
    for phase in (ParticleKind.LIGHT, ParticleKind.DENSE):
        assert np.sum(last.mass[last.phase == phase]) == pytest.approx(
            np.sum(first.mass[first.phase == phase]), rel=0, abs=0
        )
    np.testing.assert_array_equal(last.phase, first.phase)
    np.testing.assert_array_equal(last.rest_density, first.rest_density)
    assert np.abs(last.x - first.x).max() < 0.5 * config.case.particle_spacing
