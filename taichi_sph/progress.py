"""Progress of a run on a terminal: a bar that rewrites its line, or plain log lines
(every 10 %) when the output is not a terminal."""

from __future__ import annotations

import sys
import time


class Progress:
    """A progress bar on a terminal, plain log lines (every 10 %) otherwise."""

    def __init__(self, stream=sys.stderr) -> None:
        self.stream = stream
        self.tty = stream.isatty()
        self.start = time.perf_counter()
        self.stage_start = self.start
        self.stage = ""
        self.last_decile = -1
        self.last_steps = 0

    def __call__(self, stage: str, done: float, total: float, steps: int) -> None:
        now = time.perf_counter()
        if stage != self.stage:
            if self.tty and self.stage:
                self.stream.write("\n")
            self.stage, self.stage_start, self.last_decile = stage, now, -1
            self.stage_steps = steps
        elapsed = now - self.stage_start
        share = done / total if total else 1.0
        rate = (steps - self.stage_steps) / elapsed if elapsed > 0 else 0.0
        eta = f"{elapsed * (1 - share) / share:6.1f} s" if share > 0 else "    -- s"
        what = (
            f"step {int(done)}/{int(total)}"
            if stage == "settling"
            else (f"t* {done:.2f}/{total:.2f}")
        )
        line = f"{stage:>8}: {what}  {rate:7.1f} steps/s  elapsed {elapsed:6.1f} s  ETA {eta}"
        if self.tty:
            filled = int(30 * share)
            self.stream.write(f"\r[{'#' * filled}{'.' * (30 - filled)}] {line}")
            if share >= 1:
                self.stream.write("\n")
        else:
            decile = int(10 * share)
            if decile > self.last_decile:
                self.last_decile = decile
                self.stream.write(line + "\n")
        self.stream.flush()
