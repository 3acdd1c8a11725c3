"""Internal forces conserve momentum; the tensile term reaches every pair it should;
Shepard works per phase; mass is conserved."""

import dataclasses

import numpy as np
import pytest

from taichi_sph.energy_budget import FORCE_TERMS
from taichi_sph.particle_kinds import ParticleKind
from taichi_sph.smoothing_kernels import WENDLAND_C2_2D, wendland_c2_np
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


def stretched_patch(**scheme) -> Solver:
    """A free two-phase block (f64) 0.1 % above its rest density but for a disc of 0.04 m
    radius and every 97th particle, 0.1 % below it, moving at random: negative pressures,
    and so the tensile correction (SCHEME.md "momentum"), only in and around the disc and
    the lone particles."""
    config = static_config(**scheme)
    state = free_block(config, jitter=0.2)
    disc = np.hypot(state.position[:, 0] - 0.3, state.position[:, 1] - 0.1) < 0.04
    stretched = disc | (np.arange(len(disc)) % 97 == 0)
    density = state.rest_density * np.where(stretched, 1.0 - 1e-3, 1.0 + 1e-3)
    solver = Solver(config, dataclasses.replace(state, density=density))
    solver.fluid.velocity.from_numpy(
        np.random.default_rng(7).normal(scale=0.05, size=(solver.n_fluid, 2))
    )
    solver.update_equation_of_state()
    return solver


def test_the_tensile_marks_are_the_particles_with_a_tensile_pair():
    # The force pass sums the tensile term only for the particles it marks; a pair has
    # one if R_i + R_j > 0. The marks must be exactly the particles with such a listed
    # pair, and the block leaves most particles without one (so both sums are taken).
    solver = stretched_patch()
    lists = solver.neighbourhood.lists
    count, neighbours = lists.count.to_numpy(), lists.neighbours.to_numpy()
    tensile = solver.fluid.tensile_stress.to_numpy()
    expected = np.array(
        [np.any(tensile[i] + tensile[neighbours[i, : count[i]]] > 0.0) for i in range(len(count))]
    )
    marks = solver.tensile_pair_marks()
    np.testing.assert_array_equal(marks.astype(bool), expected)
    assert 0.05 < marks.mean() < 0.5


def test_the_tensile_term_reaches_every_pair_with_a_negative_pressure():
    # The tensile share of the acceleration (the energy budget's row) against an
    # all-pairs numpy sum of -sum_j m_j (R_i + R_j) (W_ij / W(dp))^n F_ij r_ij, over the
    # pairs within the support with R_i + R_j > 0: one pair left out would be an error
    # of about 1/20 of a particle's share, round-off of f64 sums is below 1e-12 of it.
    # The particles summed without the tensile term get what a scheme without it gives.
    solver = stretched_patch()
    marks = solver.tensile_pair_marks().astype(bool)
    solver.compute_forces()
    fluid = solver.fluid
    x, h, mass = fluid.position.to_numpy(), fluid.smoothing_length.to_numpy(), fluid.mass.to_numpy()
    tensile = fluid.tensile_stress.to_numpy()
    r_ij = x[:, None, :] - x[None, :, :]
    r = np.hypot(r_ij[..., 0], r_ij[..., 1])
    h_ij = 0.5 * (h[:, None] + h[None, :])
    q = r / h_ij
    f = -5.0 * WENDLAND_C2_2D / h_ij**4 * np.clip(1.0 - 0.5 * q, 0.0, None) ** 3
    scheme = solver.config.scheme
    spacing = solver.config.case.particle_spacing
    ratio = wendland_c2_np(r, h_ij) / wendland_c2_np(spacing, h_ij)
    pair = (tensile[:, None] + tensile[None, :]) * ratio**scheme.tensile_exponent
    pair = np.where((q < 2.0) & (tensile[:, None] + tensile[None, :] > 0.0), pair, 0.0)
    expected = -np.einsum("j,ij,ij,ijk->ik", mass, pair, f, r_ij)
    share = fluid.term_acceleration.to_numpy()[:, FORCE_TERMS.index("tensile"), :]
    scale = np.abs(expected).max()
    assert scale > 0
    np.testing.assert_allclose(share, expected, rtol=0, atol=1e-12 * scale)
    assert np.all(share[~marks] == 0.0)
    without = stretched_patch(tensile_correction=False)
    without.compute_forces()
    acc, acc_without = fluid.acceleration.to_numpy(), without.fluid.acceleration.to_numpy()
    np.testing.assert_allclose(
        acc[~marks], acc_without[~marks], rtol=0, atol=1e-12 * np.abs(acc_without).max()
    )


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
