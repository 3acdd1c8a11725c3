"""Command line: ``taichi-sph run CASE [options]``.

Bad input gets a one-line error and exit code 2; a run that goes unstable
writes what it has and exits 1.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

from .bench import DEFAULT_WARMUP
from .cases import case_of
from .config import (
    ARCHES,
    CASES,
    PRECISIONS,
    SCHEME_PRESETS,
    ArchUnavailable,
    CaseConfig,
    CheckpointConfig,
    ConfigError,
    OutputConfig,
    RuntimeConfig,
    SchemeConfig,
    SimulationConfig,
    scheme_preset,
)

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


class Progress:
    """A progress bar on a terminal, plain log lines (every 10 %) otherwise."""

    def __init__(self, stream=sys.stderr) -> None:
        self.stream = stream
        self.tty = stream.isatty()
        self.start = time.perf_counter()
        self.stage_start = self.start
        self.stage = ""
        self.last_decile = -1
        self.last_steps = 0

    def __call__(self, stage: str, done: float, total: float, steps: int) -> None:
        now = time.perf_counter()
        if stage != self.stage:
            if self.tty and self.stage:
                self.stream.write("\n")
            self.stage, self.stage_start, self.last_decile = stage, now, -1
            self.stage_steps = steps
        elapsed = now - self.stage_start
        share = done / total if total else 1.0
        rate = (steps - self.stage_steps) / elapsed if elapsed > 0 else 0.0
        eta = f"{elapsed * (1 - share) / share:6.1f} s" if share > 0 else "    -- s"
        what = (
            f"step {int(done)}/{int(total)}"
            if stage == "settling"
            else (f"t* {done:.2f}/{total:.2f}")
        )
        line = f"{stage:>8}: {what}  {rate:7.1f} steps/s  elapsed {elapsed:6.1f} s  ETA {eta}"
        if self.tty:
            filled = int(30 * share)
            self.stream.write(f"\r[{'#' * filled}{'.' * (30 - filled)}] {line}")
            if share >= 1:
                self.stream.write("\n")
        else:
            decile = int(10 * share)
            if decile > self.last_decile:
                self.last_decile = decile
                self.stream.write(line + "\n")
        self.stream.flush()


def _number(text: str) -> float:
    """A finite float (argparse type)."""
    try:
        value = float(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from error
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(_number(v) for v in text.split(",") if v.strip())
    except argparse.ArgumentTypeError as error:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated finite numbers, got {text!r}"
        ) from error


def _one_line(message: object) -> str:
    """``message`` with line breaks shown as ``\\n``, so every error is one line."""
    return str(message).replace("\r", "\\r").replace("\n", "\\n")


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``taichi-sph run: error: ...``, exit code 2)."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"{_one_line(self.prog)}: error: {_one_line(message)}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="taichi-sph", description="Two-phase WCSPH lock-exchange solver (Taichi)."
    )
    commands = parser.add_subparsers(dest="command", required=True)
    run = commands.add_parser("run", help="run one case and write a netCDF result file")
    defaults_case, defaults_scheme, defaults_out = CaseConfig(), SchemeConfig(), OutputConfig()
    defaults_checkpoint = CheckpointConfig()
    run.add_argument("case", choices=CASES, help="lock-exchange, static (Fig. 11) or tank")
    run.add_argument(
        "--density-light",
        type=_number,
        default=defaults_case.density_light,
        help="light fluid rest density rho1, kg m-3 (default %(default)s)",
    )
    run.add_argument(
        "--density-heavy",
        type=_number,
        default=defaults_case.density_heavy,
        help="heavy fluid rest density rho2, kg m-3 (default %(default)s)",
    )
    run.add_argument(
        "--nx",
        type=int,
        default=defaults_case.nx,
        help="particles along the 2 m tank; nz = nx/10 (default %(default)s)",
    )
    run.add_argument(
        "--depth-ratio",
        type=_number,
        default=defaults_case.depth_ratio,
        help="D/H of the heavy fluid in the lock, in (0, 1] (default 1)",
    )
    run.add_argument("--free-surface", action="store_true", help="no lid: a free surface")
    run.add_argument(
        "--t-star-end",
        type=_number,
        default=defaults_out.t_star_end,
        help="last output time in t* = t sqrt(g'/H) (default %(default)s)",
    )
    run.add_argument(
        "--output-interval",
        type=_number,
        default=defaults_out.output_interval,
        help="output spacing in t* (default %(default)s)",
    )
    run.add_argument(
        "--snapshots",
        type=_floats,
        default=defaults_out.snapshot_t_star,
        help="comma-separated t* of particle snapshots (default 0,2.55,4.95,5.7)",
    )
    run.add_argument(
        "--settle-steps",
        type=int,
        default=None,
        help="damped settling steps before gate removal (default: the scheme's, "
        f"{defaults_scheme.settle_steps} for paper)",
    )
    run.add_argument(
        "--scheme",
        choices=tuple(SCHEME_PRESETS),
        default="paper",
        help="scheme preset: paper (the paper's) or improved (docs/validation.md)",
    )
    run.add_argument("--arch", choices=ARCHES, default="cpu")
    run.add_argument("--precision", choices=PRECISIONS, default="f32")
    run.add_argument("--threads", type=int, default=None, help="CPU threads (default: all)")
    run.add_argument(
        "--out", type=Path, default=Path("results/run.nc"), help="result file (default %(default)s)"
    )
    run.add_argument("--quiet", action="store_true", help="no progress output")
    run.add_argument(
        "--checkpoint-every",
        type=int,
        default=defaults_checkpoint.every_steps,
        metavar="STEPS",
        help="steps between checkpoints in OUT.checkpoint/, the last two kept "
        "(default %(default)s; 0: only when stopped by a signal)",
    )
    run.add_argument(
        "--checkpoint-minutes",
        type=_number,
        default=defaults_checkpoint.every_seconds / 60,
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

    study = commands.add_parser(
        "study",
        help="run a study grid (or: study list, study show NAME)",
        description="Run every point of a study into DIR/runs/<run_id>.nc and DIR/study.nc; "
        "'taichi-sph study list' lists the predefined studies, 'taichi-sph study show NAME' "
        "prints a study's grid.",
    )
    study.add_argument("target", help="a predefined study name or a TOML file; or list, show")
    study.add_argument("name", nargs="?", help="the study to show (with 'show')")
    study.add_argument(
        "--out", type=Path, default=None, help="study directory (default results/<study name>)"
    )
    study.add_argument("--workers", type=int, default=1, help="runs at a time (default 1)")
    study.add_argument(
        "--scheduler",
        default=None,
        help="address of a dask.distributed scheduler, e.g. tcp://host:8786",
    )
    study.add_argument("--force", action="store_true", help="rerun completed runs too")
    study.add_argument("--quiet", action="store_true", help="no progress output")

    snapshot = commands.add_parser(
        "snapshot", help="render stored particle states of a run file to PNG (headless)"
    )
    snapshot.add_argument("run_file", type=Path, help="a run's netCDF file")
    which = snapshot.add_mutually_exclusive_group()
    which.add_argument(
        "--t-star", type=_number, default=None, help="the snapshot nearest this t* (default: all)"
    )
    which.add_argument("--all", action="store_true", help="every stored snapshot (default)")
    snapshot.add_argument(
        "--color",
        "--colour",
        dest="colour",
        default="phase",
        choices=("phase", "pressure", "speed", "density"),
    )
    snapshot.add_argument(
        "--out", type=Path, default=None, help="folder for the PNGs (default: beside the run file)"
    )
    snapshot.add_argument(
        "--movie", type=Path, default=None, help="also write an animated GIF of all snapshots"
    )

    report = commands.add_parser(
        "report", help="the paper's figures and a table of a study (STUDY_DIR/report/)"
    )
    report.add_argument("study_dir", type=Path, help="a study directory (holding study.nc)")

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
        "--warmup", type=int, default=DEFAULT_WARMUP, help="untimed steps first (default 50)"
    )
    bench.add_argument("--arch", choices=ARCHES, default="cpu")
    bench.add_argument("--precision", choices=PRECISIONS, default="f32")
    bench.add_argument("--threads", type=int, default=None, help="CPU threads (default: all)")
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
    return parser


def config_from_args(args: argparse.Namespace) -> SimulationConfig:
    """Validated configuration from parsed ``run`` arguments (raises ConfigError)."""
    case = CaseConfig(
        name=args.case,
        density_light=args.density_light,
        density_heavy=args.density_heavy,
        nx=args.nx,
        depth_ratio=args.depth_ratio,
        lid=not args.free_surface,
    )
    case_of(case).check_densities("--density-light", "--density-heavy")
    return SimulationConfig(
        case=case,
        scheme=scheme_preset(
            args.scheme,
            **({} if args.settle_steps is None else {"settle_steps": args.settle_steps}),
        ),
        runtime=RuntimeConfig(arch=args.arch, precision=args.precision, threads=args.threads),
        output=OutputConfig(
            t_star_end=args.t_star_end,
            output_interval=min(args.output_interval, args.t_star_end),
            snapshot_t_star=args.snapshots,
        ),
    )


def check_writable(path: Path) -> None:
    """Fail early (ConfigError) if ``path`` cannot be written."""
    if path.is_dir():
        raise ConfigError(f"output path {path} is a directory; give a file name")
    parent = path.parent if str(path.parent) else Path(".")
    try:
        parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=parent, prefix=".write-test-"):
            pass
    except OSError as error:
        raise ConfigError(f"cannot write to {parent}: {error.strerror or error}") from error


def _run_command(args: argparse.Namespace) -> int:
    from .checkpoint import (
        CheckpointPolicy,
        check_resumable,
        discard,
        folder_for,
        latest_checkpoint,
        step_files,
    )
    from .interruption import stop_on_signals
    from .result_dataset import write_dataset
    from .simulation import run

    config = config_from_args(args)
    policy = CheckpointPolicy(
        folder_for(args.out),
        CheckpointConfig(
            every_steps=args.checkpoint_every, every_seconds=60.0 * args.checkpoint_minutes
        ),
    )
    resume = None
    problems: list[str] = []
    if args.resume:
        resume = latest_checkpoint(policy.folder, problems)
        if resume is not None:
            check_resumable(resume, config)
    elif step_files(policy.folder):
        raise ConfigError(
            f"{policy.folder} holds checkpoints of an earlier run: add --resume to continue "
            "it, or delete the folder"
        )
    check_writable(args.out)
    check_writable(policy.folder / "step.npz")
    for problem in problems:  # only now: a refused command line prints one line
        print(f"taichi-sph: warning: skipped {_one_line(problem)}", file=sys.stderr)
    if args.resume:
        print(
            f"taichi-sph: resuming from {resume.path}"
            if resume is not None
            else f"taichi-sph: no checkpoint in {policy.folder}; starting from the beginning",
            file=sys.stderr,
        )
    progress = None if args.quiet else Progress()
    frames = None
    if args.frames is not None:
        from .rendering import FrameWriter

        frames = FrameWriter(config, args.frames)
    with stop_on_signals() as stop:
        result = run(
            config,
            progress=progress,
            on_snapshot=frames,
            checkpoints=policy,
            resume=resume,
            stop=stop,
        )
        try:
            path = write_dataset(result.dataset, args.out)
        except OSError as error:
            raise OSError(
                error.errno, f"cannot write {args.out}: {error.strerror or error}"
            ) from error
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
        fr = result.dataset.froude_number.sel(current="dense").item()
        print(f"{done}; dense-front Froude number {fr:.3f}", file=sys.stderr)
        return EXIT_OK
    discard(policy.folder, keep_last_good=True)
    print(f"{done}; last good state in {result.checkpoint}", file=sys.stderr)
    return EXIT_FAILED


def _study_list() -> int:
    from .study import load_study, study_files

    print(f"{'name':<22} {'runs':>4} {'particles':>9}  description / cost")
    for name in study_files():
        study = load_study(name)
        print(
            f"{name:<22} {len(study.points):>4} {study.largest_particle_count:>9}  "
            f"{study.description}\n{'':<38}{study.cost}"
        )
    return EXIT_OK


def _study_show(name: str | None) -> int:
    from .study import load_study

    if not name:
        raise ConfigError("study show needs a study name or file")
    study = load_study(name)
    print(f"{study.name}: {study.description} ({study.cost})")
    for point in study.points:
        case = point.config.case
        print(
            f"  {point.run_id:<40} s={case.density_ratio:.3f} nx={case.nx} nz={case.nz} "
            f"D/H={case.depth_ratio:g} t*_end={point.config.output.t_star_end:g}"
        )
    return EXIT_OK


def _study_command(args: argparse.Namespace) -> int:
    from .interruption import stop_on_signals
    from .study import load_study, open_study, run_study

    if args.target == "list":
        return _study_list()
    if args.target == "show":
        return _study_show(args.name)
    if args.workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {args.workers}")
    study = load_study(args.target)
    out = args.out if args.out is not None else Path("results") / study.name
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out} exists and is not a directory")
    with stop_on_signals() as stop:
        path = run_study(
            args.target,
            out=out,
            workers=args.workers,
            scheduler=args.scheduler,
            force=args.force,
            progress=not args.quiet,
            stop=stop,
        )
    with open_study(path) as ds:
        completed = int(ds.attrs["completed"])
        total = int(ds.attrs["runs"])
    print(f"{completed}/{total} runs completed: {path}", file=sys.stderr)
    if stop.requested:
        print("taichi-sph: stopped; rerun the same command to continue", file=sys.stderr)
        return stop.exit_code
    return EXIT_OK if completed == total else EXIT_FAILED


def _snapshot_command(args: argparse.Namespace) -> int:
    from .rendering import save_snapshots

    if not args.run_file.is_file():
        raise ConfigError(f"{args.run_file} does not exist")
    out = args.out if args.out is not None else args.run_file.parent / "snapshots"
    try:
        written = save_snapshots(args.run_file, out, args.t_star, args.colour, args.movie)
    except (OSError, ValueError) as error:
        raise ConfigError(f"{args.run_file} is not a readable run file ({error})") from error
    for path in written:
        print(path)
    return EXIT_OK


def _report_command(args: argparse.Namespace) -> int:
    from .report import write_report

    print(write_report(args.study_dir))
    return EXIT_OK


def _bench_command(args: argparse.Namespace) -> int:
    from .bench import HEADER, SWEEP_NX, format_row, measure, plot_scaling, read_json, write_json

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


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``taichi-sph`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "run":
            return _run_command(args)
        if args.command == "study":
            return _study_command(args)
        if args.command == "bench":
            return _bench_command(args)
        if args.command == "snapshot":
            return _snapshot_command(args)
        if args.command == "report":
            return _report_command(args)
    except ConfigError as error:
        print(f"taichi-sph: error: {_one_line(error)}", file=sys.stderr)
        return EXIT_USAGE
    except ArchUnavailable as error:
        print(f"taichi-sph: error: {_one_line(error)}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("taichi-sph: interrupted", file=sys.stderr)
        return 130
    except OSError as error:  # e.g. a full disk: earlier results and checkpoints are intact
        print(f"taichi-sph: error: {_one_line(error)}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
