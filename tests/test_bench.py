"""The bench command runs in a tiny configuration and writes the documented JSON, every
repeat included. No test asserts a speed: speed is measured by `taichi-sph bench`."""

import json
import statistics

import pytest

from taichi_sph.bench import cpu_ticks, paired_ratios, read_json, steal_share, window_steps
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
    "pinned_cores",
    "neighbour_layout",
    "window_sizing",
    "alternated",
    "energy_budget",
    "repeats",
    "cpu_seconds",
    "steal_shares",
}


def test_bench_tiny_json_and_compare(tmp_path, capsys):
    tiny = ["bench", "--nx", "40", "--threads", "1", "--repeat", "3"]
    first = tmp_path / "first.json"
    assert main([*tiny, "--steps", "3", "--warmup", "1", "--json", str(first)]) == 0
    rows = json.loads(first.read_text())["results"]
    captured = capsys.readouterr()
    printed = captured.out
    assert [row["scheme"] for row in rows] == ["paper", "improved"]
    # a line per window on standard error as it is timed, the presets alternating
    progress = [line.split() for line in captured.err.splitlines() if "window" in line]
    assert [(words[1], words[3]) for words in progress] == [
        (f"{scheme}:", f"{k}/3,") for k in (1, 2, 3) for scheme in ("paper", "improved")
    ]
    rates = [float(words[4]) for words in progress]
    assert rates == [round(r["repeats"][k] / 1e6, 3) for k in range(3) for r in rows]
    for row in rows:
        assert set(row) == KEYS
        assert row["nx"] == 40 and row["steps"] == 3 and row["threads"] == 1
        assert row["pinned_cores"] == []  # one thread: no pool to pin
        assert row["window_sizing"] == "steps"
        assert row["alternated"] == ["paper", "improved"]
        assert row["neighbour_layout"] == "rows"  # auto, on the CPU
        assert row["energy_budget"] is True  # a run's default, read back from the solver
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
        # every window's CPU time; the table's cpu+- and busy columns computed from them
        cpu = row["cpu_seconds"]
        assert len(cpu) == len(row["steal_shares"]) == 3 and min(cpu) > 0
        cpu_spread = 100 * (0.5 * (max(cpu) - min(cpu)) / statistics.median(cpu))
        walls = [row["particles"] * 3 / rate for rate in row["repeats"]]
        busy = 100 * statistics.median(c / (w * 1) for c, w in zip(cpu, walls, strict=True))
        assert line.split()[8:10] == [f"+-{cpu_spread:.0f}%", f"{busy:.0f}%"]
        assert line.split()[-1] == "on"
    # the improved preset's windows over the paper's, window by window (they alternated)
    paper, improved = read_json(first)
    ratios = paired_ratios(improved, paper)
    assert ratios == [a / b for a, b in zip(improved.repeats, paper.repeats, strict=True)]
    ratios.sort()
    (pairing,) = [line for line in printed.splitlines() if "window by window" in line]
    assert pairing.split() == [
        "40",
        "improved/paper",
        "window",
        "by",
        "window:",
        f"x{ratios[1]:.3f}",
        f"({ratios[0]:.3f}-{ratios[2]:.3f})",
    ]
    # the default sizing (a number of particle-steps), without the budget, against the
    # first call's results (3 steps, with the budget)
    plot, second = tmp_path / "scaling.png", tmp_path / "second.json"
    again = ["--scheme", "paper", "--warmup", "0", "--compare", str(first), "--plot", str(plot)]
    again += ["--particle-steps", "6000", "--energy-budget", "off", "--json", str(second)]
    assert main([*tiny, *again, "--quiet"]) == 0
    captured = capsys.readouterr()
    assert "window" not in captured.err
    (line,) = [line for line in captured.out.splitlines() if "vs reference" in line]
    assert line.endswith("vs reference (3 steps, budget on)") and " off " in line
    (row,) = json.loads(second.read_text())["results"]
    assert row["energy_budget"] is False  # the solver's own flag: the option reached it
    assert row["window_sizing"] == "particle-steps"
    assert row["alternated"] == []  # one preset: timed alone
    assert row["steps"] == window_steps(row["particles"], 6000) > 10
    assert plot.stat().st_size > 1000


def test_default_windows_are_a_fixed_number_of_particle_steps():
    # the same steps for one size and preset in every call: 500 x 50, paper (28,332
    # particles); the small sizes capped, the largest at least 10 steps
    assert window_steps(28332, 50_000_000) == 1765
    assert window_steps(1690, 50_000_000) == 10_000
    assert window_steps(1_019_446, 50_000_000) == 50
    assert window_steps(300, 1000) == 10


def test_a_bench_json_of_0_3_reads_as_the_paper_scheme(tmp_path):
    old = {"nx": 500, "particles": 28332, "steps": 500, "particle_steps_per_second": 5.3e6}
    old.update(seconds_per_step=0.005, wall_seconds_per_simulated_second=38.0)
    old.update(speedup_vs_paper=48.0, compile_seconds_cold=1.0, compile_seconds_warm=2.0)
    old.update(peak_memory_bytes=1, arch="cpu", precision="f32", threads=2)
    path = tmp_path / "old.json"
    path.write_text(json.dumps({"results": [old]}))
    (row,) = read_json(path)
    assert row.scheme == "paper" and row.repeats == [5.3e6]
    assert row.window_sizing == "unrecorded"


def test_bench_rejects_bad_sizes(capsys):
    assert main(["bench", "--nx", "11"]) == 2
    assert "nx must be" in capsys.readouterr().err


def test_steal_share_from_proc_stat():
    # /proc/stat's cpu line: user nice system idle iowait irq softirq steal guest guest_nice
    before = cpu_ticks("cpu  100 0 20 800 5 0 5 10 0 0\ncpu0 50 0 10 400 2 0 3 5 0 0\n")
    after = cpu_ticks("cpu  160 0 30 900 5 0 5 40 0 0\ncpu0 80 0 15 450 2 0 3 20 0 0\n")
    assert before == (10, 940) and after == (40, 1140)
    assert steal_share(before, after) == pytest.approx(30 / 200)
    assert steal_share(None, after) is None and steal_share(after, after) is None
    assert cpu_ticks("cpu  1 2 3 4 5 6 7\n") == (0, 28)  # kernels before 2.6.11: no steal
    with pytest.raises(ValueError, match="no 'cpu' line"):
        cpu_ticks("intr 1 2 3\n")
