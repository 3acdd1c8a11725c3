"""``taichi-sph run CASE``: one case into a netCDF result file, with checkpoints."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from ..cases import case_of
from ..config import (
    CASES,
    SCHEME_PRESETS,
    CaseConfig,
    CheckpointConfig,
    ConfigError,
    OutputConfig,
    SchemeConfig,
    SimulationConfig,
)
from ..progress import RunProgress, froude_line
from ..study_file import apply_values, make_run_id
from .common import (
    EXIT_FAILED,
    EXIT_OK,
    add_runtime_options,
    check_writable,
    floats,
    number,
    one_line,
)


def add_parser(commands) -> None:
    run = commands.add_parser("run", help="run one case and write a netCDF result file")
    case, scheme, output = CaseConfig(), SchemeConfig(), OutputConfig()
    checkpoint = CheckpointConfig()
    run.add_argument("case", choices=CASES, help="lock-exchange, static (Fig. 11) or tank")
    run.add_argument(
        "--density-light",
        type=number,
        default=case.density_light,
        help="light fluid rest density rho1, kg m-3 (default %(default)s)",
    )
    run.add_argument(
        "--density-heavy",
        type=number,
        default=case.density_heavy,
        help="heavy fluid rest density rho2, kg m-3 (default %(default)s)",
    )
    run.add_argument(
        "--nx",
        type=int,
        default=case.nx,
        help=f"particles along the {case.tank_length:g} m tank; nz = nx H/L (default %(default)s)",
    )
    run.add_argument(
        "--depth-ratio",
        type=number,
        default=case.depth_ratio,
        help="D/H of the heavy fluid in the lock, in (0, 1] (default %(default)g)",
    )
    run.add_argument("--free-surface", action="store_true", help="no lid: a free surface")
    run.add_argument(
        "--t-star-end",
        type=number,
        default=output.t_star_end,
        help="last output time in t* = t sqrt(g'/H) (default %(default)s)",
    )
    run.add_argument(
        "--output-interval",
        type=number,
        default=output.output_interval,
        help="output spacing in t* (default %(default)s)",
    )
    run.add_argument(
        "--snapshots",
        type=floats,
        default=output.snapshot_t_star,
        help="comma-separated t* of particle snapshots "
        f"(default {','.join(f'{t:g}' for t in output.snapshot_t_star)})",
    )
    run.add_argument(
        "--snapshot-every",
        type=number,
        default=None,
        metavar="T",
        help="also store a particle snapshot every T in t* (for movies; default: none)",
    )
    run.add_argument(
        "--settle-steps",
        type=int,
        default=None,
        help="damped settling steps before gate removal (default: the scheme's, "
        f"{scheme.settle_steps} for paper)",
    )
    run.add_argument(
        "--scheme",
        choices=tuple(SCHEME_PRESETS),
        default=scheme.name,
        help=f"scheme preset: {', '.join(SCHEME_PRESETS)} (docs/validation.md; "
        "default %(default)s)",
    )
    run.add_argument(
        "--set",
        dest="settings",
        action="append",
        default=[],
        metavar="SECTION.FIELD=VALUE",
        help="set any configuration field, as a study file would (repeatable), e.g. "
        "--set scheme.density_diffusion=0.1; VALUE is read as TOML, else as text",
    )
    add_runtime_options(run)
    run.add_argument(
        "--out",
        type=Path,
        default=None,
        help="result file (default: results/<case>_s<ratio>_nx<nx>_dh<D/H>_<scheme>.nc)",
    )
    run.add_argument(
        "--force", action="store_true", help="replace an existing result file (default: refuse)"
    )
    run.add_argument("--quiet", action="store_true", help="no progress output")
    run.add_argument(
        "--checkpoint-every",
        type=int,
        default=checkpoint.every_steps,
        metavar="STEPS",
        help=f"steps between checkpoints in OUT.checkpoint/, the last {checkpoint.keep} kept "
        "(default %(default)s; 0: only when stopped by a signal)",
    )
    run.add_argument(
        "--checkpoint-minutes",
        type=number,
        default=checkpoint.every_seconds / 60,
        metavar="MINUTES",
        help="also checkpoint after this much wall time (default %(default)g)",
    )
    run.add_argument(
        "--resume",
        action="store_true",
        help="continue from the newest valid checkpoint of --out (same arguments); "
        "without one, start from the beginning",
    )
    run.add_argument(
        "--frames",
        type=Path,
        default=None,
        help="also write a PNG of each snapshot into this folder as the run goes",
    )


def _setting(text: str) -> tuple[str, object]:
    """``SECTION.FIELD=VALUE`` as a key and a value (TOML if it parses, else text)."""
    key, equals, value = text.partition("=")
    if not equals or key.count(".") != 1:
        raise ConfigError(f"--set {text!r}: expected SECTION.FIELD=VALUE, e.g. scheme.xsph_eps=0.3")
    try:
        parsed = tomllib.loads(f"value = {value}")["value"]
    except tomllib.TOMLDecodeError:
        parsed = value
    return key.strip(), parsed


def config_from_args(args: argparse.Namespace) -> SimulationConfig:
    """Validated configuration from parsed ``run`` arguments (raises ConfigError): the
    flags and then every ``--set`` take the road of a study file's values."""
    scheme: dict = {"name": args.scheme}
    if args.settle_steps is not None:
        scheme["settle_steps"] = args.settle_steps
    data = {
        "case": {
            "name": args.case,
            "density_light": args.density_light,
            "density_heavy": args.density_heavy,
            "nx": args.nx,
            "depth_ratio": args.depth_ratio,
            "lid": not args.free_surface,
        },
        "scheme": scheme,
        "runtime": {
            "arch": args.arch,
            "precision": args.precision,
            "threads": args.threads,
            "neighbour_layout": args.neighbour_layout,
            "pin_threads": args.pin_threads,
        },
        "output": {
            "t_star_end": args.t_star_end,
            "output_interval": min(args.output_interval, args.t_star_end),
            "snapshot_t_star": list(args.snapshots),
            "snapshot_every": args.snapshot_every,
        },
    }
    data = apply_values(data, dict(_setting(text) for text in args.settings), "--set")
    config = SimulationConfig.from_dict(data)
    case_of(config.case).check_densities("--density-light", "--density-heavy")
    return config


