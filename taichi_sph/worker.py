"""One study run in its own Python process: ``python -m taichi_sph.worker OUT.nc``.

Reads ``{"config": ..., "threads": N}`` as JSON on standard input, runs the case,
writes the result file to ``OUT.nc`` and prints a one-line JSON summary
(``status``, ``wall_seconds``, ``froude_dense``). Each run gets a fresh Taichi
runtime, and a run that crashes or is killed takes only this process with it.
"""

import json
import sys

from .config import SimulationConfig
from .result_dataset import write_dataset
from .simulation import run


def main() -> int:
    request = json.loads(sys.stdin.read())
    data = request["config"]
    data["runtime"]["threads"] = request["threads"]
    result = run(SimulationConfig.from_dict(data))
    write_dataset(result.dataset, sys.argv[1])
    summary = {
        "status": result.status,
        "wall_seconds": result.wall_seconds,
        "froude_dense": float(result.dataset.froude_number.sel(current="dense")),
    }
    print(json.dumps(summary), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
