"""The golden variants' final states, to say by how much a change that re-records the
golden hashes moved them (docs/performance.md, version 0.8.2). Run it with each source
tree, then compare:

    PYTHONPATH=/path/to/old/tree python benchmarks/golden_states.py old.npz
    python benchmarks/golden_states.py new.npz
    python benchmarks/golden_states.py --compare old.npz new.npz

Each of ``tests/test_bitwise_golden.py``'s 20 variants (f32 and f64) is run as that test
runs it; the file holds its step count and final positions, velocities, densities and
pressures. The comparison prints, per variant, both step counts and each field's
largest difference over its largest magnitude.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

FIELDS = ("x", "z", "u", "w", "density", "pressure")


def dump(out: Path) -> None:
    sys.path.append(str(Path(__file__).resolve().parents[1]))  # the tests; the package as found
    from tests.test_bitwise_golden import CASES, RUNTIMES, tiny_run, variant_config

    arrays = {}
    for name, precision in CASES:
        solver = tiny_run(variant_config(name, precision, RUNTIMES[precision]))
        snapshot = solver.snapshot()
        arrays[f"{name}/{precision}/steps"] = np.array([solver.step_count])
        for field in FIELDS:
            arrays[f"{name}/{precision}/{field}"] = getattr(snapshot, field)
    np.savez(out, **arrays)
    print(f"{len(CASES)} variants written to {out}")


def compare(old_file: Path, new_file: Path) -> None:
    old, new = np.load(old_file), np.load(new_file)
    for case in sorted({key.rsplit("/", 1)[0] for key in old.files}):
        steps = f"steps {old[case + '/steps'][0]}/{new[case + '/steps'][0]}"
        parts = []
        for field in FIELDS:
            a, b = old[f"{case}/{field}"], new[f"{case}/{field}"]
            scale = max(float(np.max(np.abs(a))), np.finfo(float).tiny)
            parts.append(f"{field} {float(np.max(np.abs(a - b))) / scale:.1e}")
        print(f"{case:32s} {steps} " + " ".join(parts))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="+", type=Path, help="OUT.npz, or OLD.npz NEW.npz")
    parser.add_argument("--compare", action="store_true", help="compare two files")
    args = parser.parse_args()
    if args.compare:
        compare(*args.files)
    else:
        dump(args.files[0])


if __name__ == "__main__":
    main()
