"""The ``improved`` preset's terms, each checked for the property it exists for.

Measurements behind the tolerances: docs/validation.md.
"""

import dataclasses

import numpy as np
import pytest

from taichi_sph import diagnostics as diag
from taichi_sph.config import ConfigError, SimulationConfig, scheme_preset
from taichi_sph.equation_of_state import density_from_pressure_np
from taichi_sph.initial_conditions import (
    build_initial_state,
    hydrostatic_pressure,
    tait_hydrostatic_pressure,
)
from taichi_sph.parameters import derive
from taichi_sph.particle_kinds import ParticleKind
from taichi_sph.simulation import run
from taichi_sph.smoothing_kernels import wendland_c2_np
from taichi_sph.solver import Solver
from taichi_sph.walls import DummyWalls

from .helpers import free_block, improved, narrow_tank, small_config, static_config


def test_presets_are_named_and_read_back():
    paper, better = scheme_preset("paper"), scheme_preset("improved")
    assert paper == SimulationConfig().scheme
    assert better.name == "improved" and better.wall_model == "dummy"
    # a file naming the preset starts from its values; the round trip is exact
    config = SimulationConfig.from_dict({"scheme": {"name": "improved"}})
    assert config.scheme == better
    assert SimulationConfig.from_dict(config.to_dict()) == config
    with pytest.raises(ConfigError, match="unknown scheme"):
        scheme_preset("fastest")


def test_dummy_walls_hold_a_column_at_rest():
    # One fluid at rest in a closed 0.4 m x 0.2 m tank, no settling, 2 s free:
    # bed pressure within 5 % of hydrostatic (the SPH pressure of a disordered
    # particle set fluctuates by a few per cent; measured 0.99-1.03), rms speed
    # below 0.02 m/s (measured 0.008-0.011 m/s after 1 s: the WCSPH noise floor,
    # against 0.08-0.11 m/s with the paper's walls), and no particle nearer a
    # wall than a quarter spacing (the lattice starts half a spacing off the
    # walls; measured closest 0.41 dp).
    config = improved(narrow_tank())
    solver = Solver(config)
    solver.remove_gate()
    dp, depth = config.case.particle_spacing, config.case.tank_depth
    rho_g = config.case.density_heavy * config.case.gravity
    closest = np.inf
    for _ in range(10):
        solver.advance_to(solver.time + 0.2)
        snap = solver.snapshot()
        walls = [snap.z, depth - snap.z, snap.x, config.case.tank_length - snap.x]
        closest = min(closest, float(np.min(walls)))
    bed = snap.z < 1.0 * dp
    expected = rho_g * (depth - snap.z[bed])
    assert np.mean(snap.pressure[bed]) == pytest.approx(np.mean(expected), rel=0.05)
    assert np.sqrt(np.mean(snap.u**2 + snap.w**2)) < 0.02
    assert closest > 0.25 * dp


def test_multiphase_pressure_form_exerts_no_force_from_uniform_pressure():
    # Both phases at rest density (p = 0) plus a background pressure rho g H: a
    # uniform pressure across the density jump. The multiphase form gives no
    # internal force on a regular lattice (below 1e-9 g, f64 round-off); the
    # paper's form pushes the rows beside the interface (measured 0.082 g at
    # s = 0.91: as large as g' = 0.09 g, for any s, since both scale with 1 - s).
    config = static_config()
    block = free_block(config, jitter=0.0)
    h = config.scheme.smoothing_length_factor * config.case.particle_spacing
    block = dataclasses.replace(
        block, density=block.rest_density.copy(), smoothing_length=np.full(len(block.mass), h)
    )
    interior = (np.abs(block.position[:, 0] - 0.3) < 0.2) & (
        np.abs(block.position[:, 1] - 0.1) < 0.05
    )

    def internal_acceleration(form: str) -> np.ndarray:
        scheme = dataclasses.replace(
            config.scheme, pressure_gradient=form, background_pressure=1.0, tensile_correction=False
        )
        solver = Solver(dataclasses.replace(config, scheme=scheme), block)
        solver.update_equation_of_state()
        solver.compute_forces()
        acc = solver.fluid.to_numpy(("acceleration",))["acceleration"]
        return np.abs(acc + [0.0, config.case.gravity])[interior].max(axis=1)

    g = config.case.gravity
    assert internal_acceleration("multiphase").max() < 1e-9 * g
    assert internal_acceleration("monaghan").max() > 0.05 * g


