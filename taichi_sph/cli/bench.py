"""``taichi-sph bench``: throughput of the lock exchange (particle-steps per second)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..bench import DEFAULT_WARMUP
from ..config import CaseConfig, ConfigError, RuntimeConfig
from .common import EXIT_OK, add_runtime_options


def add_parser(commands) -> None:
    bench = commands.add_parser(
        "bench", help="throughput of the s = 0.91 lock exchange (particle-steps per second)"
    )
    bench.add_argument("--nx", type=int, default=500, help="resolution (default 500 x 50)")
    bench.add_argument(
        "--sweep", action="store_true", help="100x10 .. 1000x100 and about 1 million particles"
    )
    bench.add_argument(
        "--steps",
        type=int,
        default=None,
        help="timed steps (default: about 2e7 particle-steps, 10..500)",
    )
    bench.add_argument(
        "--warmup",
        type=int,
        default=DEFAULT_WARMUP,
        help=f"untimed steps first (default {DEFAULT_WARMUP})",
    )
    add_runtime_options(bench)
    bench.add_argument("--json", type=Path, default=None, help="write the results as JSON")
    bench.add_argument(
        "--compare",
        type=Path,
        default=None,
        help="JSON of an earlier bench: print the throughput ratio per size",
    )
    bench.add_argument(
        "--plot", type=Path, default=None, help="PNG of particle-steps/s against particles"
    )


def command(args: argparse.Namespace) -> int:
    from ..bench import HEADER, SWEEP_NX, format_row, measure, plot_scaling, read_json, write_json

    sizes = SWEEP_NX if args.sweep else (args.nx,)
    CaseConfig(nx=args.nx)  # validates --nx
    RuntimeConfig(arch=args.arch, precision=args.precision, threads=args.threads)
    if args.steps is not None and args.steps < 1:
        raise ConfigError(f"--steps must be >= 1, got {args.steps}")
    if args.warmup < 0:
        raise ConfigError(f"--warmup must be >= 0, got {args.warmup}")
    reference = {r.nx: r for r in read_json(args.compare)} if args.compare else {}
    print(HEADER, flush=True)
    results = []
    for nx in sizes:
        result = measure(nx, args.steps, args.warmup, args.arch, args.precision, args.threads)
        results.append(result)
        print(format_row(result, reference.get(nx)), flush=True)
    if args.json:
        write_json(results, args.json)
    if args.plot:
        plot_scaling(results, args.plot, list(reference.values()) or None)
    return EXIT_OK
