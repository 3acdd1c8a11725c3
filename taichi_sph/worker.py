"""One study run in its own Python process: ``python -m taichi_sph.worker OUT.nc PARENT``.

Reads ``{"config": ..., "threads": N, "checkpoint": FOLDER or null, "resume": bool}``
as JSON on standard input, runs the case (checkpointing into ``FOLDER`` and, with
``resume``, continuing from its newest valid checkpoint of the same
configuration), writes the result file to ``OUT.nc`` and prints a one-line JSON
summary (``status``, ``wall_seconds``, ``froude_dense``, ``resumed_from``). Each
run gets a fresh Taichi runtime, and a run that crashes or is killed takes only
this process with it. SIGINT/SIGTERM end the run after the current step with a
checkpoint and ``status = "interrupted"``; the exit code is then 130 or 143. The
process dies with its parent (process ``PARENT``): a study killed outright leaves no
run behind (it resumes from its last periodic checkpoint).
"""

import ctypes
import json
import os
import signal
import sys
from pathlib import Path

from .interruption import STOP_SIGNALS, stop_on_signals

PR_SET_PDEATHSIG = 1
"""Linux ``prctl`` option: the signal this process gets when its parent dies."""


def die_with_parent(parent: int) -> None:
    """SIGKILL this process when the one that started it (``parent``) dies, and at once
    if it already has (Linux; elsewhere nothing is done)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) != 0:
            return
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:
        os.kill(os.getpid(), signal.SIGKILL)


def main() -> int:
    if len(sys.argv) > 2:
        die_with_parent(int(sys.argv[2]))
    # first, so that a stop during start-up is not lost; and kept to the end: a stop
    # after the run (during the summary or the shut-down) must not kill the process,
    # or its parent discards the complete result file
    with stop_on_signals(restore=False) as stop:
        from .checkpoint import CheckpointPolicy, resume_or_start
        from .config import SimulationConfig
        from .result_dataset import write_dataset
        from .simulation import run

        request = json.loads(sys.stdin.read())
        data = request["config"]
        data["runtime"]["threads"] = request["threads"]
        config = SimulationConfig.from_dict(data)
        policy = None
        resume = None
        if request.get("checkpoint"):
            policy = CheckpointPolicy(Path(request["checkpoint"]))
            resume, notes = resume_or_start(
                policy.folder, config, request.get("resume", True), strict=False
            )
            for note in notes:
                print(note, file=sys.stderr)
            policy.folder.mkdir(parents=True, exist_ok=True)
        result = run(config, checkpoints=policy, resume=resume, stop=stop)
        write_dataset(result.dataset, sys.argv[1])
    summary = {
        "status": result.status,
        "wall_seconds": result.wall_seconds,
        "froude_dense": float(result.dataset.froude_number.sel(current="dense")),
        "resumed_from": resume.step if resume is not None else None,
    }
    print(json.dumps(summary), flush=True)
    # Python's shut-down puts back the default action of signals that have a Python
    # handler (a SIGTERM then kills the process), not of ignored ones
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
    return stop.exit_code if result.interrupted else 0


if __name__ == "__main__":
    sys.exit(main())
