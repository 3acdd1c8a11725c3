"""Is a pair sum computed once per pair faster than from both ends? The fluid-fluid
momentum sum of the paper preset (energy budget off), timed both ways on one state.

    python benchmarks/symmetric_pair_sum.py --nx 500 --threads 1

"From both ends" is the solver's way: each particle sums over its whole list. "Once"
walks half lists (``j > i``) and adds each pair's share to both particles. To keep the
bits independent of the thread count, particles are cut into chunks of consecutive
indices at least as long as the widest index span of a half list, so that a chunk
writes only into itself and the next one; the even chunks run first (in parallel),
then the odd ones, each chunk serially. Both kernels use the same formulas, written
here (pressure, artificial viscosity, tensile term; no walls, no gravity). Prints the
pair counts, the largest difference between the two sums (relative to the largest
acceleration) and, per kernel, the minimum and median of 5 timings of 50 calls (ms).
Results: docs/performance.md, "Version 0.7.4".
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
import time

import numpy as np


def half_lists(count: np.ndarray, neighbours: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Each particle's listed neighbours ``j > i`` in list order, their counts, and the
    widest index span ``j - i``."""
    n = len(count)
    half = np.zeros((n, neighbours.shape[1]), np.int32)
    half_count = np.zeros(n, np.int32)
    span = 0
    for i in range(n):
        later = neighbours[i, : count[i]]
        later = later[later > i]
        half_count[i] = len(later)
        half[i, : len(later)] = later
        if len(later):
            span = max(span, int(later.max()) - i)
    return half, half_count, span


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nx", type=int, default=500)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()

    import taichi as ti

    from taichi_sph.config import (
        CaseConfig,
        OutputConfig,
        RuntimeConfig,
        SimulationConfig,
        scheme_preset,
    )
    from taichi_sph.smoothing_kernels import wendland_c2_pair
    from taichi_sph.solver import Solver

    solver = Solver(
        SimulationConfig(
            case=CaseConfig(nx=args.nx, density_light=910.0, density_heavy=1000.0),
            scheme=scheme_preset("paper", settle_steps=0),
            runtime=RuntimeConfig(threads=args.threads),
            output=dataclasses.replace(OutputConfig(), energy_budget=False),
        )
    )
    solver.remove_gate()
    for _ in range(60):
        solver.step()
    solver.rebuild_neighbours()
    n, fluid, lists = solver.n_fluid, solver.fluid, solver.neighbourhood.lists
    count = lists.count.to_numpy()[:n]
    half, half_counts, span = half_lists(count, lists.neighbours.to_numpy()[:n])
    chunk = span + 1
    n_chunks = 2 * math.ceil(n / chunk / 2)
    print(
        f"{n} fluid particles, {count.sum()} listed pairs, {half_counts.sum()} in half lists, "
        f"widest span {span}, {n_chunks} chunks"
    )
    half_neighbours = ti.field(ti.i32, half.shape)
    half_neighbours.from_numpy(half)
    half_count = ti.field(ti.i32, n)
    half_count.from_numpy(half_counts)
    both_ends = ti.Vector.field(2, fluid.position.dtype, n)
    once = ti.Vector.field(2, fluid.position.dtype, n)
    alpha = solver.parameters.alpha
    spacing = solver.parameters.particle_spacing

    @ti.func
    def particle(i):
        # what the pair terms read of particle i (read once per particle, as the solver)
        return ti.Vector(
            [
                fluid.pressure[i],
                fluid.specific_volume[i],
                fluid.sound_speed[i],
                fluid.density[i],
                fluid.tensile_stress[i],
                fluid.smoothing_length[i],
            ]
        )

    @ti.func
    def pair_term(q_i, q_j, v_ij, r_ij, r, w, inv_h):
        # Monaghan pressure + artificial viscosity + tensile term, as the paper preset
        term = q_i[0] * q_i[1] * q_i[1] + q_j[0] * q_j[1] * q_j[1]
        vr = v_ij.dot(r_ij)
        if vr < 0.0:
            term += -alpha * 0.5 * (q_i[2] + q_j[2]) * vr / (0.5 * (q_i[3] + q_j[3]) * r)
        tensile = q_i[4] + q_j[4]
        if tensile > 0.0:
            w_dp, _ = wendland_c2_pair(spacing, inv_h)
            term += tensile * ti.pow(w / w_dp, 4)
        return term

    @ti.func
    def support(h_i, h_j, r_ij):
        # (inside, r, W, F, 1/h) of the pair
        inv_h = 1.0 / (0.5 * (h_i + h_j))
        r = r_ij.norm()
        w, f = wendland_c2_pair(r, inv_h)
        return r * inv_h < 2.0, r, w, f, inv_h

    @ti.kernel
    def sum_from_both_ends():
        ti.loop_config(block_dim=256)
        for i in range(n):
            x_i, v_i, q_i = fluid.position[i], fluid.velocity[i], particle(i)
            acc = ti.Vector([0.0, 0.0])
            for k in range(lists.count[i]):
                j = lists.neighbours[i, k]
                r_ij = x_i - fluid.position[j]
                q_j = particle(j)
                inside, r, w, f, inv_h = support(q_i[5], q_j[5], r_ij)
                if inside:
                    term = pair_term(q_i, q_j, v_i - fluid.velocity[j], r_ij, r, w, inv_h)
                    acc -= (fluid.mass[j] * term * f) * r_ij
            both_ends[i] = acc

    @ti.func
    def sum_chunk_once(c):
        for i in range(c * chunk, ti.min((c + 1) * chunk, n)):
            x_i, v_i, m_i, q_i = fluid.position[i], fluid.velocity[i], fluid.mass[i], particle(i)
            acc = once[i]
            for k in range(half_count[i]):
                j = half_neighbours[i, k]
                r_ij = x_i - fluid.position[j]
                q_j = particle(j)
                inside, r, w, f, inv_h = support(q_i[5], q_j[5], r_ij)
                if inside:
                    tf = pair_term(q_i, q_j, v_i - fluid.velocity[j], r_ij, r, w, inv_h) * f
                    acc -= (fluid.mass[j] * tf) * r_ij
                    # read and written: "+=" on a field is an atomic add (1.28 times slower)
                    once[j] = once[j] + (m_i * tf) * r_ij
            once[i] = acc

    @ti.kernel
    def sum_once():
        for i in range(n):
            once[i] = ti.Vector([0.0, 0.0])
        ti.loop_config(block_dim=1)
        for c in range(n_chunks // 2):
            sum_chunk_once(2 * c)
        ti.loop_config(block_dim=1)
        for c in range(n_chunks // 2):
            sum_chunk_once(2 * c + 1)

    sum_from_both_ends()
    sum_once()
    a, b = both_ends.to_numpy(), once.to_numpy()
    print(f"largest difference: {np.abs(a - b).max() / np.abs(a).max():.2g} of the largest |a|")
    for name, kernel in (("from both ends", sum_from_both_ends), ("once", sum_once)) * 2:
        timings = []
        for _ in range(5):
            ti.sync()
            start = time.perf_counter()
            for _ in range(50):
                kernel()
            ti.sync()
            timings.append((time.perf_counter() - start) / 50 * 1e3)
        print(
            f"{name:>15}, {args.threads} thread(s): min {min(timings):.3f} ms, "
            f"median {statistics.median(timings):.3f} ms"
        )


if __name__ == "__main__":
    main()
