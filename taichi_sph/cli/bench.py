"""``taichi-sph bench``: throughput of the lock exchange per scheme preset, repeated
within one call (median, min and max, spread), and the wall time per simulated second."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

from ..bench import (
    DEFAULT_PARTICLE_STEPS,
    DEFAULT_REPEATS,
    DEFAULT_SCHEMES,
    DEFAULT_WARMUP,
    MAX_WINDOW_STEPS,
)
from ..config import SCHEME_PRESETS, CaseConfig, ConfigError, RuntimeConfig
from .common import EXIT_OK, add_runtime_options, number


def add_parser(commands) -> None:
    bench = commands.add_parser(
        "bench",
        help="throughput of the s = 0.91 lock exchange (particle-steps per second)",
        description="Each size and preset in a fresh process: a warm-up, then --repeat timed "
        "windows, the presets' windows alternating; prints the median with the min and max, "
        "their spread (half the range over the median), the wall time per simulated "
        "second with the preset's own time step, and each later preset's windows over the "
        "first preset's, window by window.",
    )
    bench.add_argument(
        "--nx", type=int, nargs="+", default=[500], help="resolutions (default 500: 500 x 50)"
    )
    bench.add_argument(
        "--scheme",
        nargs="+",
        choices=tuple(SCHEME_PRESETS),
        default=list(DEFAULT_SCHEMES),
        help=f"presets, side by side (default {' '.join(DEFAULT_SCHEMES)})",
    )
    bench.add_argument(
        "--sweep", action="store_true", help="100x10 .. 1000x100 and about 1 million particles"
    )
    bench.add_argument(
        "--repeat",
        type=int,
        default=DEFAULT_REPEATS,
        help=f"timed windows per size and preset (default {DEFAULT_REPEATS})",
    )
    window = bench.add_mutually_exclusive_group()
    window.add_argument(
        "--particle-steps",
        type=number,
        default=DEFAULT_PARTICLE_STEPS,
        help=f"particle-steps of each window (default {DEFAULT_PARTICLE_STEPS:.0e}: the same "
        f"steps in every call for one size and preset, at most {MAX_WINDOW_STEPS:,})",
    )
    window.add_argument(
        "--seconds",
        type=number,
        default=None,
        help="wall time of each window instead, s (its steps from a short timing, so they "
        "differ from call to call)",
    )
    window.add_argument("--steps", type=int, default=None, help="timed steps per window")
    bench.add_argument(
        "--warmup",
        type=int,
        default=DEFAULT_WARMUP,
        help=f"untimed steps first (default {DEFAULT_WARMUP})",
    )
    bench.add_argument(
        "--energy-budget",
        choices=("on", "off"),
        default="on",
        help="book the energy budget, as a run does by default (default on; it costs about "
        "a sixth of a step)",
    )
    add_runtime_options(bench)
    bench.add_argument("--json", type=Path, default=None, help="write the results as JSON")
    bench.add_argument(
        "--compare",
        type=Path,
        default=None,
        help="JSON of an earlier bench: print the ratio of the medians per size and preset",
    )
    bench.add_argument(
        "--plot", type=Path, default=None, help="PNG of particle-steps/s against particles"
    )
    bench.add_argument(
        "--quiet", action="store_true", help="no line per timed window on standard error"
    )


def window_progress(nx: int, repeats: int) -> Callable[[str, int, float], None]:
    """A bench's ``on_window``: one line per timed window on standard error."""

    def report(scheme: str, k: int, rate: float) -> None:
        print(
            f"  {nx} {scheme}: window {k}/{repeats}, {rate / 1e6:.3f} M particle-steps/s",
            file=sys.stderr,
            flush=True,
        )

    return report


def command(args: argparse.Namespace) -> int:
    from ..bench import (
        HEADER,
        SWEEP_NX,
        format_pairing,
        format_row,
        measure_side_by_side,
        plot_scaling,
        read_json,
        write_json,
    )

    sizes = SWEEP_NX if args.sweep else tuple(args.nx)
    for nx in sizes:
        CaseConfig(nx=nx)  # validates --nx
    runtime_config = RuntimeConfig(
        arch=args.arch,
        precision=args.precision,
        threads=args.threads,
        neighbour_layout=args.neighbour_layout,
        pin_threads=args.pin_threads,
    )
    if args.steps is not None and args.steps < 1:
        raise ConfigError(f"--steps must be >= 1, got {args.steps}")
    if args.warmup < 0:
        raise ConfigError(f"--warmup must be >= 0, got {args.warmup}")
    if args.repeat < 1:
        raise ConfigError(f"--repeat must be >= 1, got {args.repeat}")
    if args.seconds is not None and args.seconds <= 0:
        raise ConfigError(f"--seconds must be positive, got {args.seconds:g}")
    if args.particle_steps < 1:
        raise ConfigError(f"--particle-steps must be >= 1, got {args.particle_steps:g}")
    reference = {(r.nx, r.scheme): r for r in read_json(args.compare)} if args.compare else {}
    print(HEADER, flush=True)
    results = []
    for nx in sizes:
        timed = measure_side_by_side(
            nx,
            args.scheme,
            args.steps,
            args.warmup,
            args.repeat,
            args.seconds,
            runtime_config,
            energy_budget=args.energy_budget == "on",
            particle_steps=round(args.particle_steps),
            on_window=None if args.quiet else window_progress(nx, args.repeat),
        )
        for result in timed:
            print(format_row(result, reference.get((nx, result.scheme))), flush=True)
        for result in timed[1:]:
            print(format_pairing(result, timed[0]), flush=True)
        results += timed
    if args.json:
        write_json(results, args.json)
    if args.plot:
        plot_scaling(results, args.plot, list(reference.values()) or None)
    return EXIT_OK
