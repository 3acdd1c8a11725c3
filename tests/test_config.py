"""The configuration: defaults from SCHEME.md, validation, and a lossless JSON round trip."""

import json
import math

import pytest

from taichi_sph.config import (
    SCHEME_CHOICES,
    CaseConfig,
    ConfigError,
    OutputConfig,
    SchemeConfig,
    SimulationConfig,
)


def test_defaults_are_the_papers():
    case, scheme = CaseConfig(), SchemeConfig()
    assert (case.tank_length, case.tank_depth, case.kinematic_viscosity) == (2.0, 0.2, 1e-6)
    assert case.nz == 30 and case.particle_spacing == pytest.approx(2.0 / 300)
    assert scheme.smoothing_length_factor == 1.5 and scheme.eos_exponent == 7
    assert scheme.xsph_eps == 0.5 and scheme.shepard_interval == 40
    assert scheme.settle_steps == 10000 and scheme.boundary_beta == 3
    assert scheme.boundary_stiffness_factor == 2.0 and scheme.sound_speed_factor == 10.0
    assert scheme.boundary_kernel_normalisation == "unit-integral"
    assert scheme.tensile_exponent == 4 and scheme.tensile_coefficient == 0.01


def test_derived_quantities():
    case = CaseConfig(density_light=910, density_heavy=1000)
    assert case.density_ratio == pytest.approx(0.91)
    assert case.reduced_gravity == pytest.approx(9.81 * 0.09)
    assert case.time_scale == pytest.approx(math.sqrt(0.2 / (9.81 * 0.09)))
    partial = CaseConfig(nx=300, depth_ratio=0.35)
    assert partial.lock_rows == 10 and partial.lock_depth == pytest.approx(10 * 2 / 300)


def test_json_round_trip():
    config = SimulationConfig(
        case=CaseConfig(nx=200, depth_ratio=0.5, lid=False),
        scheme=SchemeConfig(alpha=0.01),
        output=OutputConfig(snapshot_t_star=(1.0, 2.0)),
    )
    assert SimulationConfig.from_dict(json.loads(config.to_json())) == config


@pytest.mark.parametrize(
    ("section", "values", "message"),
    [
        ("case", {"nx": 7}, "nx must be at least"),
        ("case", {"nx": 25}, "whole number"),
        ("case", {"density_light": 1100}, "must not exceed"),
        ("case", {"depth_ratio": 1.5}, "depth_ratio"),
        ("case", {"name": "dam-break"}, "case must be one of"),
        ("scheme", {"boundary_kernel_normalisation": "x"}, "boundary_kernel_normalisation"),
        ("scheme", {"courant_factor": 2.0}, "courant_factor"),
        ("output", {"t_star_end": 0}, "t_star_end"),
    ],
)
def test_impossible_values_are_rejected(section, values, message):
    with pytest.raises(ConfigError, match=message):
        SimulationConfig.from_dict({section: values})


def test_unknown_keys_and_wrong_types_name_the_key():
    with pytest.raises(ConfigError, match="unknown key.*'case'.*colour"):
        SimulationConfig.from_dict({"case": {"colour": "red"}})
    with pytest.raises(ConfigError, match="case.nx must be int"):
        SimulationConfig.from_dict({"case": {"nx": "300"}})
    with pytest.raises(ConfigError, match="scheme.tensile_correction must be bool"):
        SimulationConfig.from_dict({"scheme": {"tensile_correction": 1}})
    with pytest.raises(ConfigError, match="unknown configuration section"):
        SimulationConfig.from_dict({"solver": {}})


def test_output_times_include_snapshots_and_end():
    output = OutputConfig(t_star_end=1.0, output_interval=0.3, snapshot_t_star=(0.45, 5.0))
    assert output.output_times() == [0.0, 0.3, 0.45, 0.6, 0.9, 1.0]
    assert output.snapshot_times() == [0.45]


def test_option_vocabularies_are_the_ones_the_solver_knows():
    # Each string option is validated in the configuration (no Taichi) and mapped to a
    # term or a compile-time code in the solver's modules: the two lists must agree.
    from taichi_sph.momentum import PRESSURE_FORMS
    from taichi_sph.smoothing_kernels import BOUNDARY_W0
    from taichi_sph.walls import WALL_MODELS
    from taichi_sph.walls.repulsive import FORCE_FORMS

    assert set(SCHEME_CHOICES["pressure_gradient"]) == set(PRESSURE_FORMS)
    assert set(SCHEME_CHOICES["boundary_force_form"]) == set(FORCE_FORMS)
    assert set(SCHEME_CHOICES["boundary_kernel_normalisation"]) == set(BOUNDARY_W0)
    assert set(SCHEME_CHOICES["wall_model"]) == set(WALL_MODELS)
