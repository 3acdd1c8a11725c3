"""Where a run's start-up goes: per kernel, the time Taichi takes to turn it into IR
(``Kernel.materialize``) and its first launch (loading the cached module and generating
machine code), around one run of the tests' 40 x 4 case in this process.

    python -m benchmarks.startup_cost      # from the repository root

Run it twice: the first run may compile kernels the offline cache lacks.
"""

import collections
import time

from taichi.lang import kernel_impl

from taichi_sph import runtime
from taichi_sph.simulation import run
from tests.helpers import TINY


def main() -> None:
    seconds: dict[str, list[float]] = collections.defaultdict(lambda: [0, 0.0, 0.0])
    launched: set = set()
    materialize, launch = kernel_impl.Kernel.materialize, kernel_impl.Kernel.launch_kernel

    def timed_materialize(kernel, key=None, args=None, arg_features=None):
        start = time.perf_counter()
        result = materialize(kernel, key, args, arg_features)
        seconds[kernel.func.__qualname__][1] += time.perf_counter() - start
        return result

    def timed_launch(kernel, compiled, *args):
        start = time.perf_counter()
        result = launch(kernel, compiled, *args)
        if (kernel.func.__qualname__, id(compiled)) not in launched:
            launched.add((kernel.func.__qualname__, id(compiled)))
            seconds[kernel.func.__qualname__][0] += 1
            seconds[kernel.func.__qualname__][2] += time.perf_counter() - start
        return result

    kernel_impl.Kernel.materialize = timed_materialize
    kernel_impl.Kernel.launch_kernel = timed_launch
    runtime.init(TINY.runtime, TINY.case.nx * TINY.case.nz)
    start = time.perf_counter()
    run(TINY)
    total = time.perf_counter() - start
    print("   IR s  first launch s  instances  kernel")
    for name, (count, ir, first) in sorted(seconds.items(), key=lambda kv: -sum(kv[1][1:])):
        print(f"{ir:7.3f} {first:15.3f} {count:10d}  {name}")
    ir = sum(v[1] for v in seconds.values())
    first = sum(v[2] for v in seconds.values())
    print(f"run {total:.2f} s: IR {ir:.2f} s, first launches {first:.2f} s")


if __name__ == "__main__":
    main()
