"""Taichi starts only when asked, in one place, on the requested arch or not at all."""

import dataclasses
import subprocess
import sys

import pytest

from taichi_sph import runtime
from taichi_sph.config import ConfigError, RuntimeConfig


def test_importing_the_package_does_not_start_taichi():
    code = (
        "import taichi as ti\n"
        "import taichi_sph, taichi_sph.solver, taichi_sph.cli, taichi_sph.simulation\n"
        "assert ti.lang.impl.get_runtime().prog is None\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, timeout=120)


def test_unavailable_arch_is_refused_not_silently_replaced():
    # Taichi falls back to the CPU when CUDA is missing; the runtime must refuse
    # instead, so a result file never claims an arch it did not run on.
    try:
        runtime.init(RuntimeConfig(arch="cuda"))
    except RuntimeError as error:
        assert "not available" in str(error)
        assert runtime.active() is None
    else:
        assert runtime.active().arch == "cuda"
    runtime.init(RuntimeConfig())
    assert runtime.active() == RuntimeConfig()


def test_unknown_runtime_values_are_config_errors():
    with pytest.raises(ConfigError, match="arch"):
        RuntimeConfig(arch="tpu")
    with pytest.raises(ConfigError, match="precision"):
        RuntimeConfig(precision="f16")
    with pytest.raises(ConfigError, match="threads"):
        RuntimeConfig(threads=0)


def test_a_reset_frees_the_fields_and_the_next_solver_starts_taichi_again():
    # the bench frees its first solver so (its peak memory is then one solver's)
    import taichi as ti

    from taichi_sph.solver import Solver

    from .helpers import small_config

    config = small_config()
    first = Solver(config)
    first.step()
    runtime.reset()
    assert runtime.active() is None
    assert ti.lang.impl.get_runtime().prog is None
    second = Solver(config)
    second.step()
    assert runtime.active() == dataclasses.replace(config.runtime, threads=1)  # small: 1 thread
    assert second.step_count == 1


def test_a_run_that_asks_no_threads_gets_one_per_2000_fluid_particles_at_most_every_core():
    assert runtime.default_threads(0, 2) == 1
    assert runtime.default_threads(3999, 2) == 1
    assert runtime.default_threads(4000, 2) == 2
    assert runtime.default_threads(10**6, 2) == 2
    assert runtime.default_threads(10_000, 16) == 5
    assert runtime.default_threads(10**6, 1) == 1


def test_a_small_solver_runs_serially_unless_threads_are_asked():
    # one thread, so serial loops (runtime.serial_loops); an asked thread count is kept
    from taichi_sph.solver import Solver

    from .helpers import small_config

    config = small_config()
    assert config.runtime.threads is None and config.case.nx * config.case.nz < 2000
    Solver(config)
    assert runtime.active().threads == 1 and runtime.serial_loops()
    assert runtime.threads_in_use() == 1
    Solver(config.replace(runtime={"threads": 2}))
    assert runtime.active().threads == 2 and not runtime.serial_loops()
    assert runtime.threads_in_use() == 2


def field_bytes(root: object) -> int:
    """Bytes of every Taichi field reachable from ``root``'s attributes."""
    import math

    import taichi as ti
    from taichi.lang.field import Field

    sizes = {ti.f32: 4, ti.f64: 8, ti.i32: 4, ti.i64: 8}
    seen, stack, total = set(), [root], 0
    while stack:
        item = stack.pop()
        if id(item) in seen:
            continue
        seen.add(id(item))
        if isinstance(item, Field):
            entries = getattr(item, "n", 1) * getattr(item, "m", 1)
            total += math.prod(item.shape) * entries * sizes[item.dtype]
        elif isinstance(item, list | tuple):
            stack.extend(item)
        elif hasattr(item, "__dict__") and type(item).__module__.startswith("taichi_sph"):
            stack.extend(vars(item).values())
    return total


def test_the_cuda_memory_pool_holds_a_solvers_fields_with_room_to_spare():
    # On CUDA Taichi reserves its whole memory pool at start and every field comes out
    # of it (1 GB unless told): the pool asked for must hold the fields, which are here
    # summed on the CPU for the improved preset in f64 at 100 x 10 (the most bytes per
    # fluid particle: its walls and grid are a larger share at small sizes), with at
    # least half as much again for Taichi's own and for fields added later.
    from taichi_sph.solver import Solver

    from .helpers import small_config

    config = small_config(case={"nx": 100}).replace(
        scheme={"name": "improved"}, runtime={"precision": "f64"}
    )
    solver = Solver(config)
    measured = field_bytes(solver)
    assert measured > 500 * solver.n_fluid  # the walk found the particles' fields
    assert 1.5 * measured <= runtime.GPU_BYTES_PER_PARTICLE * solver.n_fluid
    assert runtime.device_memory_gb(None) == runtime.device_memory_gb(1000) == 1.0
    per_particle_gb = measured / solver.n_fluid / 2**30
    assert 1.5 * per_particle_gb * 10**6 < runtime.device_memory_gb(10**6) < 3.0  # 2.9 GB


def test_a_cuda_start_asks_taichi_for_a_pool_sized_for_the_run(monkeypatch):
    # The pool is Taichi's to reserve at start: the options handed to ti.init carry it
    # (recorded here, where no CUDA start can happen).
    asked = []

    def record(**options):
        asked.append(options)
        raise RuntimeError("recorded, not started")

    runtime.reset()
    monkeypatch.setattr(runtime.ti, "init", record)
    with pytest.raises(RuntimeError, match="recorded"):
        runtime.init(RuntimeConfig(arch="cuda"), 10**6)
    monkeypatch.undo()
    runtime.reset()
    assert asked[0]["device_memory_GB"] == runtime.device_memory_gb(10**6)
    assert asked[0]["arch"] == runtime.ti.cuda


def test_the_kernel_cache_holds_the_test_suites_kernels_unless_told_otherwise(monkeypatch):
    # Taichi's default cap (100 MiB) held less than the suite's 150 MB of kernels, and
    # past it every process that ended deleted a quarter of the cache
    import taichi as ti

    monkeypatch.delenv("TI_OFFLINE_CACHE_MAX_SIZE_OF_FILES", raising=False)
    runtime.reset()
    runtime.init(RuntimeConfig(threads=1))
    cap = ti.lang.impl.current_cfg().offline_cache_max_size_of_files
    assert cap == runtime.KERNEL_CACHE_BYTES >= 2 * 150e6
    monkeypatch.setenv("TI_OFFLINE_CACHE_MAX_SIZE_OF_FILES", str(2**28))
    runtime.reset()
    runtime.init(RuntimeConfig(threads=1))
    assert ti.lang.impl.current_cfg().offline_cache_max_size_of_files == 2**28
    runtime.reset()
