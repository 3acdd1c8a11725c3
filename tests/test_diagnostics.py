"""Diagnostics on synthetic particle clouds with known answers (no Taichi)."""

import numpy as np
import pytest

from taichi_sph import diagnostics as diag
from taichi_sph.smoothing_kernels import wendland_c2_np

DP = 0.01
GEOMETRY = diag.Geometry(
    tank_length=2.0, tank_depth=0.2, lock_depth=0.2, particle_spacing=DP, gravity=9.81
)


def lattice(x_max: float = 2.0, z_max: float = 0.2):
    x, z = np.meshgrid(np.arange(0.5 * DP, x_max, DP), np.arange(0.5 * DP, z_max, DP))
    return x.ravel(), z.ravel()


def test_fronts_and_depths_of_a_rectangular_current():
    # Dense fluid fills the lock and a 0.30 m x 0.08 m slab right of the gate;
    # light fluid fills a 0.25 m x 0.06 m slab along the lid inside the lock.
    x, z = lattice()
    volume = np.full(x.shape, DP * DP)
    dense = (x < 1.0) | ((x < 1.3) & (z < 0.08))
    dense &= ~((x > 0.75) & (x < 1.0) & (z > 0.14))
    (front_d, front_l), (depth_d, depth_l) = diag.fronts_and_depths(x, volume, dense, GEOMETRY)
    assert front_d == pytest.approx(0.30, abs=1e-9)
    assert front_l == pytest.approx(0.25, abs=1e-9)
    assert depth_d == pytest.approx(0.08, abs=1e-9)
    assert depth_l == pytest.approx(0.06, abs=1e-9)


def test_no_current_at_the_start():
    x, z = lattice()
    (front_d, front_l), depths = diag.fronts_and_depths(
        x, np.full(x.shape, DP * DP), x < 1.0, GEOMETRY
    )
    assert (front_d, front_l) == (0.0, 0.0)
    assert np.isnan(depths).all()


def test_stray_particle_ahead_of_the_front_is_ignored():
    x, z = lattice()
    dense = (x < 1.0) | ((x < 1.2) & (z < 0.05)) | ((np.abs(x - 1.505) < 1e-9) & (z < 0.02))
    (front_d, _), _ = diag.fronts_and_depths(x, np.full(x.shape, DP * DP), dense, GEOMETRY)
    assert front_d == pytest.approx(0.20, abs=1e-9)


def test_front_speed_fits_the_window_only():
    t = np.linspace(0.0, 6.0, 61)
    front = np.where(t < 1.0, 0.05 * t, 0.05 + 0.2 * (t - 1.0))  # accelerating start, then 0.2 m/s
    front = np.minimum(front, 0.9)  # stops at the wall
    assert diag.front_speed(t, front, 0.2) == pytest.approx(0.2, rel=1e-9)
    assert np.isnan(diag.front_speed(t[:3], front[:3], 0.2))


def test_kernel_profiles_and_bed_pressure_of_a_hydrostatic_column():
    # A linear pressure field on a uniform lattice whose sites are the profile nodes:
    # the Shepard-normalised kernel sum reproduces it exactly where the kernel is
    # whole (2 h = 3 spacings from the bed and the lid); the dense fraction is 1
    # deep in the dense layer, 0 deep in the light one, and in between across the
    # interface (2 h either side).
    x, z = lattice()
    rho = np.full(x.shape, 1000.0)
    p = rho * 9.81 * (0.2 - z)
    volume = np.full(x.shape, DP * DP)
    x_edges, z_edges = diag.profile_edges(2.0, 0.2, DP)
    zc = diag.centres(z_edges)
    mean_p, fraction = diag.kernel_profiles(
        x, z, volume, z < 0.1, p, 1.5 * DP, diag.centres(x_edges), zc
    )
    interior = (zc > 3 * DP) & (zc < 0.2 - 3 * DP)
    np.testing.assert_allclose(
        mean_p[interior, 100], 1000 * 9.81 * (0.2 - zc[interior]), rtol=1e-12
    )
    np.testing.assert_allclose(fraction[zc < 0.1 - 3 * DP, 100], 1.0, rtol=1e-12)
    np.testing.assert_allclose(fraction[zc > 0.1 + 3 * DP, 100], 0.0, atol=1e-12)
    between = fraction[np.abs(zc - 0.1) < DP, 100]
    assert np.all((between > 0.0) & (between < 1.0))
    bed = diag.bed_pressure(x, z, rho, p, x_edges, GEOMETRY)
    np.testing.assert_allclose(bed, 1000 * 9.81 * 0.2, rtol=1e-12)


def test_coarse_particles_leave_no_profile_cell_inside_the_fluid_empty():
    # 100 x 10 particles (dp = 2 cm) on the 1 cm profile grid: binning left three cells
    # in four empty; the kernel reaches every centre inside the fluid.
    dp = 0.02
    x, z = np.meshgrid(np.arange(0.5 * dp, 2.0, dp), np.arange(0.5 * dp, 0.2, dp))
    x, z = x.ravel(), z.ravel()
    x_edges, z_edges = diag.profile_edges(2.0, 0.2, 0.01)
    mean_p, fraction = diag.kernel_profiles(
        x,
        z,
        np.full(x.shape, dp * dp),
        x < 1.0,
        np.full(x.shape, 7.0),
        1.5 * dp,
        diag.centres(x_edges),
        diag.centres(z_edges),
    )
    assert np.isfinite(mean_p).all() and np.isfinite(fraction).all()
    np.testing.assert_allclose(mean_p, 7.0, rtol=1e-12)  # a uniform field, exactly