def command(args: argparse.Namespace) -> int:
    from .. import runtime
    from ..checkpoint import folder_for
    from ..locking import exclusive
    from ..preflight import check_output_file, check_resources, check_writable_folder

    config = config_from_args(args)
    if args.out is None:
        args.out = Path("results") / f"{make_run_id(config, {})}_{config.scheme.name}.nc"
    if args.out.is_file() and not (args.force or args.resume):
        raise ConfigError(
            f"{args.out} exists: --force to replace it, --resume to continue its run, or "
            "another --out"
        )
    schedule = CheckpointConfig(
        every_steps=args.checkpoint_every, every_seconds=60.0 * args.checkpoint_minutes
    )
    check_resources(config, "--threads")
    check_output_file(args.out)
    if args.frames is not None:
        check_writable_folder(args.frames, "--frames")
    check_writable(args.out)
    check_writable_folder(folder_for(args.out), "--out")
    runtime.init(config.runtime)  # an arch this machine lacks fails before the run
    lock = args.out.with_name(f".{args.out.name}.lock")
    with exclusive(lock, f"result file {args.out}") as takeover:
        if takeover is not None:
            print(f"taichi-sph: warning: {takeover}", file=sys.stderr)
        return _run_locked(args, config, schedule)


def _run_locked(
    args: argparse.Namespace, config: SimulationConfig, schedule: CheckpointConfig
) -> int:
    from ..checkpoint import CheckpointPolicy, discard, folder_for, resume_or_start
    from ..interruption import stop_on_signals
    from ..preflight import remove_stale_temporaries
    from ..result_dataset import write_dataset
    from ..simulation import run

    remove_stale_temporaries(args.out)
    policy = CheckpointPolicy(folder_for(args.out), schedule)
    resume, notes = resume_or_start(policy.folder, config, args.resume, strict=True)
    for note in notes:  # only now: a refused command line prints one line
        print(f"taichi-sph: warning: {one_line(note)}", file=sys.stderr)
    if args.resume:
        print(
            f"taichi-sph: resuming from {resume.path}"
            if resume is not None
            else f"taichi-sph: no checkpoint in {policy.folder}; starting from the beginning",
            file=sys.stderr,
        )
    progress = None if args.quiet else RunProgress()
    frames = None
    if args.frames is not None:
        from ..rendering import FrameWriter

        frames = FrameWriter(config, args.frames)
    with stop_on_signals() as stop:
        try:
            result = run(
                config,
                progress=progress,
                on_snapshot=frames,
                checkpoints=policy,
                resume=resume,
                stop=stop,
            )
        finally:
            if progress is not None:
                progress.close()
        path = write_dataset(result.dataset, args.out)
    done = f"{result.status}: {path} ({result.steps} steps, {result.wall_seconds:.1f} s wall)"
    if result.interrupted:
        print(
            f"{done}; checkpoint {result.checkpoint}; continue with the same arguments "
            "and --resume",
            file=sys.stderr,
        )
        return stop.exit_code
    if result.completed:
        discard(policy.folder)
        if args.case == "lock-exchange":
            done += "; " + froude_line(result.dataset.froude_number.sel(current="dense").item())
        print(done, file=sys.stderr)
        return EXIT_OK
    discard(policy.folder, keep_last_good=True)
    print(f"{done}; last good state in {result.checkpoint}", file=sys.stderr)
    return EXIT_FAILED
