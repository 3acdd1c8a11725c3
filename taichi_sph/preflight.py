"""Checks made before a run or a study starts, so that what would fail at its end (or
take the machine down) fails first, in one line: memory, threads, output paths."""

from __future__ import annotations

import contextlib
import math
import os
import tempfile
from pathlib import Path

from .config import SimulationConfig
from .errors import ConfigError
from .neighbour_grid import LIST_ROOM, LIST_SKIN
from .parameters import SMOOTHING_LENGTH_HEADROOM
from .runtime import cores

REAL_FIELDS_PER_PARTICLE = 39
"""Real numbers the solver keeps per fluid particle: ``FluidParticles``' fields and
their reorder scratch copies, and the neighbour list's stored position."""
INT_FIELDS_PER_PARTICLE = 7
"""Integers per fluid particle besides the neighbour list: phase and id (and their
scratch copies), the cell and order of the sort, the list's length."""
COPIES = 2.0
"""Peak over the fields' own size: the numpy copies of a snapshot or a checkpoint
(measured: 1.35 GB peak for 1.02e6 particles in f32, against 1.34 GB from this model)."""
BASE_BYTES = 300e6
"""Python, Taichi and the compiled kernels, before any particle (measured 157 MB at
1.7e3 particles; rounded up)."""
TEMPORARY_NAME_EXTRA = 14
"""Characters a temporary file name adds to the name of the file it becomes
(``.NAME.xxxxxxxx.tmp``)."""


def memory_estimate(config: SimulationConfig) -> float:
    """Peak memory of a run of ``config``, bytes (an upper estimate of the measured)."""
    case, scheme = config.case, config.scheme
    particles = case.nx * case.nz
    real = 8 if config.runtime.precision == "f64" else 4
    widest = 2.0 * (SMOOTHING_LENGTH_HEADROOM * scheme.smoothing_length_factor + LIST_SKIN)
    list_room = math.ceil(LIST_ROOM * math.pi * widest**2)
    per_particle = REAL_FIELDS_PER_PARTICLE * real + 4 * (INT_FIELDS_PER_PARTICLE + list_room)
    return BASE_BYTES + COPIES * per_particle * particles


def available_memory() -> float:
    """Memory this machine can give a new process without swapping, bytes."""
    try:
        with open("/proc/meminfo") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))


def runs_at_a_time(configs: list[SimulationConfig], cores: int, available: float) -> int:
    """Local runs to give a study's ``configs`` at once when none is asked: one per core
    (on this project's 2-core VM two one-thread runs finish the ``quick`` study 1.7 times
    sooner than one two-thread run at a time: a run's loops scale less than linearly),
    no more than there are runs, and no more than ``available`` memory (bytes) holds
    copies of the largest; at least 1."""
    largest = max((memory_estimate(config) for config in configs), default=0.0)
    fit = int(available // largest) if largest > 0.0 else len(configs)
    return max(1, min(cores, len(configs), fit))


def check_memory(config: SimulationConfig) -> None:
    """Refuse (ConfigError) a run that cannot fit in the memory available."""
    case = config.case
    needed, available = memory_estimate(config), available_memory()
    if needed > available:
        raise ConfigError(
            f"{case.nx} x {case.nz} = {case.nx * case.nz:.3g} particles need about "
            f"{needed / 1e9:.3g} GB; this machine has {available / 1e9:.3g} GB available"
        )


def check_resources(config: SimulationConfig, threads_flag: str = "threads") -> None:
    """:func:`check_memory`, and refuse more threads than there are cores
    (``threads_flag`` names the setting)."""
    check_memory(config)
    threads = config.runtime.threads
    if threads is not None and threads > cores():
        raise ConfigError(
            f"{threads_flag} must be at most {cores()} (the cores of this machine), got {threads}"
        )


def check_output_file(path: Path, flag: str = "--out") -> None:
    """Refuse (ConfigError) a result path that is not a file name, that names something
    other than a regular file, or whose name (with the temporary names made beside it)
    is longer than its file system allows."""
    if not path.name or path.name in (".", ".."):
        raise ConfigError(f"{flag} must name a file, got {str(path)!r}")
    if path.is_dir():
        raise ConfigError(f"{flag} {path} is a directory; give a file name")
    if path.exists() and not path.is_file():
        raise ConfigError(f"{flag} {path} exists and is not a regular file (a device or FIFO?)")
    check_name_length(path, TEMPORARY_NAME_EXTRA, flag)


def check_name_length(path: Path, extra: int, flag: str) -> None:
    """Refuse a name that, ``extra`` characters longer, its file system cannot hold."""
    folder = path.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    try:
        longest = os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        longest = 255
    size = len(os.fsencode(path.name))
    if size + extra > longest:
        raise ConfigError(
            f"{flag} {path.name[:40]}...: a name of {size} bytes is too long (the file "
            f"system allows {longest}, and {extra} go to the temporary name beside it)"
        )


def check_writable_folder(folder: Path, flag: str) -> None:
    """Refuse (ConfigError) a folder that cannot be made or written in; a folder made
    for the test is removed again."""
    made = []
    probe = folder
    while not probe.exists():
        made.append(probe)
        probe = probe.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".write-test-"):
            pass
    except OSError as error:
        raise ConfigError(f"{flag}: cannot write to {folder}: {error.strerror or error}") from error
    finally:
        for path in made:
            with contextlib.suppress(OSError):
                path.rmdir()


def remove_stale_temporaries(path: Path) -> list[Path]:
    """Delete the temporary files that an interrupted write of ``path`` left beside it
    (``.NAME.*.tmp``); call only while holding the lock of ``path``'s writer."""
    removed = []
    if path.parent.is_dir():
        for leftover in path.parent.glob(f".{path.name}.*.tmp"):
            if leftover.is_file():
                leftover.unlink(missing_ok=True)
                removed.append(leftover)
    return removed
