"""Throughput benchmark: the s = 0.91 lock exchange of each scheme preset, timed over
several windows in one process, so that one call says how much a figure spreads.

Every window times the same steps: the solver is restored to the state after the
warm-up before each one (a bitwise restart), so the repeats differ only by the
machine. Timed one after another instead, the windows would time different flows:
the current accelerates, and the neighbour lists fall due more and more often
(45 rebuilds in the first 400 steps of the paper preset at 500 x 50, 165 in the
fifth 400).

Speed is measured here, never in a test. Each size and preset runs in its own
spawned process, so peak memory and compile times belong to it alone, and the presets'
windows alternate (one process computing at a time), so that a drift of the machine's
speed during a call does not pass for a difference between presets. The figure of
merit is particle-steps per second (fluid and wall particles, as PySPH counts them;
fluid-particle-steps are in the JSON too) and the wall time per simulated second.

Each window's CPU time (all the process's threads) is kept beside its wall time: the
table's ``cpu+-`` is its spread and ``busy`` the median share of the wall time the
threads computed rather than waited (CPU time over wall time times threads), so a call
shows whether a slow window did more work or waited longer.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import resource
import statistics
import time
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from .config import RuntimeConfig

PAPER_SECONDS_PER_SIMULATED_SECOND = 31 * 60
"""The paper: about 31 min of one 2 GHz CPU per simulated second at 500 x 50."""
PAPER_PARTICLES = 28200
"""Fluid and boundary particles of the paper's 500 x 50 run."""
SWEEP_NX = (100, 200, 300, 500, 700, 1000, 3160)
"""Sweep sizes: 100 x 10 to 1000 x 100, and 3160 x 316 (about 1 million fluid particles)."""
DEFAULT_WARMUP = 50
"""Untimed steps: past the first Shepard step (step 40) and a neighbour-list rebuild,
so that no kernel is compiled inside the timed steps."""
DEFAULT_REPEATS = 5
DEFAULT_PARTICLE_STEPS = 50_000_000
"""Particle-steps of each timed window unless the steps or a wall time are given: for
one size and preset the same steps in every call and every version (1,765 steps at
500 x 50, paper, about 10 s on the 2-core VM), so that calls time the same stretch of
the flow and compare."""
MAX_WINDOW_STEPS = 10_000
"""At most this many steps per window from :data:`DEFAULT_PARTICLE_STEPS` (the small
sizes, whose steps cost mostly the fixed cost: 100 x 10 would take 29,586)."""
MIN_WINDOW_STEPS = 10
DEFAULT_SCHEMES = ("paper", "improved")


