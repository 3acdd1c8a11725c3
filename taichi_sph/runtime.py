"""The one place where Taichi is initialised (never at import)."""

from __future__ import annotations

import atexit
import contextlib
import dataclasses
import io
import os
from pathlib import Path

import taichi as ti

from . import kernel_cache, kernel_translation, thread_pinning
from .config import RuntimeConfig
from .errors import ArchUnavailable

_ARCHES = {"cpu": ti.cpu, "cuda": ti.cuda, "vulkan": ti.vulkan}
_active: RuntimeConfig | None = None
_active_pool_gb = 0.0
"""The CUDA memory pool of the running Taichi, GB (0 elsewhere)."""
_cache_folder: Path | None = None
"""The running Taichi's kernel cache folder (:func:`kernel_cache.cache_folder`)."""
_pinned: tuple[int, ...] = ()
"""The core each of the running Taichi's CPU workers is held to (empty: not pinned)."""

PIN_THREADS_ENV = "TAICHI_SPH_PIN_THREADS"
"""Environment variable that, set to ``0`` (or ``false``, ``no``, ``off``), leaves every
run's worker threads unpinned whatever its ``RuntimeConfig.pin_threads``: for a machine
whose cores several multi-thread runs share at once (the test suite's two pytest-xdist
processes), where pinned pools wait on each other (two 300 x 30 runs side by side on 2
cores: a median of 7.4 ms a step pinned, 6.1 unpinned; docs/performance.md, "Version
0.8.9")."""

PARTICLES_PER_THREAD = 2000
"""Fluid particles per CPU thread when a run asks for none (``RuntimeConfig.threads``
``None``): each parallel loop costs a fixed 40-90 us to hand out and wait for, so a
small run is faster on fewer threads. On the project's 2-core VM one thread took 0.5-0.7
of two threads' time per step at 100 x 10 (1,000 particles), 0.74-1.06 at 150 x 15
(2,250), and 1.06-1.49 from 200 x 20 (4,000) on (docs/performance.md, "Version
0.7.4")."""


KERNEL_CACHE_BYTES = 2**30
"""Most disk space Taichi's offline cache of compiled kernels may take before it
deletes its least recently used quarter, bytes (Taichi's own default: 100 MiB; the
environment variable ``TI_OFFLINE_CACHE_MAX_SIZE_OF_FILES`` overrides this; Taichi
takes at most 2**31 - 1). Every particle count, precision, preset and thread count
compiles kernels of its own: the test suite's came to 150 MB (3,221 files) from an
empty cache. Past the cap, every Taichi process that ends deletes a quarter of the
cache, and the next run of an evicted configuration compiles again (the tests' 40 x 4
run: 6.8 s instead of 3.2 s)."""


