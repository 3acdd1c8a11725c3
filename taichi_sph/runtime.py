"""The one place where Taichi is initialised (never at import)."""

from __future__ import annotations

import contextlib
import io
import os

import taichi as ti

from .config import RuntimeConfig
from .errors import ArchUnavailable

_ARCHES = {"cpu": ti.cpu, "cuda": ti.cuda, "vulkan": ti.vulkan}
_active: RuntimeConfig | None = None


def _banner_asked() -> bool:
    """Taichi's own start-up lines are shown when ``ENABLE_TAICHI_HEADER_PRINT`` is true
    (the package sets it false unless it was set before)."""
    return os.environ.get("ENABLE_TAICHI_HEADER_PRINT", "").lower() not in ("false", "0", "f")


def real_type(precision: str) -> type:
    """Taichi real type for ``"f32"`` or ``"f64"``."""
    return ti.f64 if precision == "f64" else ti.f32


def serial_loops() -> bool:
    """Whether the package's loops over particles and cells run serially: when Taichi
    runs on the CPU with one thread. A parallel loop there still hands its work to the
    one worker thread and waits for it, about 0.1 ms per loop on the project's VM (most
    of a step at 20 x 2 particles); serial loops give the same bits. Read as a kernel
    compiles:
    ``ti.loop_config(serialize=ti.static(serial_loops()))`` before the loop."""
    cfg = ti.lang.impl.current_cfg()
    return cfg.arch in (ti.x64, ti.arm64) and cfg.cpu_max_num_threads == 1


def init(runtime: RuntimeConfig) -> None:
    """Start (or restart, if the settings changed) the Taichi runtime.

    Restarting frees every field allocated before, so callers build their
    solver after this call.
    """
    global _active
    if _active == runtime:
        return
    options: dict = {
        "arch": _ARCHES[runtime.arch],
        "default_fp": real_type(runtime.precision),
        "default_ip": ti.i32,
        "offline_cache": runtime.offline_cache,
        "log_level": ti.WARN,
        "random_seed": 0,
    }
    if runtime.threads is not None:
        options["cpu_max_num_threads"] = runtime.threads
    if _active is not None:
        ti.reset()
    quiet = (
        contextlib.nullcontext() if _banner_asked() else contextlib.redirect_stdout(io.StringIO())
    )
    with quiet:
        ti.init(**options)  # prints "[Taichi] Starting on arch=..."
    if runtime.arch != "cpu" and ti.lang.impl.current_cfg().arch == ti.cpu:
        _active = None
        raise ArchUnavailable(f"arch {runtime.arch!r} is not available on this machine")
    _active = runtime


def reset() -> None:
    """Stop the Taichi runtime, freeing every field (Taichi frees a field only so); the
    next :func:`init` starts it afresh, its kernels from the offline cache."""
    global _active
    if _active is not None:
        ti.reset()
        _active = None


def active() -> RuntimeConfig | None:
    """The runtime configuration in force, if Taichi is initialised."""
    return _active