def test_kernel_profiles_are_the_sums_over_every_particle_of_a_random_cloud():
    # The definition (PROFILE_COMMENT) summed directly over every centre and particle:
    # particles of different smoothing lengths, some outside the grid. Equal to
    # round-off (1e-12 relative: sums of 60 terms in another order).
    rng = np.random.default_rng(7)
    n = 60
    x, z = rng.uniform(-0.05, 0.25, n), rng.uniform(-0.05, 0.15, n)  # x_centres to 0.39 m
    volume, pressure = rng.uniform(1e-4, 3e-4, n), rng.normal(900.0, 200.0, n)
    dense, h = rng.random(n) < 0.5, rng.uniform(0.01, 0.03, n)
    x_centres, z_centres = 0.0125 + 0.025 * np.arange(16), 0.0125 + 0.025 * np.arange(4)
    mean_p, fraction = diag.kernel_profiles(x, z, volume, dense, pressure, h, x_centres, z_centres)
    r = np.hypot(
        x_centres[None, :, None] - x[None, None, :], z_centres[:, None, None] - z[None, None, :]
    )
    w = volume * wendland_c2_np(r, h)  # (nz, nx, particle)
    weight = w.sum(axis=-1)
    with np.errstate(invalid="ignore"):
        expected_p = (w * pressure).sum(axis=-1) / weight
        expected_fraction = (w * dense).sum(axis=-1) / weight
    assert np.isnan(mean_p).any() and not np.isnan(mean_p).all()  # both kinds of centre
    np.testing.assert_allclose(mean_p, np.where(weight > 0, expected_p, np.nan), rtol=1e-12)
    np.testing.assert_allclose(
        fraction, np.where(weight > 0, expected_fraction, np.nan), rtol=1e-12, atol=1e-15
    )


def test_centres_beyond_every_support_are_nan():
    x_edges, z_edges = diag.profile_edges(2.0, 0.2, 0.1)
    mean_p, fraction = diag.kernel_profiles(
        np.array([0.05]),
        np.array([0.05]),
        np.array([1e-4]),
        np.array([True]),
        np.array([5.0]),
        0.01,
        diag.centres(x_edges),
        diag.centres(z_edges),
    )
    assert mean_p[0, 0] == 5.0 and fraction[0, 0] == 1.0
    assert np.isnan(mean_p[1, 1]) and np.isnan(fraction[1, 1])


def test_energies():
    mass = np.array([2.0, 3.0])
    assert diag.kinetic_energy(mass, np.array([1.0, 0.0]), np.array([0.0, 2.0])) == 7.0
    assert diag.potential_energy(mass, np.array([0.1, 0.2]), 10.0) == pytest.approx(8.0)


def test_buoyancy_energy_sees_the_exchange_not_the_column_settling():
    # A two-layer column (dense below z = 0.1 m, s = 0.9): swapping the layers
    # raises the dense fluid's centre by 0.1 m, so the buoyancy energy grows by
    # (1 - s) M g 0.1; settling the whole column by 1 mm changes it only by the
    # dense fluid's share, (1 - s) M g 0.001, where the full potential energy
    # drops by the whole weight times 1 mm, twenty times more.
    x, z = lattice()
    mass = np.full(x.shape, 1000.0 * DP * DP)
    dense = z < 0.1
    dense_mass = float(mass[dense].sum())

    def energy(z_, dense_):
        return diag.buoyancy_energy(mass, z_, dense_, 0.9, 9.81)

    assert energy(z, ~dense) - energy(z, dense) == pytest.approx(0.1 * 9.81 * 0.1 * dense_mass)
    settled = energy(z, dense) - energy(z - 0.001, dense)
    assert settled == pytest.approx(0.1 * 9.81 * 0.001 * dense_mass)
    whole = diag.potential_energy(mass, z, 9.81) - diag.potential_energy(mass, z - 0.001, 9.81)
    assert whole == pytest.approx(20 * settled)


def test_kinetic_over_released():
    ratio = diag.kinetic_over_released([0.0, 1.0, 3.0], [10.0, 8.0, 6.0])
    assert np.isnan(ratio[0]) and ratio[1:].tolist() == [0.5, 0.75]


def test_interface_departure():
    x, z = lattice()
    volume = np.full(x.shape, DP * DP)
    flat = z < 0.1
    rms, crossed = diag.interface_departure(x, z, volume, flat, 0.1, np.linspace(0, 2, 201))
    assert rms == pytest.approx(0.0, abs=1e-12) and crossed == 0.0
    tilted = z < 0.1 + 0.02 * (x - 1.0)
    rms, crossed = diag.interface_departure(x, z, volume, tilted, 0.1, np.linspace(0, 2, 201))
    assert rms > 0.005 and 0.0 < crossed < 0.2


@pytest.mark.parametrize("nx", [60, 200, 300, 400, 600])
def test_a_flat_lattice_reads_flat_at_every_resolution(nx):
    # 2 m x 0.2 m, the heavy half below: zero departure on interface_columns at
    # any dp. The fixed 1 cm profile columns would hold one or two particle
    # columns in turn at dp = 6.67 mm (300 x 30) and read several dp.
    dp = 2.0 / nx
    i, k = np.meshgrid(np.arange(nx), np.arange(nx // 10))
    x, z = (i.ravel() + 0.5) * dp, (k.ravel() + 0.5) * dp
    volume = np.full(x.shape, dp * dp)
    interface = (nx // 20) * dp
    edges = diag.interface_columns(2.0, dp)
    assert edges[0] == 0.0 and edges[-1] == pytest.approx(2.0)
    rms, _ = diag.interface_departure(x, z, volume, z < interface, interface, edges)
    assert rms < 1e-9
    if nx == 300:
        aliased, _ = diag.interface_departure(
            x, z, volume, z < interface, interface, np.linspace(0, 2, 201)
        )
        assert aliased > 3 * dp
