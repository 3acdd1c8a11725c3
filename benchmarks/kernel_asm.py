"""What the compiler makes of the pair passes on this CPU: Taichi's optimized LLVM IR of
the force and continuity kernels, compiled to assembly with ``llc``, and a summary of
their neighbour loops (docs/performance.md, version 0.8.2):

    python benchmarks/kernel_asm.py --scheme improved --out /tmp/asm

A 40 x 4 solver on one thread (so the kernels are serial functions; with more threads
the same loop body is a task function) computes each pass once with Taichi's
``print_kernel_llvm_ir_optimized``; each kernel's ``.ll`` file is compiled with
``llc -O3 -mcpu=<--cpu>``, which should match the host Taichi compiled for. Printed per
kernel (the whole kernel: the walls' row loops too): its vector loop bodies, the trip
counts from which they are entered (the guards ``cmp $N``: lanes times unrolling), and
its divisions and square roots in vector and in scalar form; the assembly is kept for
reading.
"""

import argparse
import dataclasses
import os
import re
import shutil
import subprocess
from pathlib import Path

import taichi as ti

KERNELS = ("_forces", "_density_rate_and_xsph")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scheme", default="improved", help="preset (default improved)")
    parser.add_argument("--out", type=Path, default=Path("/tmp/taichi-sph-asm"))
    parser.add_argument("--cpu", default="native", help="llc's -mcpu (default native)")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for old in args.out.glob("taichi_kernel_*.ll"):
        old.unlink()

    start = ti.init

    def init_printing_ir(*a, **options):
        # every kernel compiled, not loaded from the cache, and its IR written out
        return start(
            *a, **{**options, "offline_cache": False, "print_kernel_llvm_ir_optimized": True}
        )

    ti.init = init_printing_ir
    from taichi_sph.config import (
        CaseConfig,
        OutputConfig,
        RuntimeConfig,
        SimulationConfig,
        scheme_preset,
    )
    from taichi_sph.solver import Solver

    os.chdir(args.out)  # Taichi writes the .ll files into the working folder
    config = SimulationConfig(
        case=CaseConfig(nx=40, density_light=910.0, density_heavy=1000.0),
        scheme=scheme_preset(args.scheme, settle_steps=0),
        runtime=RuntimeConfig(arch="cpu", threads=1),
        output=dataclasses.replace(OutputConfig(), energy_budget=False),
    )
    solver = Solver(config)
    solver.remove_gate()
    solver.update_equation_of_state()
    solver.compute_forces()
    solver.compute_density_rate()
    ti.sync()
    llc = shutil.which("llc")
    for kernel in KERNELS:
        ir = next(
            f for f in sorted(args.out.glob("taichi_kernel_*.ll")) if f"@{kernel}_" in f.read_text()
        )
        target = args.out / f"{args.scheme}{kernel}.ll"
        ir.replace(target)
        if llc is None:
            print(f"{kernel}: IR in {target} (no llc on this machine to compile it)")
            continue
        asm = target.with_suffix(".s")
        subprocess.run([llc, "-O3", f"-mcpu={args.cpu}", str(target), "-o", str(asm)], check=True)
        text = asm.read_text()
        guards = re.findall(r"cmp[lq]\s+\$(\d+), %\w+\n\s+jae\s+\.LBB\d+_\d+\n(?:#.*\n)+", text)
        bodies = len(re.findall(r"# %vector\.body", text))
        print(
            f"{kernel} ({args.scheme}): {bodies} vector loop bodies,"
            f" entered at {', '.join(guards) or '?'} pairs;"
            f" vdivps {text.count('vdivps')}, vsqrtps {text.count('vsqrtps')},"
            f" vdivss {text.count('vdivss')}, vsqrtss {text.count('vsqrtss')}; {asm}"
        )


if __name__ == "__main__":
    main()