@dataclass(frozen=True)
class BenchResult:
    """One size and preset's measurement (the keys of ``--json``); the throughput keys
    are medians over ``repeats``."""

    nx: int
    scheme: str
    particles: int
    fluid_particles: int
    steps: int
    """Steps in each timed window."""
    rebuilds: int
    """Neighbour-list rebuilds (with the cell sort) in each timed window."""
    particle_steps_per_second: float
    particle_steps_per_second_min: float
    particle_steps_per_second_max: float
    seconds_per_step: float
    time_step: float
    """The preset's time step in the timed windows, s."""
    wall_seconds_per_simulated_second: float
    speedup_vs_paper: float
    compile_seconds_cold: float
    compile_seconds_warm: float
    peak_memory_bytes: int
    arch: str
    precision: str
    threads: int
    """CPU threads the run's loops used (0 on a GPU)."""
    pinned_cores: list[int] = field(default_factory=list)
    """The core each CPU worker thread was held to (``runtime.pinned_cores``; empty: not
    pinned, or before 0.8.9, not recorded)."""
    neighbour_layout: str = "rows"
    """How the neighbour lists lie in memory (``runtime.neighbour_layout``)."""
    window_sizing: str = "unrecorded"
    """How the windows' steps were set: ``particle-steps`` (the default,
    :func:`window_steps`), ``seconds`` (from a short timing), ``steps`` (given); not
    recorded before 0.8.4."""
    alternated: list[str] = field(default_factory=list)
    """The presets whose windows alternated with this one's in its call, in the order
    timed (empty: timed alone, or, before 0.8.5, not recorded;
    :func:`measure_side_by_side`)."""
    energy_budget: bool = True
    """Whether the solver booked the energy budget (``output.energy_budget``, a user's
    run's default; it costs about a sixth of a step)."""
    repeats: list[float] = field(default_factory=list)
    """Particle-steps per second of every timed window, in order."""
    cpu_seconds: list[float] = field(default_factory=list)
    """CPU time of the process (all its threads) in every timed window, s, in order:
    the work done, whatever the wall time spent waiting."""
    steal_shares: list[float | None] = field(default_factory=list)
    """Share of the machine's CPU time its hypervisor took in every timed window (steal
    in ``/proc/stat``; None where that is not known)."""

    @property
    def spread(self) -> float:
        """Half the range of the repeats over their median."""
        return (
            0.5
            * (self.particle_steps_per_second_max - self.particle_steps_per_second_min)
            / (self.particle_steps_per_second)
        )

    @property
    def cpu_spread(self) -> float | None:
        """Half the range of the windows' CPU times over their median (None without
        them, and on a GPU, where the host's CPU time is not the work)."""
        if not self.threads or not self.cpu_seconds:
            return None
        return (
            0.5
            * (max(self.cpu_seconds) - min(self.cpu_seconds))
            / statistics.median(self.cpu_seconds)
        )

    @property
    def busy_shares(self) -> list[float]:
        """Per window, the process's CPU time over its wall time times its threads: the
        share of the time the threads computed rather than waited (empty on a GPU or
        without CPU times)."""
        if not self.threads or not self.cpu_seconds:
            return []
        walls = [self.particles * self.steps / rate for rate in self.repeats]
        return [
            cpu / (wall * self.threads) for cpu, wall in zip(self.cpu_seconds, walls, strict=True)
        ]


def window_steps(particles: int, particle_steps: int) -> int:
    """Steps of a window of about ``particle_steps`` particle-steps at ``particles``
    particles (within :data:`MIN_WINDOW_STEPS` and :data:`MAX_WINDOW_STEPS`)."""
    return min(MAX_WINDOW_STEPS, max(MIN_WINDOW_STEPS, math.ceil(particle_steps / particles)))


