"""Spurious speeds in a single-fluid tank at rest, near and away from the walls.

python validation/tank_noise.py --gap 1.75 --nx 40 --length 0.4 --settle 3000
python validation/tank_noise.py --scheme improved --settle 0
python validation/tank_noise.py --scheme improved --settle 0 --set particle_shifting=0
"""

import argparse
import json

import numpy as np

from taichi_sph.config import CaseConfig, SimulationConfig, scheme_preset
from taichi_sph.solver import Solver


def _setting(text: str) -> tuple[str, object]:
    key, _, value = text.partition("=")
    return key, json.loads(value)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scheme", default="paper", help="scheme preset")
    parser.add_argument("--gap", type=float, default=None, help="wall_gap, dp (repulsive walls)")
    parser.add_argument("--nx", type=int, default=40)
    parser.add_argument("--length", type=float, default=0.4, help="tank length, m")
    parser.add_argument("--settle", type=int, default=3000)
    parser.add_argument("--damping", type=float, default=None)
    parser.add_argument(
        "--set", type=_setting, action="append", default=[], help="scheme field=JSON value"
    )
    args = parser.parse_args()
    changes = dict(args.set, settle_steps=args.settle)
    if args.gap is not None:
        changes["wall_gap"] = args.gap
    if args.damping is not None:
        changes["settle_damping"] = args.damping
    config = SimulationConfig(
        case=CaseConfig(name="tank", nx=args.nx, tank_length=args.length),
        scheme=scheme_preset(args.scheme, **changes),
    )
    solver = Solver(config)
    dp, walls = config.case.particle_spacing, solver.tank_walls
    solver.settle()
    solver.remove_gate()
    print("time (s) | rms speed (m/s): all, > 4 dp from walls, > 7 dp from walls")
    for _ in range(6):
        solver.advance_to(solver.time + 500 * solver.time_step())
        snap = solver.snapshot()
        speed = np.hypot(snap.u, snap.w)
        distance = (
            np.minimum.reduce(
                [snap.z - walls.bed, walls.lid - snap.z, snap.x - walls.left, walls.right - snap.x]
            )
            / dp
        )
        rms = [
            np.sqrt(np.mean(speed[mask] ** 2))
            for mask in (distance > -1, distance > 4, distance > 7)
        ]
        print(f"{solver.time:8.2f} | {rms[0]:.4f} {rms[1]:.4f} {rms[2]:.4f}")


if __name__ == "__main__":
    main()
