"""The bench command runs in a tiny configuration and writes the documented JSON.
No test asserts a speed: speed is measured by `taichi-sph bench`, not here."""

import json

from taichi_sph.cli import main

KEYS = {
    "nx",
    "particles",
    "steps",
    "particle_steps_per_second",
    "seconds_per_step",
    "wall_seconds_per_simulated_second",
    "speedup_vs_paper",
    "compile_seconds_cold",
    "compile_seconds_warm",
    "peak_memory_bytes",
    "arch",
    "precision",
    "threads",
}


def test_bench_tiny_json_and_compare(tmp_path, capsys):
    tiny = ["bench", "--nx", "40", "--steps", "3", "--threads", "1"]
    first = tmp_path / "first.json"
    assert main([*tiny, "--warmup", "1", "--json", str(first)]) == 0
    rows = json.loads(first.read_text())["results"]
    assert len(rows) == 1 and set(rows[0]) == KEYS
    row = rows[0]
    assert row["nx"] == 40 and row["steps"] == 3 and row["threads"] == 1
    assert row["particles"] > 40 * 4
    for key in KEYS - {"nx", "steps", "arch", "precision", "threads", "particles"}:
        assert row[key] > 0, key
    plot = tmp_path / "scaling.png"
    assert main([*tiny, "--warmup", "0", "--compare", str(first), "--plot", str(plot)]) == 0
    assert "vs reference" in capsys.readouterr().out
    assert plot.stat().st_size > 1000


def test_bench_rejects_bad_sizes(capsys):
    assert main(["bench", "--nx", "11"]) == 2
    assert "nx must be" in capsys.readouterr().err