class _Bench:
    """One size and preset's solver, warmed up in a worker process, whose windows the
    calling process times one at a time (:func:`measure_side_by_side`)."""

    def __init__(
        self,
        nx: int,
        scheme: str,
        steps: int | None,
        warmup: int,
        window: float | None,
        runtime_config: RuntimeConfig,
        energy_budget: bool,
        particle_steps: int,
    ) -> None:
        import taichi as ti

        from . import runtime
        from .config import CaseConfig, OutputConfig, SimulationConfig, scheme_preset
        from .solver import Solver

        self.nx, self.scheme, self.runtime_config = nx, scheme, runtime_config
        config = SimulationConfig(
            case=CaseConfig(nx=nx, density_light=910.0, density_heavy=1000.0),
            scheme=scheme_preset(scheme, settle_steps=0),
            runtime=runtime_config,
            output=replace(OutputConfig(), energy_budget=energy_budget),
        )

        def build_and_step() -> tuple[Solver, float]:
            start = time.perf_counter()
            solver = Solver(config)
            solver.remove_gate()
            solver.step()
            ti.sync()
            return solver, time.perf_counter() - start

        _, self.cold = build_and_step()
        # a second run, as a new process would start it: the first solver's fields freed
        # (so the peak memory is one solver's), its kernels from the offline cache
        runtime.reset()
        self.solver, self.warm = build_and_step()
        self.threads = runtime.threads_in_use()
        self.pinned = list(runtime.pinned_cores())
        self.layout = runtime.neighbour_layout(runtime_config)
        for _ in range(warmup):
            self.solver.step()
        self.warmed_up = self.solver.save_state()
        self.particles = self.solver.n_fluid + self.solver.n_boundary
        if steps is not None:
            self.steps, self.sizing = steps, "steps"
        elif window is not None:
            probe, *_ = self._timed(20)
            self.steps = max(MIN_WINDOW_STEPS, math.ceil(window / (probe / 20)))
            self.sizing = "seconds"
        else:
            self.steps = window_steps(self.particles, particle_steps)
            self.sizing = "particle-steps"
        sort, self.rebuilds = self.solver.neighbourhood.sort, []

        def counted_sort(then: object) -> None:
            self.rebuilds.append(self.solver.step_count)
            sort(then)

        self.solver.neighbourhood.sort = counted_sort
        self.windows: list[tuple[float, float, float, float | None]] = []

    def _timed(self, count: int) -> tuple[float, float, float, float | None]:
        # wall s, simulated s, CPU s and the hypervisor's steal share of `count` steps
        import taichi as ti

        solver = self.solver
        solver.restore_state(self.warmed_up)
        ti.sync()
        ticks = machine_ticks()
        began, cpu, start = solver.time, time.process_time(), time.perf_counter()
        for _ in range(count):
            solver.step()
        ti.sync()
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
        return wall, solver.time - began, cpu, steal_share(ticks, machine_ticks())

    def time_window(self) -> float:
        """Time one more window of ``steps`` steps from the warmed-up state; its
        particle-steps per second."""
        self.windows.append(self._timed(self.steps))
        return self._rate(self.windows[-1][0])

    def _rate(self, elapsed: float) -> float:
        # particle-steps per second of a window that took `elapsed` wall seconds
        return self.particles * self.steps / elapsed

    def result(self) -> BenchResult:
        """The windows timed so far, as one :class:`BenchResult`."""
        windows, steps, particles = self.windows, self.steps, self.particles
        rates = [self._rate(elapsed) for elapsed, *_ in windows]
        elapsed = statistics.median(e for e, *_ in windows)
        simulated = sum(s for _, s, *_ in windows) / len(windows)
        per_simulated = elapsed / simulated
        paper = PAPER_SECONDS_PER_SIMULATED_SECOND * particles / PAPER_PARTICLES
        return BenchResult(
            nx=self.nx,
            scheme=self.scheme,
            particles=particles,
            fluid_particles=self.solver.n_fluid,
            steps=steps,
            window_sizing=self.sizing,
            rebuilds=len(self.rebuilds) // len(windows),
            particle_steps_per_second=statistics.median(rates),
            particle_steps_per_second_min=min(rates),
            particle_steps_per_second_max=max(rates),
            seconds_per_step=elapsed / steps,
            time_step=simulated / steps,
            wall_seconds_per_simulated_second=per_simulated,
            speedup_vs_paper=paper / per_simulated,
            compile_seconds_cold=self.cold,
            compile_seconds_warm=self.warm,
            peak_memory_bytes=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
            arch=self.runtime_config.arch,
            precision=self.runtime_config.precision,
            threads=self.threads,
            pinned_cores=self.pinned,
            neighbour_layout=self.layout,
            energy_budget=self.solver.budget,
            repeats=rates,
            cpu_seconds=[cpu for *_, cpu, _ in windows],
            steal_shares=[steal for *_, steal in windows],
        )


_WORKER: dict[str, _Bench] = {}
"""The worker process's bench (one per process)."""


def _prepare(*arguments) -> None:
    _WORKER["bench"] = _Bench(*arguments)


def _time_window() -> float:
    return _WORKER["bench"].time_window()


def _result() -> BenchResult:
    return _WORKER["bench"].result()


def cpu_ticks(proc_stat: str) -> tuple[int, int]:
    """``(steal, total)`` clock ticks of all CPUs from the text of ``/proc/stat`` (its
    ``cpu`` line: user, nice, system, idle, iowait, irq, softirq, steal, ...; guest time
    is already inside user and nice)."""
    for line in proc_stat.splitlines():
        fields = line.split()
        if fields and fields[0] == "cpu":
            ticks = [int(value) for value in fields[1:9]]
            return (ticks[7] if len(ticks) == 8 else 0), sum(ticks)
    raise ValueError("no 'cpu' line in /proc/stat")