def test_hydrostatic_split_shrinks_the_spurious_force_of_a_disordered_set():
    # A two-layer block at rest with the hydrostatic density of its (jittered by
    # 0.2 dp) positions, s = 0.976: the true force is zero, and the SPH pair sums
    # err in proportion to the pressure they see (zeroth-order error ~ p/(rho h)
    # times the disorder). With the split they see p_b plus the buoyancy-scale
    # part instead of up to rho g H + p_b, so the spurious force on the interior
    # shrinks (measured rms 0.72 g against 2.50 g at p_b = 0.2 rho g H, and mean
    # upward 0.011 g against 0.041 g: the latter is larger than g' = 0.024 g).
    config = improved(static_config(), tensile_correction=False).replace(
        case={"density_light": 976.0}
    )
    case = config.case
    block = free_block(config, jitter=0.2)
    z = block.position[:, 1]
    p = hydrostatic_pressure(
        z,
        np.full_like(z, 0.5 * case.tank_depth),
        case.tank_depth,
        case.density_light,
        case.density_heavy,
        case.gravity,
    )
    b = derive(config).reference_pressure
    rho = density_from_pressure_np(p, block.rest_density, b, 7.0)
    block = dataclasses.replace(block, density=rho)
    interior = (np.abs(block.position[:, 0] - 0.3) < 0.2) & (np.abs(z - 0.1) < 0.06)

    def spurious(split: bool) -> tuple[float, float]:
        scheme = dataclasses.replace(config.scheme, hydrostatic_split=split)
        solver = Solver(dataclasses.replace(config, scheme=scheme), block)
        solver.compute_forces()
        state = solver.fluid.to_numpy(("acceleration", "particle_id"))
        acc = np.empty_like(state["acceleration"])
        acc[state["particle_id"]] = state["acceleration"]
        acc = acc[interior] / case.gravity
        return float(np.sqrt(np.mean(np.sum(acc**2, axis=1)))), float(np.mean(acc[:, 1]))

    (rms_split, mean_split), (rms_plain, mean_plain) = spurious(True), spurious(False)
    assert rms_split < 0.5 * rms_plain
    assert abs(mean_split) < 0.5 * abs(mean_plain)


def exactly_hydrostatic(config: SimulationConfig):
    """The initial two-layer state with ``dp/dz = -rho g`` for the actual (Tait)
    density (``balanced_start``); the paper's start uses the rest density in the
    column weight, 0.5 % off at the bed."""
    return build_initial_state(config.replace(scheme={"balanced_start": True}))


def test_balanced_start_weighs_the_column_exactly():
    # Against a fine explicit integration of dp/dz = -rho(p) g down the two-layer
    # column (20,000 steps: its own error is below 1e-5 of p), for one B and for one
    # c0 per phase, at c0 = 3 sqrt(2 g H) where the compression is 10 % at the bed.
    for equal in (False, True):
        config = improved(static_config(), sound_speed_factor=3.0, equal_sound_speeds=equal)
        case, parameters = config.case, derive(config)
        z_fine = np.linspace(case.tank_depth, 0.0, 20001)
        rest = np.where(z_fine < 0.5 * case.tank_depth, case.density_heavy, case.density_light)
        b = np.broadcast_to(parameters.reference_pressure_of(rest), rest.shape)
        p = np.zeros_like(z_fine)
        for k in range(1, len(z_fine)):
            rho = density_from_pressure_np(p[k - 1], rest[k - 1], b[k - 1], 7.0)
            p[k] = p[k - 1] + rho * case.gravity * (z_fine[k - 1] - z_fine[k])
        state = exactly_hydrostatic(config)
        z = state.position[:, 1]
        expected = np.interp(z, z_fine[::-1], p[::-1])
        b_particle = parameters.reference_pressure_of(state.rest_density)
        p_start = b_particle * ((state.density / state.rest_density) ** 7.0 - 1.0)
        np.testing.assert_allclose(p_start, expected, rtol=1e-4, atol=1e-3)