def cores() -> int:
    """CPU cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def default_threads(fluid_particles: int, available: int) -> int:
    """CPU threads for a run of ``fluid_particles`` when none is asked: one per
    :data:`PARTICLES_PER_THREAD`, at least 1 and at most ``available``."""
    return max(1, min(available, fluid_particles // PARTICLES_PER_THREAD))


def _banner_asked() -> bool:
    """Taichi's own start-up lines are shown when ``ENABLE_TAICHI_HEADER_PRINT`` is true
    (the package sets it false unless it was set before)."""
    return os.environ.get("ENABLE_TAICHI_HEADER_PRINT", "").lower() not in ("false", "0", "f")


def real_type(precision: str) -> type:
    """Taichi real type for ``"f32"`` or ``"f64"``."""
    return ti.f64 if precision == "f64" else ti.f32


def on_cpu() -> bool:
    """Whether Taichi runs on the CPU (read as a kernel compiles, like
    :func:`serial_loops`)."""
    return ti.lang.impl.current_cfg().arch in (ti.x64, ti.arm64)


def serial_loops() -> bool:
    """Whether the package's loops over particles and cells run serially: when Taichi
    runs on the CPU with one thread. A parallel loop there still hands its work to the
    one worker thread and waits for it, about 0.1 ms per loop on the project's VM (most
    of a step at 20 x 2 particles); serial loops give the same bits. Read as a kernel
    compiles:
    ``ti.loop_config(serialize=ti.static(serial_loops()))`` before the loop."""
    return on_cpu() and ti.lang.impl.current_cfg().cpu_max_num_threads == 1


def neighbour_layout(runtime: RuntimeConfig) -> str:
    """The neighbour lists' layout for ``runtime`` (``RuntimeConfig.neighbour_layout``):
    ``"auto"`` is ``"rows"`` on the CPU and ``"columns"`` on a GPU."""
    if runtime.neighbour_layout != "auto":
        return runtime.neighbour_layout
    return "rows" if runtime.arch == "cpu" else "columns"


GPU_BYTES_PER_PARTICLE = 2560
"""Device memory reserved per fluid particle on CUDA. Taichi reserves its whole pool
there when it starts (``device_memory_GB``, 1 GB unless told) and every field comes
out of it, so a run must ask for enough up front: the fields of a lock exchange take
770 bytes per fluid particle in f32 and 990 in f64 (all fields summed on the CPU at
500 x 50 and 1000 x 100, both presets, 0.8.5), about 0.77 and 0.99 GB at 10^6
particles; the walls' lists (0.8.6) add 50 bytes at 10^6 particles and up to 320 at
100 x 10 (1,386 in all there, improved, f64), where most particles are near a wall.
This is 1.8 times the most."""
GPU_BASE_GB = 0.5
"""Device memory reserved on CUDA besides the particles' share (Taichi's own), GB."""


def device_memory_gb(fluid_particles: int | None) -> float:
    """The CUDA memory pool for a run of ``fluid_particles`` (:data:`GPU_BYTES_PER_PARTICLE`
    each, plus :data:`GPU_BASE_GB`; at least Taichi's 1 GB), GB."""
    particles = fluid_particles or 0
    return max(1.0, GPU_BASE_GB + particles * GPU_BYTES_PER_PARTICLE / 2**30)


def init(runtime: RuntimeConfig, fluid_particles: int | None = None) -> None:
    """Start (or restart, if the settings changed) the Taichi runtime.

    With ``threads`` unset, a CPU run of ``fluid_particles`` gets
    :func:`default_threads` of them, and a call that gives no count every core. On
    CUDA the memory pool is sized for one solver of ``fluid_particles``
    (:func:`device_memory_gb`); a later call for more particles than the pool was sized
    for restarts the runtime.
    Restarting frees every field allocated before, so callers build their
    solver after this call.
    """
    global _active, _active_pool_gb, _pinned
    if runtime.threads is None and runtime.arch == "cpu" and fluid_particles is not None:
        runtime = dataclasses.replace(runtime, threads=default_threads(fluid_particles, cores()))
    pool = device_memory_gb(fluid_particles) if runtime.arch == "cuda" else 0.0
    if _active == runtime and _active_pool_gb >= pool:
        return
    options: dict = {
        "arch": _ARCHES[runtime.arch],
        "default_fp": real_type(runtime.precision),
        "default_ip": ti.i32,
        "offline_cache": runtime.offline_cache,
        "offline_cache_max_size_of_files": int(
            os.environ.get("TI_OFFLINE_CACHE_MAX_SIZE_OF_FILES") or KERNEL_CACHE_BYTES
        ),
        "log_level": ti.WARN,
        "random_seed": 0,
    }
    if runtime.threads is not None:
        options["cpu_max_num_threads"] = runtime.threads
    if pool:
        options["device_memory_GB"] = pool
    folder = kernel_cache.cache_folder(options)
    if _active is not None:
        _release_stale_cache_lock()
        ti.reset()
    # Taichi reads the cache's index as it starts and writes it as it stops (the end of
    # the process included): a lock left by a killed process must be gone by then
    kernel_cache.release_stale_lock(folder)
    _watch_cache_lock(folder)
    kernel_translation.remember()
    quiet = (
        contextlib.nullcontext() if _banner_asked() else contextlib.redirect_stdout(io.StringIO())
    )
    started_before = thread_pinning.thread_ids()
    with quiet:
        ti.init(**options)  # prints "[Taichi] Starting on arch=..."
    _pinned = ()
    if runtime.arch != "cpu" and ti.lang.impl.current_cfg().arch == ti.cpu:
        _active, _active_pool_gb = None, 0.0
        raise ArchUnavailable(f"arch {runtime.arch!r} is not available on this machine")
    if runtime.arch == "cpu" and runtime.pin_threads and _pinning_allowed():
        workers = ti.lang.impl.current_cfg().cpu_max_num_threads
        _pinned = thread_pinning.pin_pool(started_before, workers)
    _active, _active_pool_gb = runtime, pool


def _pinning_allowed() -> bool:
    """Whether :data:`PIN_THREADS_ENV` lets runs pin their worker threads."""
    return os.environ.get(PIN_THREADS_ENV, "").strip().lower() not in ("0", "false", "no", "off")


def _watch_cache_lock(folder: Path) -> None:
    """Release a stale lock in ``folder`` before Taichi stops, at the end of the process
    too (an exit handler, registered once, that runs before Taichi's own shut-down)."""
    global _cache_folder
    if _cache_folder is None:
        atexit.register(_release_stale_cache_lock)
    _cache_folder = folder


def _release_stale_cache_lock() -> None:
    if _cache_folder is not None:
        kernel_cache.release_stale_lock(_cache_folder)


def reset() -> None:
    """Stop the Taichi runtime, freeing every field (Taichi frees a field only so); the
    next :func:`init` starts it afresh, its kernels from the offline cache."""
    global _active, _active_pool_gb, _pinned
    if _active is not None:
        _release_stale_cache_lock()
        ti.reset()
        _active, _active_pool_gb, _pinned = None, 0.0, ()


def threads_in_use() -> int:
    """CPU threads the running Taichi's parallel loops may use (the count :func:`init`
    chose or was given; Taichi's own default, every core, where it was given none), or 0
    on a GPU or before :func:`init`."""
    if _active is None or _active.arch != "cpu":
        return 0
    return int(ti.lang.impl.current_cfg().cpu_max_num_threads)


def pinned_cores() -> tuple[int, ...]:
    """The core each CPU worker thread of the running Taichi is held to, in the pool's
    order (empty: not pinned, one thread, a GPU, or before :func:`init`;
    ``RuntimeConfig.pin_threads``)."""
    return _pinned


def active() -> RuntimeConfig | None:
    """The runtime configuration in force, if Taichi is initialised (``threads`` as
    chosen by :func:`init`)."""
    return _active
