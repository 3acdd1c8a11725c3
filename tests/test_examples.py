"""The examples run as they are (headless), and make what they say they make."""

import runpy
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).parent.parent / "examples").glob("*.py"))


@pytest.mark.parametrize("example", EXAMPLES, ids=[e.stem for e in EXAMPLES])
def test_example_runs(example, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    runpy.run_path(str(example), run_name="__main__")
    made = {p.name for p in tmp_path.iterdir()}
    assert {"fronts.png", "snapshot.png", "lock_exchange.nc"} <= made