def test_balanced_start_removes_the_starts_downward_push():
    # A jittered two-layer block (s = 0.976) with the hydrostatic densities of its
    # positions: its mean vertical spurious acceleration is the disorder's plus, with
    # the paper's start (weight from rest densities, m = rho0 dp^2), the weight that
    # the too small SPH volumes m/rho of the compressed particles do not hold up, which
    # grows like g H / c0^2: measured -0.0115 g at c0 = 10 sqrt(2 g H) and -0.050 g at 3,
    # against g' = 0.024 g. With the balanced start the mean is the disorder's alone,
    # the same at both c0: measured -0.0070 and -0.0072 g (bound 0.001 g apart).
    def mean_vertical(factor: float, balanced: bool) -> float:
        config = improved(
            static_config(), sound_speed_factor=factor, balanced_start=balanced
        ).replace(case={"density_light": 976.0})
        case, parameters = config.case, derive(config)
        block = free_block(config, jitter=0.2)
        z = block.position[:, 1]
        weight = tait_hydrostatic_pressure if balanced else hydrostatic_pressure
        arguments = [z, np.full_like(z, 0.5 * case.tank_depth), case.tank_depth]
        arguments += [case.density_light, case.density_heavy, case.gravity]
        if balanced:
            arguments += [parameters.reference_pressure_of(case.density_light)]
            arguments += [parameters.reference_pressure_of(case.density_heavy), 7.0]
        b = parameters.reference_pressure_of(block.rest_density)
        density = density_from_pressure_np(weight(*arguments), block.rest_density, b, 7.0)
        solver = Solver(config, dataclasses.replace(block, density=density))
        solver.compute_forces()
        state = solver.fluid.to_numpy(("acceleration",))
        interior = (np.abs(block.position[:, 0] - 0.3) < 0.2) & (np.abs(z - 0.1) < 0.06)
        return float(np.mean(state["acceleration"][interior, 1])) / case.gravity

    paper = mean_vertical(10.0, False), mean_vertical(3.0, False)
    balanced = mean_vertical(10.0, True), mean_vertical(3.0, True)
    assert paper[1] < paper[0] - 0.03
    assert abs(balanced[1] - balanced[0]) < 0.001


def test_balanced_start_holds_the_tank_with_its_walls_at_rest():
    # The static two-layer tank (s = 0.976) between dummy walls at c0 = 3 sqrt(2 g H),
    # where the fluid is compressed 5 % at the bed: at t = 0 the paper's start pushes
    # it down by 0.041 g on average (0.046 g in the rows by the bed), the balanced one
    # by 0.0001 g (rows by the bed and by the lid: 0.0006 g; bound 0.002 g, a twelfth
    # of g'). The wall particles' volumes count: with m_w = rho0 dp^2 the rows by the
    # walls are pushed as before.
    def mean_push(balanced: bool) -> tuple[float, float]:
        config = improved(static_config(), sound_speed_factor=3.0, balanced_start=balanced)
        solver = Solver(config.replace(case={"density_light": 976.0}))
        solver.remove_gate()
        solver.compute_forces()
        state = solver.fluid.to_numpy(("acceleration", "position"))
        a_z, z = state["acceleration"][:, 1] / config.case.gravity, state["position"][:, 1]
        by_walls = (z < 0.02) | (z > config.case.tank_depth - 0.02)
        return float(np.mean(a_z)), float(np.abs(a_z[by_walls]).max())

    assert mean_push(False)[0] < -0.03
    mean, by_walls = mean_push(True)
    assert abs(mean) < 0.002 and by_walls < 0.002


def test_dummy_wall_pressure_is_hydrostatic_beside_the_interface():
    # The exactly hydrostatic two-layer tank, s = 0.91: every side-wall particle
    # within reach of the fluid gets the (Tait) hydrostatic pressure at its height
    # within 3 Pa (Adami et al.'s extrapolation with each neighbour's own density;
    # measured 1.2 Pa at the preset's c0; 0.6's bound was 8 Pa against the
    # incompressible hydrostatic pressure, measured 4.2 Pa at twice that c0), against
    # a buoyancy scale (rho2 - rho1) g H of 177 Pa.
    config = improved(static_config())
    case, parameters = config.case, derive(config)
    solver = Solver(config, exactly_hydrostatic(config))
    (walls,) = [wall for wall in solver.walls if isinstance(wall, DummyWalls)]
    walls.prepare()
    position, pressure = walls.positions(), walls.pressures()
    z = position[:, 1]
    side = (position[:, 0] < 0.0) | (position[:, 0] > case.tank_length)
    side &= (z > 0.0) & (z < case.tank_depth) & (pressure != 0.0)  # zero: beyond reach
    expected = tait_hydrostatic_pressure(
        z[side],
        np.full(side.sum(), 0.5 * case.tank_depth),
        case.tank_depth,
        case.density_light,
        case.density_heavy,
        case.gravity,
        parameters.reference_pressure_of(case.density_light),
        parameters.reference_pressure_of(case.density_heavy),
        config.scheme.eos_exponent,
    )
    assert side.sum() > 20
    assert np.abs(pressure[side] - expected).max() < 3.0