def machine_ticks() -> tuple[int, int] | None:
    """:func:`cpu_ticks` of this machine now (None where there is no ``/proc/stat``)."""
    try:
        return cpu_ticks(Path("/proc/stat").read_text())
    except (OSError, ValueError):
        return None


def steal_share(before: tuple[int, int] | None, after: tuple[int, int] | None) -> float | None:
    """The share of the machine's CPU ticks between two :func:`machine_ticks` readings
    that the hypervisor took (None if unknown or no tick passed)."""
    if before is None or after is None or after[1] <= before[1]:
        return None
    return (after[0] - before[0]) / (after[1] - before[1])


def measure_side_by_side(
    nx: int,
    schemes: Sequence[str] = DEFAULT_SCHEMES,
    steps: int | None = None,
    warmup: int = DEFAULT_WARMUP,
    repeats: int = DEFAULT_REPEATS,
    window: float | None = None,
    runtime_config: RuntimeConfig | None = None,
    energy_budget: bool = True,
    particle_steps: int = DEFAULT_PARTICLE_STEPS,
    on_window: Callable[[str, int, float], None] | None = None,
) -> list[BenchResult]:
    """Benchmark one size in each of ``schemes``, each preset in a fresh spawned process:
    ``repeats`` windows of ``steps`` steps each; without ``steps``, of about ``window``
    wall seconds each (sized by a short timing) or, without either, of
    :func:`window_steps` for ``particle_steps``. On ``runtime_config`` (default: the
    CPU, f32, threads by size), booking the energy budget or not.

    The presets' windows alternate (window 1 of each, then window 2 of each, ...; only
    one process computes at a time), so a change of the machine's speed during the
    call reaches them alike, and window ``k`` of two presets compare
    (:func:`paired_ratios`). ``on_window(scheme, k, rate)`` is called after each
    window ``k`` (from 1) with its particle-steps per second."""
    arguments = (
        steps,
        warmup,
        window,
        runtime_config or RuntimeConfig(),
        energy_budget,
        particle_steps,
    )
    context = multiprocessing.get_context("spawn")
    with ExitStack() as stack:
        pools = [stack.enter_context(context.Pool(1)) for _ in schemes]
        for pool, scheme in zip(pools, schemes, strict=True):
            pool.apply(_prepare, (nx, scheme, *arguments))
        for k in range(1, repeats + 1):
            for pool, scheme in zip(pools, schemes, strict=True):
                rate = pool.apply(_time_window)
                if on_window is not None:
                    on_window(scheme, k, rate)
        results = [pool.apply(_result) for pool in pools]
    together = list(schemes) if len(schemes) > 1 else []
    return [replace(result, alternated=together) for result in results]


def paired_ratios(result: BenchResult, reference: BenchResult) -> list[float]:
    """``result``'s particle-steps per second over ``reference``'s, window by window
    (windows timed one after the other when both are of one
    :func:`measure_side_by_side` call)."""
    return [a / b for a, b in zip(result.repeats, reference.repeats, strict=True)]


def format_pairing(result: BenchResult, reference: BenchResult) -> str:
    """A table line: the median (min-max) of :func:`paired_ratios`."""
    ratios = paired_ratios(result, reference)
    return (
        f"{result.nx:>5} {result.scheme}/{reference.scheme} window by window: "
        f"x{statistics.median(ratios):.3f} ({min(ratios):.3f}-{max(ratios):.3f})"
    )


HEADER = (
    f"{'nx':>5} {'scheme':>9} {'particles':>9} {'steps':>5} {'rebuilds':>8} "
    f"{'Mparticle-steps/s (min-max)':>28} {'spread':>6} {'cpu+-':>6} {'busy':>4} "
    f"{'s/step':>8} {'wall s/sim s':>12} "
    f"{'x paper':>8} "
    f"{'compile s':>10} {'peak MB':>8} {'arch':>5} {'prec':>4} {'thr':>3} {'pin':>3} "
    f"{'lists':>7} {'budget':>6}"
)


def _percent(share: float | None, prefix: str = "") -> str:
    return "-" if share is None else f"{prefix}{100 * share:.0f}%"


