"""Where the currents' energy goes: the energy budget (``term_work``) of full-depth lock
exchanges with a preset, at t* = 2.55 and 5.7, each term over the buoyancy energy
released by then.

    python validation/energy_sinks.py --nx 200 --s 0.91 0.976 [--scheme improved]

Prints, per run, the kinetic energy and each term of the budget in units of the
released buoyancy energy ``buoyancy_energy(0) - buoyancy_energy(t)``. The terms change
the kinetic, the *whole* potential (whose drop near s = 1 is mostly the column
settling, not the release) and the compression energy, so they are compared with the
release only to show their size; ``pressure`` carries the buoyancy's work on the flow.
``net pressure`` is pressure + walls + hydrostatic + compression: the reversible
exchange between them cancels, and what is left is what the pressure discretisation
dissipates (negative) or makes.
"""

import argparse

from taichi_sph import run
from taichi_sph.config import CaseConfig, OutputConfig, SimulationConfig, scheme_preset

TIMES = (2.55, 5.7)
NET_PRESSURE = ("pressure", "walls", "hydrostatic", "compression")
"""The terms whose reversible exchange cancels in their sum."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nx", type=int, nargs="+", default=[200])
    parser.add_argument("--s", type=float, nargs="+", default=[0.91, 0.976])
    parser.add_argument("--scheme", default="improved")
    options = parser.parse_args()
    for nx in options.nx:
        for s in options.s:
            config = SimulationConfig(
                case=CaseConfig(nx=nx, density_light=1000.0 * s, density_heavy=1000.0),
                scheme=scheme_preset(options.scheme),
                output=OutputConfig(t_star_end=max(TIMES), snapshot_t_star=()),
            )
            result = run(config)
            ds = result.dataset
            print(f"{options.scheme} {nx} x {nx // 10}, s = {s}: {result.status}")
            for t in TIMES:
                at = ds.sel(t_star=t, method="nearest")
                released = float(ds.buoyancy_energy[0] - at.buoyancy_energy)
                terms = ", ".join(
                    f"{name} {float(value) / released:+.3f}"
                    for name, value in zip(ds.term.values, at.term_work.values, strict=True)
                )
                kinetic = float(at.kinetic_energy) / released
                net = float(at.term_work.sel(term=list(NET_PRESSURE)).sum()) / released
                print(
                    f"  t* = {float(at.t_star):.2f}: released {released:.4g} J/m; "
                    f"kinetic {kinetic:.3f}; {terms}; net pressure {net:+.3f}"
                )


if __name__ == "__main__":
    main()
