"""Hostile input, property-based: any configuration, study file or run command line is
either accepted or refused with ConfigError, a one-line error and exit code 2:
never a traceback, never a half-created output directory."""

import contextlib
import dataclasses
import io
import json
import math
import tempfile
from pathlib import Path
from unittest import mock

from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from taichi_sph.cli import main
from taichi_sph.config import (
    CaseConfig,
    ConfigError,
    OutputConfig,
    RuntimeConfig,
    SchemeConfig,
    SimulationConfig,
)
from taichi_sph.study import load_study

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
SECTIONS = {
    "case": CaseConfig,
    "scheme": SchemeConfig,
    "runtime": RuntimeConfig,
    "output": OutputConfig,
}
FIELDS = sorted({f.name for cls in SECTIONS.values() for f in dataclasses.fields(cls)})

scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**20), max_value=10**20),
    st.sampled_from([0, 1, 2, 40, 100, 0.5, 910.0, 1000.0, 1e-300, 1e300]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.sampled_from(["cpu", "cuda", "f32", "f64", "lock-exchange", "static", "tank", "mean"]),
)
values = st.recursive(
    scalars,
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=2)
    ),
    max_leaves=6,
)
section_tables = st.dictionaries(st.sampled_from([*FIELDS, "colour"]), values, max_size=4)
configurations = st.dictionaries(
    st.sampled_from([*SECTIONS, "solver"]), section_tables | values, max_size=4
)


def finite_floats(config: SimulationConfig) -> bool:
    def walk(value) -> bool:
        if isinstance(value, float):
            return math.isfinite(value)
        if isinstance(value, (list, tuple)):
            return all(walk(v) for v in value)
        if isinstance(value, dict):
            return all(walk(v) for v in value.values())
        return True

    return walk(config.to_dict())


@SETTINGS
@given(data=configurations)
def test_any_configuration_is_accepted_whole_or_refused_with_config_error(data):
    try:
        config = SimulationConfig.from_dict(data)
    except ConfigError:
        event("refused")
        return
    event("accepted")
    assert SimulationConfig.from_dict(json.loads(config.to_json())) == config
    assert finite_floats(config)
    assert len(config.output.output_times()) <= 100_001


# ---------------------------------------------------------------- study files
def toml_value(value) -> str:
    if value is None:
        return '""'
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return (
            "nan"
            if math.isnan(value)
            else ("inf" if value > 0 else "-inf")
            if math.isinf(value)
            else repr(value)
        )
    if isinstance(value, int):
        return str(max(min(value, 2**63 - 1), -(2**63)))
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(v)}" for k, v in value.items()) + "}"


axis_names = st.sampled_from(
    ["density", "case.nx", "case.depth_ratio", "scheme.xsph_eps", "case", "case.nx.x", "", "nx"]
)
study_tables = st.fixed_dictionaries(
    {},
    optional={
        "description": values,
        "cost": values,
        "base": configurations | values,
        "axes": st.dictionaries(axis_names, st.lists(values, max_size=3) | values, max_size=3),
        "extra": st.lists(st.dictionaries(axis_names, values, max_size=2), max_size=2) | values,
        "colour": values,
    },
)


def one_line_refusal(argv: list[str], out: Path) -> None:
    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr):
        try:
            code = main(argv)
        except SystemExit as exit_:
            code = exit_.code
    lines = stderr.getvalue().strip().splitlines()
    assert code == 2, stderr.getvalue()
    assert len(lines) == 1 and lines[0].startswith("taichi-sph"), lines
    assert "Traceback" not in stderr.getvalue()
    assert not out.exists(), "output directory created for refused input"


@SETTINGS
@given(table=study_tables)
def test_any_study_file_is_loaded_or_refused_in_one_line(table):
    text = "\n".join(f"{json.dumps(k)} = {toml_value(v)}" for k, v in table.items())
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "study.toml"
        path.write_text(text)
        try:
            study = load_study(path)
        except ConfigError:
            event("refused")
            one_line_refusal(
                ["study", str(path), "--out", str(Path(folder) / "out")], Path(folder) / "out"
            )
            return
        event("accepted")
        assert study.points


@SETTINGS
@given(content=st.binary(max_size=64))
def test_any_bytes_as_a_study_file_are_loaded_or_refused(content):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "study.toml"
        path.write_bytes(content)
        try:
            load_study(path)
        except ConfigError:
            one_line_refusal(
                ["study", str(path), "--out", str(Path(folder) / "out")], Path(folder) / "out"
            )


# ---------------------------------------------------------------- run flags
class Accepted(Exception):
    """The command line was accepted and the run would start."""


FLAGS = [
    "--density-light",
    "--density-heavy",
    "--nx",
    "--depth-ratio",
    "--t-star-end",
    "--output-interval",
    "--snapshots",
    "--settle-steps",
    "--scheme",
    "--arch",
    "--precision",
    "--threads",
    "--checkpoint-every",
    "--checkpoint-minutes",
]
tokens = st.one_of(
    st.integers(min_value=-(10**12), max_value=10**12).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["", "1e400", "-0", "0x10", "1,2", "nan,1", "cuda", "f16", "paper", "--nx"]),
    st.text(
        alphabet=st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"),
        max_size=6,
    ),
).filter(lambda t: t not in ("-h", "--help") and not t.startswith("-h"))
options = st.lists(
    st.one_of(
        st.tuples(st.sampled_from(FLAGS), tokens).map(list),
        st.sampled_from([["--free-surface"], ["--resume"], ["--quiet"], [], ["--bogus"]]),
    ),
    max_size=5,
)


@SETTINGS
@given(case=st.sampled_from(["lock-exchange", "static", "tank", "dam-break"]), chosen=options)
def test_any_run_command_line_starts_the_run_or_is_refused_in_one_line(case, chosen):
    argv = ["run", case, *[token for option in chosen for token in option]]
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "sub"
        argv += ["--out", str(out / "run.nc"), "--quiet"]
        with mock.patch("taichi_sph.simulation.run", side_effect=Accepted):
            try:
                one_line_refusal(argv, out)
                event("refused")
            except Accepted:
                event("accepted")