def format_row(r: BenchResult, reference: BenchResult | None = None) -> str:
    """One table line; with ``reference``, the ratio of the medians to it (and the
    reference's steps per window and energy budget where they differ)."""
    rates = (
        f"{r.particle_steps_per_second / 1e6:.3f} "
        f"({r.particle_steps_per_second_min / 1e6:.2f}-{r.particle_steps_per_second_max / 1e6:.2f})"
    )
    line = (
        f"{r.nx:>5} {r.scheme:>9} {r.particles:>9} {r.steps:>5} {r.rebuilds:>8} {rates:>28} "
        f"{f'+-{100 * r.spread:.0f}%':>6} {_percent(r.cpu_spread, '+-'):>6} "
        f"{_percent(statistics.median(r.busy_shares) if r.busy_shares else None):>4} "
        f"{r.seconds_per_step:>8.4f} "
        f"{r.wall_seconds_per_simulated_second:>12.1f} "
        f"{r.speedup_vs_paper:>8.1f} {r.compile_seconds_warm:>10.1f} "
        f"{r.peak_memory_bytes / 2**20:>8.0f} {r.arch:>5} {r.precision:>4} {r.threads:>3} "
        f"{'yes' if r.pinned_cores else 'no':>3} "
        f"{r.neighbour_layout:>7} {_on_off(r.energy_budget):>6}"
    )
    if reference is not None:
        ratio = r.particle_steps_per_second / reference.particle_steps_per_second
        line += f"   x{ratio:.2f} vs reference"
        unlike = []
        if reference.steps != r.steps:
            unlike.append(f"{reference.steps} steps")
        if reference.energy_budget != r.energy_budget:
            unlike.append(f"budget {_on_off(reference.energy_budget)}")
        if unlike:
            line += f" ({', '.join(unlike)})"
    return line


def _on_off(flag: bool) -> str:
    return "on" if flag else "off"


def write_json(results: list[BenchResult], path: str | Path) -> None:
    """``{"results": [...]}`` with the keys of :class:`BenchResult`, every repeat kept."""
    Path(path).write_text(json.dumps({"results": [asdict(r) for r in results]}, indent=2))


def read_json(path: str | Path) -> list[BenchResult]:
    """Results written by :func:`write_json`, or by versions before 0.4.0 (one window,
    the paper's scheme); a result without ``energy_budget`` (before 0.8.3) reads as
    booked, the default since 0.5.0 (earlier versions had no budget)."""
    rows = []
    for row in json.loads(Path(path).read_text())["results"]:
        rate = row["particle_steps_per_second"]
        row.setdefault("scheme", "paper")
        row.setdefault("fluid_particles", row["particles"])
        row.setdefault("particle_steps_per_second_min", rate)
        row.setdefault("particle_steps_per_second_max", rate)
        row.setdefault("time_step", math.nan)
        row.setdefault("repeats", [rate])
        row.setdefault("rebuilds", -1)
        rows.append(BenchResult(**row))
    return rows


def plot_scaling(
    results: list[BenchResult], path: str | Path, reference: list[BenchResult] | None = None
) -> None:
    """Particle-steps per second against particle count, log-log, per preset, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
    for label, rows, style in (("", results, "o-"), (" (reference)", reference, "s--")):
        for scheme in sorted({r.scheme for r in rows or []}):
            chosen = [r for r in rows if r.scheme == scheme]
            ax.errorbar(
                [r.particles for r in chosen],
                [r.particle_steps_per_second for r in chosen],
                yerr=[
                    [r.particle_steps_per_second - r.particle_steps_per_second_min for r in chosen],
                    [r.particle_steps_per_second_max - r.particle_steps_per_second for r in chosen],
                ],
                fmt=style,
                capsize=2,
                label=f"{scheme}{label}",
            )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("particles (fluid + wall)")
    ax.set_ylabel("particle-steps per second (median, min-max)")
    first = results[0]
    ax.set_title(f"lock exchange s = 0.91, {first.arch} {first.precision}, {first.threads} threads")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.savefig(path, dpi=120)
    plt.close(fig)
