"""Fluid at rest, the equal-density lock, f32 against f64, and a short lock exchange.

These are the physics checks of the solver as a whole. Tolerances and what the
paper's wall model does and does not achieve are in docs/wall-calibration.md.
"""

import dataclasses

import numpy as np
import pytest

from taichi_sph import diagnostics as diag
from taichi_sph.particle_kinds import ParticleKind
from taichi_sph.simulation import geometry_of, run
from taichi_sph.solver import Solver

from .helpers import narrow_tank, small_config

FREE_STEPS = 3000


@pytest.fixture(scope="module")
def tank_at_rest():
    """Narrow closed tank: settle 2000 damped steps, then 3000 undamped steps,
    recording the closest approach of any particle to any wall."""
    config = narrow_tank(settle_steps=2000)
    solver = Solver(config)
    solver.settle()
    solver.remove_gate()
    walls = solver.tank_walls
    closest = np.inf
    for _ in range(FREE_STEPS // 250):
        solver.advance_to(solver.time + 250 * solver.time_step())  # health-checked
        snap = solver.snapshot()
        closest = min(
            closest,
            float(
                np.min(
                    [
                        snap.z - walls.bed,
                        walls.lid - snap.z,
                        snap.x - walls.left,
                        walls.right - snap.x,
                    ]
                )
            ),
        )
    return config, solver, solver.snapshot(), closest


def test_tank_no_particle_ever_crosses_a_wall(tank_at_rest):
    # Every 250 steps the health check fails the run if a particle is outside the
    # wall lines; the closest approach must also stay above half a spacing, the
    # distance at which the paper's lattice starts (measured: about 1.1 dp).
    config, _, _, closest = tank_at_rest
    assert closest > 0.5 * config.case.particle_spacing


def test_tank_pressure_is_hydrostatic(tank_at_rest):
    # Bed pressure and interior pressure gradient within 10 % of rho g H and
    # rho g: the SPH pressure of a disordered particle set fluctuates by a few
    # per cent of rho g H (measured 0.95 - 1.04 rho g H over the run).
    config, _, snap, _ = tank_at_rest
    rho_g = config.case.density_heavy * config.case.gravity
    x_edges = np.linspace(0.0, config.case.tank_length, 9)
    bed = diag.bed_pressure(
        snap.x, snap.z, snap.density, snap.pressure, x_edges, geometry_of(config)
    )
    assert np.nanmean(bed) == pytest.approx(rho_g * config.case.tank_depth, rel=0.10)
    interior = (snap.z > 0.25 * config.case.tank_depth) & (snap.z < 0.75 * config.case.tank_depth)
    slope = np.polyfit(snap.z[interior], snap.pressure[interior], 1)[0]
    assert -slope == pytest.approx(rho_g, rel=0.10)


@pytest.mark.xfail(
    strict=True,
    reason="paper's repulsive walls: wall-adjacent columns see half the vertical pressure "
    "gradient and circulate (measured rms 0.05-0.11 m/s); see docs/wall-calibration.md",
)
def test_tank_at_rest_stays_at_rest(tank_at_rest):
    # A fluid at rest should stay at rest: rms speed below 0.01 m/s, 5 % of the
    # s = 0.91 current speed (0.21 m/s) that the solver exists to resolve.
    _, _, snap, _ = tank_at_rest
    assert np.sqrt(np.mean(snap.u**2 + snap.w**2)) < 0.01


def test_free_surface_tank_is_hydrostatic():
    # Without a lid: the interior pressure gradient is rho g within 10 %, and the
    # top rows are unstressed (|p| below 10 % of rho g H above z = 0.9 H).
    config = narrow_tank(settle_steps=2000)
    config = dataclasses.replace(config, case=dataclasses.replace(config.case, lid=False))
    solver = Solver(config)
    solver.settle()
    snap = solver.snapshot()
    rho_g = config.case.density_heavy * config.case.gravity
    depth = config.case.tank_depth
    interior = (snap.z > 0.25 * depth) & (snap.z < 0.75 * depth)
    slope = np.polyfit(snap.z[interior], snap.pressure[interior], 1)[0]
    assert -slope == pytest.approx(rho_g, rel=0.10)
    top = snap.z > snap.z.max() - 0.1 * depth
    assert abs(np.mean(snap.pressure[top])) < 0.1 * rho_g * depth


def test_lock_with_equal_densities_stays_still():
    # No density difference, no buoyancy: in the second after gate removal, the
    # dense-labelled volume that crosses the gate must stay below 10 % of what a
    # Benjamin current at s = 0.91 would carry (U h t = 0.21 m/s x 0.1 m x 1 s).
    # The paper's walls stir the fluid (docs/wall-calibration.md): measured 5 %.
    config = small_config(case={"density_light": 1000.0, "nx": 200}, scheme={"settle_steps": 2000})
    solver = Solver(config)
    solver.settle()
    solver.remove_gate()
    solver.advance_to(1.0)
    snap = solver.snapshot()
    volume = snap.mass / snap.density
    gate = 0.5 * config.case.tank_length
    crossed = volume[(snap.phase == ParticleKind.DENSE) & (snap.x > gate)].sum()
    benjamin = 0.5 * np.sqrt(9.81 * 0.09 * 0.2) * 0.1 * 1.0
    assert crossed < 0.10 * benjamin


LOCK_200 = dict(
    case={"nx": 200},
    scheme={"settle_steps": 2000},
    output={"t_star_end": 6.0, "output_interval": 0.1, "snapshot_t_star": ()},
)


@pytest.fixture(scope="module")
def lock_f32():
    return run(small_config(**LOCK_200))


def test_short_lock_exchange_runs_both_ways_at_a_plausible_speed(lock_f32):
    # s = 0.91, 200 x 20. Benjamin's energy-conserving current has Fr = 0.5, an
    # upper bound (0.6 allows for noise); the paper's SPH reaches 0.39 at 300 x 30.
    # A coarse run must show both currents moving the right way, the dense one at no
    # less than half Benjamin's speed: 0.25 < Fr < 0.6 (measured 0.38-0.40). The
    # light current's speed is fitted over 0.2-0.4 m of a ragged nose and moves with
    # round-off alone: four builds and precisions that agree to round-off gave 0.245,
    # 0.254, 0.29 and 0.344; it must exceed 0.4 of Benjamin's speed: 0.2 < Fr < 0.6.
    ds = lock_f32.dataset
    assert lock_f32.completed
    front = ds.front_position
    assert front.sel(current="dense").isel(t_star=-1) > 0.3
    assert front.sel(current="light").isel(t_star=-1) > 0.3
    assert (front.sel(current="dense").diff("t_star") >= -0.02).all()
    assert 0.25 < ds.froude_number.sel(current="dense") < 0.6
    assert 0.2 < ds.froude_number.sel(current="light") < 0.6


def test_f32_and_f64_agree_on_the_front(lock_f32):
    # Round-off changes individual particle paths, not the current: the dense
    # fronts of the two precisions agree within 3 particle spacings (fronts are
    # detected on columns one spacing wide) at all times (measured 2), and the
    # dense-front speed within 10 % (measured 2-6 %). The paper scheme's light nose
    # is ragged: its detected tip jumps by a few spacings with round-off alone (two
    # f32 builds that differ only in summation order: up to 4 dp apart). Measured
    # f32 against f64: median 1 dp, largest 4 dp with the grid-walk pair sums and
    # 6 dp (one output, t* = 4.6) with the neighbour lists; checked: median within
    # 2, all times within 6. The light front's speed, fitted over 0.2-0.4 m only
    # by t* = 6, differs by 8-35 %: not checked.
    config = small_config(**LOCK_200).replace(runtime={"precision": "f64"})
    ds64 = run(config).dataset
    ds32 = lock_f32.dataset
    difference = np.abs(ds64.front_position - ds32.front_position) / config.case.particle_spacing
    assert float(difference.sel(current="dense").max()) <= 3 + 1e-9
    assert float(difference.sel(current="light").median()) <= 2 + 1e-9
    assert float(difference.sel(current="light").max()) <= 6 + 1e-9
    assert float(ds64.front_speed.sel(current="dense")) == pytest.approx(
        float(ds32.front_speed.sel(current="dense")), rel=0.10
    )