def test_same_phase_density_diffusion_keeps_the_density_jump():
    # A two-layer tank at rest in exact hydrostatic balance: same-phase delta-SPH
    # with the hydrostatic correction leaves it unchanged (pressure rates c0^2 D below
    # 0.4 Pa s-1; measured 0.22 Pa s-1 at the preset's c0 = 9.9 m/s, 0.002 at 19.8 m/s:
    # the correction's remainder beyond second order), while the 90 kg m-3 jump it must
    # not diffuse would give density rates of order delta c0 (rho2 - rho1), 90 kg m-3 s-1,
    # i.e. 9,000 Pa s-1.
    config = improved(static_config())
    assert config.scheme.density_diffusion == 0.1
    solver = Solver(config, exactly_hydrostatic(config))
    rate = solver.fluid.to_numpy(("density_rate",))["density_rate"]
    assert np.abs(rate).max() * derive(config).sound_speed ** 2 < 0.4


def test_particle_shifting_evens_out_a_disordered_block():
    # A jittered block moving with a uniform velocity: shifting moves particles
    # down their concentration gradient, so the spread of the SPH particle volume
    # sum_j V_j W_ij across the interior drops; without shifting it does not.
    config = improved(static_config(), background_pressure=0.0).replace(case={"gravity": 1e-3})

    def volume_spread(shifting: float) -> float:
        scheme = dataclasses.replace(config.scheme, particle_shifting=shifting)
        solver = Solver(dataclasses.replace(config, scheme=scheme), free_block(config, 0.2))
        solver.fluid.velocity.from_numpy(np.tile([0.1, 0.0], (solver.n_fluid, 1)))
        solver.fluid.advection_velocity.from_numpy(np.tile([0.1, 0.0], (solver.n_fluid, 1)))
        for _ in range(50):
            solver.step(2e-4)
        snap = solver.snapshot()
        x, z = snap.x, snap.z
        inner = (x > x.min() + 0.05) & (x < x.max() - 0.05) & (z > 0.05) & (z < 0.15)
        r = np.hypot(x[inner, None] - x[None], z[inner, None] - z[None])
        w = wendland_c2_np(r, solver.parameters.smoothing_length)
        return float(np.std((w * (snap.mass / snap.density)[None]).sum(axis=1)))

    assert volume_spread(2.0) < 0.8 * volume_spread(0.0)


def test_shifting_velocity_correction_gives_a_shifted_particle_the_local_velocity():
    # A block jittered by 0.2 dp in the linear shear flow u = S z: a particle shifted by
    # dr then sits where the flow moves at S (z + dz), and the correction should change
    # its velocity by (S dz, 0). The shift of one step is the difference of the
    # positions with and without shifting; the correction the difference of the
    # velocities with and without it. Interior particles: the least-squares gain of the
    # correction on (S dz, 0) within 3 % of 1 (measured 0.989), and each particle's
    # error below a quarter of S |dr| (measured at most 0.12: the SPH velocity gradient
    # of a disordered set errs by about the disorder, 5 % rms here).
    config = improved(static_config(), background_pressure=0.0).replace(case={"gravity": 1e-3})
    block, shear = free_block(config, 0.2), 2.0
    block = dataclasses.replace(block, density=block.rest_density.copy())  # no pressure noise
    velocity = np.stack([shear * block.position[:, 1], np.zeros(len(block.mass))], axis=1)

    def one_step(shifting: float, correct: bool) -> dict:
        scheme = dataclasses.replace(
            config.scheme, particle_shifting=shifting, shifting_velocity_correction=correct
        )
        solver = Solver(dataclasses.replace(config, scheme=scheme), block)
        in_slots = velocity[solver.fluid.particle_id.to_numpy()].astype(np.float64)
        solver.fluid.velocity.from_numpy(in_slots)
        solver.fluid.advection_velocity.from_numpy(in_slots)
        solver.compute_density_rate()
        solver.step(2e-3)
        return solver.fluid.to_numpy(("position", "velocity"))

    corrected, shifted, unshifted = one_step(2.0, True), one_step(2.0, False), one_step(0.0, False)
    shift = shifted["position"] - unshifted["position"]
    dv = corrected["velocity"] - shifted["velocity"]
    expected = np.stack([shear * shift[:, 1], np.zeros(len(shift))], axis=1)
    x, z = block.position[:, 0], block.position[:, 1]
    inner = (np.abs(x - 0.3) < 0.2) & (np.abs(z - 0.1) < 0.05)
    gain = np.sum(dv[inner] * expected[inner]) / np.sum(expected[inner] ** 2)
    error = np.linalg.norm(dv - expected, axis=1) / (shear * np.linalg.norm(shift, axis=1))
    error = error[inner]
    assert inner.sum() > 50 and np.abs(shift[inner]).max() > 0.01 * config.case.particle_spacing
    assert gain == pytest.approx(1.0, abs=0.03)
    assert error.max() < 0.25


