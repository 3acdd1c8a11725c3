"""Calibrate the wall model on a single-fluid tank at rest (SCHEME.md, "Known difficulty").

For each wall setting: settle with damping, then run undamped, and report
the settled compression, the hydrostatic fit of the pressure (bed pressure
against rho g H), the closest approach of any particle to a wall, and the
largest speed during the undamped run.

    python validation/wall_calibration.py --nx 200 --settle 3000 --free 3000
"""

import argparse
import itertools
import time

import numpy as np

from taichi_sph.config import CaseConfig, SchemeConfig, SimulationConfig
from taichi_sph.solver import SimulationError, Solver


def measure(case: CaseConfig, scheme: SchemeConfig, free_steps: int) -> dict:
    config = SimulationConfig(case=case, scheme=scheme)
    solver = Solver(config)
    walls = solver.tank_walls
    h_depth = case.tank_depth
    rho0, g = case.density_heavy, case.gravity
    result = {"status": "ok"}
    start = time.perf_counter()
    min_gap = np.inf
    max_speed = 0.0
    rms_speed = 0.0
    try:
        solver.settle()
        settled = solver.snapshot()
        solver.remove_gate()
        for _ in range(free_steps // 100):
            solver.advance_to(solver.time + 100 * solver.time_step())
            snap = solver.snapshot()
            gaps = [
                snap.z - walls.bed,
                walls.lid - snap.z,
                snap.x - walls.left,
                walls.right - snap.x,
            ]
            min_gap = min(min_gap, min(float(v.min()) for v in gaps))
            speed = np.hypot(snap.u, snap.w)
            max_speed = max(max_speed, float(speed.max()))
            rms_speed = max(rms_speed, float(np.sqrt(np.mean(speed**2))))
    except SimulationError as error:
        result["status"] = error.reason
        settled = solver.snapshot()
    interior = (settled.z > 0.25 * h_depth) & (settled.z < 0.75 * h_depth)
    slope, intercept = np.polyfit(settled.z[interior], settled.pressure[interior], 1)
    dp = case.particle_spacing
    result.update(
        compression=float(settled.density.mean() / rho0 - 1),
        bed_pressure_ratio=float(intercept / (rho0 * g * h_depth)),
        gradient_ratio=float(-slope / (rho0 * g)),
        bed_gap=float((settled.z - walls.bed).min() / dp),
        lid_gap=float((walls.lid - settled.z).min() / dp),
        min_gap_free=float(min_gap / dp),
        max_speed_free=max_speed,
        rms_speed_free=rms_speed,
        wall=time.perf_counter() - start,
    )
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nx", type=int, default=200)
    parser.add_argument("--settle", type=int, default=3000)
    parser.add_argument("--free", type=int, default=3000)
    parser.add_argument("--gaps", default="0.5,1.0,1.5")
    parser.add_argument("--normalisations", default="unit-integral,unnormalised")
    parser.add_argument("--stiffness", default="2.0")
    parser.add_argument("--forms", default="inverse-distance")
    args = parser.parse_args()
    case = CaseConfig(name="tank", nx=args.nx)
    print(
        f"{'form':>7} {'normalisation':>14} {'K/gH':>5} {'gap':>4} | {'compr.%':>7} "
        f"{'p_bed/rgH':>9} {'dp/dz/rg':>8} {'bed gap':>7} {'lid gap':>7} {'min gap':>7} "
        f"{'max |v|':>8} {'rms |v|':>8} | status"
    )
    for form, norm, k, gap in itertools.product(
        args.forms.split(","),
        args.normalisations.split(","),
        [float(v) for v in args.stiffness.split(",")],
        [float(v) for v in args.gaps.split(",")],
    ):
        scheme = SchemeConfig(
            boundary_kernel_normalisation=norm,
            boundary_force_form=form,
            boundary_stiffness_factor=k,
            wall_gap=gap,
            settle_steps=args.settle,
        )
        r = measure(case, scheme, args.free)
        print(
            f"{form[:7]:>7} {norm:>14} {k:5.1f} {gap:4.2f} | {100 * r['compression']:7.3f} "
            f"{r['bed_pressure_ratio']:9.3f} {r['gradient_ratio']:8.3f} {r['bed_gap']:7.2f} "
            f"{r['lid_gap']:7.2f} {r['min_gap_free']:7.2f} {r['max_speed_free']:8.4f} "
            f"{r['rms_speed_free']:8.4f} | "
            f"{r['status']}",
            flush=True,
        )


if __name__ == "__main__":
    main()
