"""The bench command runs in a tiny configuration and writes the documented JSON, every
repeat included. No test asserts a speed: speed is measured by `taichi-sph bench`."""

import json

from taichi_sph.bench import read_json
from taichi_sph.cli import main

KEYS = {
    "nx",
    "scheme",
    "particles",
    "fluid_particles",
    "steps",
    "rebuilds",
    "particle_steps_per_second",
    "particle_steps_per_second_min",
    "particle_steps_per_second_max",
    "seconds_per_step",
    "time_step",
    "wall_seconds_per_simulated_second",
    "speedup_vs_paper",
    "compile_seconds_cold",
    "compile_seconds_warm",
    "peak_memory_bytes",
    "arch",
    "precision",
    "threads",
    "neighbour_layout",
    "repeats",
}


def test_bench_tiny_json_and_compare(tmp_path, capsys):
    tiny = ["bench", "--nx", "40", "--steps", "3", "--threads", "1", "--repeat", "3"]
    first = tmp_path / "first.json"
    assert main([*tiny, "--warmup", "1", "--json", str(first)]) == 0
    rows = json.loads(first.read_text())["results"]
    printed = capsys.readouterr().out
    assert [row["scheme"] for row in rows] == ["paper", "improved"]
    for row in rows:
        assert set(row) == KEYS
        assert row["nx"] == 40 and row["steps"] == 3 and row["threads"] == 1
        assert row["neighbour_layout"] == "rows"  # auto, on the CPU
        assert row["particles"] > row["fluid_particles"] == 40 * 4
        assert len(row["repeats"]) == 3
        assert row["particle_steps_per_second_min"] <= row["particle_steps_per_second"]
        assert row["particle_steps_per_second"] <= row["particle_steps_per_second_max"]
        assert sorted(row["repeats"])[1] == row["particle_steps_per_second"]  # the median
        assert 0 < row["time_step"] < 0.01
        assert row["rebuilds"] >= 0
        # the table's spread: half the range of the repeats over their median, in %
        low, high = row["particle_steps_per_second_min"], row["particle_steps_per_second_max"]
        spread = 100 * (0.5 * (high - low) / row["particle_steps_per_second"])
        (line,) = [
            line for line in printed.splitlines() if line.split()[:2] == ["40", row["scheme"]]
        ]
        assert f"+-{spread:.0f}%" in line.split()
    plot = tmp_path / "scaling.png"
    again = ["--scheme", "paper", "--warmup", "0", "--compare", str(first), "--plot", str(plot)]
    assert main([*tiny, *again]) == 0
    assert "vs reference" in capsys.readouterr().out
    assert plot.stat().st_size > 1000


def test_a_bench_json_of_0_3_reads_as_the_paper_scheme(tmp_path):
    old = {"nx": 500, "particles": 28332, "steps": 500, "particle_steps_per_second": 5.3e6}
    old.update(seconds_per_step=0.005, wall_seconds_per_simulated_second=38.0)
    old.update(speedup_vs_paper=48.0, compile_seconds_cold=1.0, compile_seconds_warm=2.0)
    old.update(peak_memory_bytes=1, arch="cpu", precision="f32", threads=2)
    path = tmp_path / "old.json"
    path.write_text(json.dumps({"results": [old]}))
    (row,) = read_json(path)
    assert row.scheme == "paper" and row.repeats == [5.3e6]


def test_bench_rejects_bad_sizes(capsys):
    assert main(["bench", "--nx", "11"]) == 2
    assert "nx must be" in capsys.readouterr().err
