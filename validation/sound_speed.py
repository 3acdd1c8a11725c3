"""The artificial sound speed as a trade-off: lock exchanges and the buoyancy's
compression error over ``sound_speed_factor`` (``c0 = factor sqrt(2 g H)``).

    python validation/sound_speed.py --factors 10 7 5 4 --s 0.976 0.91 --nx 400 \\
        --out results/sound-speed [--scheme improved] [--set FIELD=JSON]

For each density ratio and factor, one full-depth lock exchange to t* = 8. Printed
per run: c0 (m/s); the compression error of the initial state, i.e. how much larger
the reduced gravity of the lock's columns (from the particles' own hydrostatic
densities, :func:`~taichi_sph.diagnostics.reduced_gravity_of_columns`) is than
``g (1 - s)`` (%: with one Tait ``B`` for both phases the dense column is compressed
more; with ``equal_sound_speeds`` both alike); the dense and light
Froude numbers; h/H; kinetic over released buoyancy energy at t* = 2.55 and 5.7; the
viscosity, shifting and Shepard shares of the energy budget at t* = 5.7 and its net
pressure share (pressure + walls + hydrostatic + compression: what the pressure
discretisation dissipates), over the release; the steps and the wall time. Run files
go to ``--out``.

    python validation/sound_speed.py --static 6 --factors 10 7 5 4 3 --s 0.976 0.91

runs the static two-layer tank of ``static_factors.py`` (0.6 m x 0.2 m, 60 x 20) to
``--static`` seconds instead: the other side of the trade-off, the particle noise
(interface departure, rms speed, pressure departure from hydrostatic).
"""

import argparse
import json
from pathlib import Path

from energy_budget import kinetic_over_released_at
from static_factors import static_output, static_row

from taichi_sph.config import CaseConfig, OutputConfig, SimulationConfig, scheme_preset
from taichi_sph.diagnostics import reduced_gravity_of_columns
from taichi_sph.initial_conditions import build_initial_state
from taichi_sph.parameters import derive
from taichi_sph.particle_kinds import ParticleKind
from taichi_sph.result_dataset import write_dataset
from taichi_sph.simulation import run

SHARES = ("viscosity", "shifting", "shepard")
"""Energy-budget terms shown, at t* = 5.7, over the released buoyancy energy."""
NET_PRESSURE = ("pressure", "walls", "hydrostatic", "compression")
"""The terms whose reversible exchange cancels in their sum ("net pressure")."""


def compression_error(config: SimulationConfig) -> float:
    """How much the reduced gravity of the initial dense and light columns exceeds
    ``g (1 - s)`` (fraction): the buoyancy error of weak compressibility."""
    state = build_initial_state(config)
    g_reduced = reduced_gravity_of_columns(state.density, state.phase == ParticleKind.DENSE)
    return g_reduced / (1.0 - config.case.density_ratio) - 1.0


def static_tanks(args: argparse.Namespace) -> None:
    """The static-tank table over ``args.s`` and ``args.factors``."""
    print(
        "| s | factor | RMS departure (dp) | crossed (%) | rms speed (m/s) | p noise (Pa) "
        "| wall (s) |"
    )
    print("|---" * 7 + "|")
    for s in args.s:
        case = CaseConfig(name="static", nx=60, tank_length=0.6, density_light=1000.0 * s)
        output = static_output(case, args.static)
        for factor in args.factors:
            scheme = scheme_preset(args.scheme, **dict(args.set), sound_speed_factor=factor)
            config = SimulationConfig(case=case, scheme=scheme, output=output)
            print(f"| {s} | {factor:g} | {static_row(config)} |", flush=True)


def _setting(text: str) -> tuple[str, object]:
    key, _, value = text.partition("=")
    return key, json.loads(value)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--factors", type=float, nargs="+", default=[10.0, 7.0, 5.0, 4.0])
    parser.add_argument("--s", type=float, nargs="+", default=[0.976, 0.91])
    parser.add_argument("--nx", type=int, default=400)
    parser.add_argument("--scheme", default="improved")
    parser.add_argument("--set", type=_setting, action="append", default=[])
    parser.add_argument("--out", type=Path, default=Path("results/sound-speed"))
    parser.add_argument("--static", type=float, help="run the static tank to this time, s")
    args = parser.parse_args()
    if args.static is not None:
        static_tanks(args)
        return
    args.out.mkdir(parents=True, exist_ok=True)
    print(
        "| s | factor | c0 (m/s) | g' error (%) | Fr_H dense / light | h/H "
        "| KE / released, t* = 2.55, 5.7 | " + " | ".join(SHARES) + " | net pressure "
        "| steps | wall (s) |"
    )
    print("|---" * (10 + len(SHARES)) + "|")
    for s in args.s:
        for factor in args.factors:
            case = CaseConfig(nx=args.nx, density_light=1000.0 * s, density_heavy=1000.0)
            scheme = scheme_preset(args.scheme, **dict(args.set), sound_speed_factor=factor)
            config = SimulationConfig(case=case, scheme=scheme, output=OutputConfig(t_star_end=8.0))
            lead = (
                f"| {s} | {factor:g} | {derive(config).sound_speed:.2f} | "
                f"{100 * compression_error(config):.2f} |"
            )
            result = run(config)
            write_dataset(result.dataset, args.out / f"s{s}-c{factor:g}.nc")
            ds = result.dataset
            if not result.completed:
                print(f"{lead} {result.status} |" + " |" * (5 + len(SHARES)), flush=True)
                continue
            fr = ds.froude_number
            depth = ds.current_depth.sel(current="dense").where(ds.t_star >= 3.0).mean()
            late = ds.sel(t_star=5.7)
            released = float(ds.buoyancy_energy[0] - late.buoyancy_energy)
            shares = " | ".join(
                f"{float(late.term_work.sel(term=list(terms)).sum()) / released:+.3f}"
                for terms in [(term,) for term in SHARES] + [NET_PRESSURE]
            )
            print(
                f"{lead} {float(fr.sel(current='dense')):.3f} / "
                f"{float(fr.sel(current='light')):.3f} | "
                f"{float(depth) / case.tank_depth:.3f} | {kinetic_over_released_at(ds, 2.55):.3f}, "
                f"{kinetic_over_released_at(ds, 5.7):.3f} | {shares} | {int(ds.steps)} | "
                f"{result.wall_seconds:.0f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
