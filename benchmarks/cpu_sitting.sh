#!/bin/bash
# The throughput issue's CPU targets in one sitting (docs/performance.md, "Version 0.8.2
# in one sitting"): PySPH; two rounds of version 0.3.1 against this tree, alternated per
# size and preset, this tree with the energy budget off and on; the bench at 500 x 50,
# both presets; PySPH again. Run it with nothing else on the machine (about 15 min on
# the 2-core VM):
#
#   git archive d8337c6 taichi_sph | tar -x -C /tmp/v031      # version 0.3.1's package
#   python -m venv /tmp/pysph && /tmp/pysph/bin/pip install pysph==1.0b2
#   OLD=/tmp/v031 PYSPH=/tmp/pysph/bin/python benchmarks/cpu_sitting.sh > sitting.log
#
# OLD: a source tree holding version 0.3.1's taichi_sph (by PYTHONPATH, with this
# environment's Taichi); PYSPH: a Python with PySPH 1.0b2 (left out when unset);
# PYTHON: the Python of this tree's environment (default python3). Each line says the
# version, size, preset, budget and each window's wall and CPU ms per step.
set -uo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
python="${PYTHON:-python3}"
old="${OLD:?OLD must name a source tree with version 0.3.1 taichi_sph}"
steps="$here/benchmarks/version_step_time.py"
cd /tmp  # python -m and scripts put the working folder first on the path

peer() {
    [ -n "${PYSPH:-}" ] || return 0
    echo "## PySPH $(date -u +%H:%M:%S)"
    "$PYSPH" "$here/benchmarks/pysph_dam_break.py" --steps 200 --repeat 2 --threads 2 2>&1 | tail -1
}
timed() {  # timed TREE ARGS...: one version_step_time.py line, Taichi's banner left out
    local tree="$1"
    shift
    PYTHONPATH="$tree" "$python" "$steps" "$@" 2>&1 | grep -v "^\[Taichi" | tail -1
}

peer
for round in 1 2; do
    echo "## round $round $(date -u +%H:%M:%S)"
    for run in "300 paper 60" "300 improved-0.6 60" "500 paper 60" "500 paper 2000" \
        "500 improved-0.6 2000"; do
        read -r nx preset warmup <<<"$run"
        timed "$old" "$nx" "${preset/improved-0.6/improved}" --warmup "$warmup"
        timed "$here" "$nx" "$preset" --warmup "$warmup" --energy-budget off
        timed "$here" "$nx" "$preset" --warmup "$warmup" --energy-budget on
    done
done
echo "## bench $(date -u +%H:%M:%S)"
PYTHONPATH="$here" "$python" -m taichi_sph.cli bench --nx 500 --threads 2 2>&1 | grep -v "^\[Taichi"
peer
echo "## done $(date -u +%H:%M:%S)"
