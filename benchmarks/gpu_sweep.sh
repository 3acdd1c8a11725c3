#!/bin/bash
# The prepared GPU check (issue "Throughput"): the bench sweep on CUDA, both presets,
# short windows so that it fits a 10-minute device slot. Writes bench-cuda.json into
# ${OUT:-.}; compare with a CPU JSON by `taichi-sph bench --compare`.
#   benchmarks/gpu_sweep.sh            (on a machine with an NVIDIA GPU)
set -euo pipefail
out="${OUT:-.}"
python -m pip install -q -e . >/dev/null
python -c "import taichi as ti; ti.init(arch=ti.cuda); assert ti.cfg.arch == ti.cuda, 'no CUDA'"
taichi-sph bench --arch cuda --sweep --repeat 3 --seconds 3 --json "$out/bench-cuda.json" \
    | tee "$out/bench-cuda.txt"
