"""The particles' fields read back exactly what was loaded: by particle or by slot, for
scalar, vector and matrix fields of every element type, packed many to a kernel."""

import numpy as np
import pytest
import taichi as ti

from taichi_sph.particles import FluidParticles

N = 9


@pytest.mark.parametrize("real", [ti.f32, ti.f64])
def test_fields_read_back_what_was_loaded_by_particle_and_by_slot(taichi_f64, real):
    fluid = FluidParticles(N, real)
    rng = np.random.default_rng(7)
    slot_of = rng.permutation(N)  # particle slot_of[k] sits in slot k
    loaded = {
        "position": rng.normal(size=(N, 2)),
        "density": rng.normal(size=N),
        "term_work": rng.normal(size=(N, fluid.term_work.n)),
        "phase": rng.integers(0, 3, N),
        "particle_id": slot_of,
    }
    fluid.load(**loaded)
    names = tuple(loaded)
    wide = np.float64 if real == ti.f64 else np.float32
    by_slot = fluid._read(names, by_id=False)
    for name, values in loaded.items():
        dtype = np.int32 if name in ("phase", "particle_id") else wide
        dtype = np.float64 if name == "term_work" else dtype
        assert by_slot[name].dtype == dtype and by_slot[name].shape == values.shape, name
        np.testing.assert_array_equal(by_slot[name], values.astype(dtype))
    by_particle = fluid.to_numpy(names)
    for name in names:
        np.testing.assert_array_equal(by_particle[name][slot_of], by_slot[name])
    np.testing.assert_array_equal(by_particle["particle_id"], np.arange(N))


def test_a_matrix_field_keeps_its_rows_and_columns(taichi_f64):
    fluid = FluidParticles(N, ti.f64)
    gradient = np.arange(N * 4, dtype=np.float64).reshape(N, 2, 2)
    fluid.load(particle_id=np.arange(N), velocity_gradient=gradient)
    np.testing.assert_array_equal(fluid.velocity_gradient.to_numpy(), gradient)
    np.testing.assert_array_equal(
        fluid.to_numpy(("velocity_gradient",))["velocity_gradient"], gradient
    )