@pytest.fixture(scope="module")
def near_unity_static():
    """s = 0.976 two-layer tank, 0.6 m x 0.2 m at 60 x 20, to t = 3 s, both presets."""
    base = small_config(
        case={"name": "static", "nx": 60, "tank_length": 0.6, "density_light": 976.0}
    )
    seconds = base.case.time_scale
    base = base.replace(output={"t_star_end": 3.0 / seconds, "output_interval": 0.5 / seconds})
    paper = base.replace(scheme={"settle_steps": 2000})
    return {"paper": run(paper), "improved": run(improved(base))}


def test_near_unity_static_tank_stays_flat_with_the_improved_preset(near_unity_static):
    # Issue 7's target for the static tank, over 3 s: RMS interface departure
    # below one spacing and under 1 % of particles across the interface.
    # Measured: improved at most 0.23 dp and 0 % (0.6's preset: 0.19 dp, 0 %); paper
    # 1.1-3.6 dp and 5-35 % (below).
    ds = near_unity_static["improved"].dataset
    dp = 0.6 / 60
    assert near_unity_static["improved"].completed
    assert float(ds.interface_rms_departure.max()) < dp
    assert float(ds.crossed_fraction.max()) < 0.01


def test_near_unity_static_tank_paper_preset_is_stirred(near_unity_static):
    # What the paper's scheme does in the same tank (its Fig. 11 finding): the
    # walls stir the layers, several times more than the improved preset.
    paper = near_unity_static["paper"].dataset
    better = near_unity_static["improved"].dataset
    assert float(paper.interface_rms_departure.max()) > 3 * float(
        better.interface_rms_departure.max()
    )
    assert float(paper.crossed_fraction.max()) > 0.01


def test_dummy_walls_count_as_boundary_particles():
    config = improved(narrow_tank())
    solver = Solver(config)
    snap = solver.snapshot()
    assert solver.n_boundary == len(snap.boundary_x) > 0
    assert not np.any(snap.phase == ParticleKind.BOUNDARY)


@pytest.fixture(scope="module")
def near_unity_lock():
    """s = 0.976 lock exchange, 200 x 20, improved preset, to t* = 3."""
    config = improved(
        small_config(
            case={"nx": 200, "density_light": 976.0},
            output={"t_star_end": 3.0, "output_interval": 0.25, "snapshot_t_star": ()},
        )
    )
    return config, run(config)


def test_near_unity_lock_exchange_runs_at_benjamins_speed_both_ways(near_unity_lock):
    # In a Boussinesq lock exchange the dense and light currents mirror each
    # other, and Benjamin's current runs at Fr_H = 0.5, i.e. 0.5 H per unit t*:
    # 0.3 m by t* = 3 at full speed from the start; the fronts start from rest,
    # so they trail that. Bounds: both fronts past 70 % of 0.3 m, and within 3
    # spacings of each other. Measured with the 0.7 preset: dense 0.23 m, light
    # 0.25 m (the 0.6 preset: 0.23 m for both; with p_b = 0.1, 0.26 m; its bounds were
    # 65 % and 2 spacings). Without the hydrostatic split (the improved preset of 0.2.0) the dense
    # front was at 0.14 m and the light one at 0.20 m at t* = 3; the paper
    # preset's were at 0.15 m and 0.15 m.
    config, result = near_unity_lock
    assert result.completed
    front = result.dataset.front_position.isel(t_star=-1)
    dense, light = float(front.sel(current="dense")), float(front.sel(current="light"))
    assert min(dense, light) > 0.7 * 0.5 * config.case.tank_depth * 3.0
    assert abs(dense - light) <= 3.0 * config.case.particle_spacing


def test_near_unity_lock_exchange_spends_only_the_energy_it_releases(near_unity_lock):
    # Energy: the currents can only spend the buoyancy energy they release, so
    # their kinetic energy stays below it (Benjamin's energy-conserving current
    # keeps all of it). Bounds: kinetic over released energy at t* = 3 below 1,
    # and above 0.65, i.e. at most 35 % lost to the scheme's own dissipation.
    # Measured 0.71 with the 0.7 preset (0.6's: 0.69, bound 0.6); in the 0.3.0 study
    # runs the share kept at t* = 2.55 rises with resolution, 0.72 at 200 x 20 to
    # 0.80 at 600 x 60.
    # The paper preset in this same case: 3.3, kinetic energy the buoyancy
    # never released (noise).
    _, result = near_unity_lock
    ds = result.dataset
    ratio = diag.kinetic_over_released(ds.kinetic_energy.values, ds.buoyancy_energy.values)
    assert 0.65 < ratio[-1] < 1.0
