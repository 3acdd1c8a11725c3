"""Shared helpers for the tests: small cases that run in seconds on 2 cores."""

import dataclasses

from taichi_sph.config import CaseConfig, OutputConfig, SchemeConfig, SimulationConfig


def small_config(**sections) -> SimulationConfig:
    """A coarse configuration; ``sections`` override fields, e.g. ``case={"nx": 40}``."""
    base = SimulationConfig(
        case=CaseConfig(nx=100),
        scheme=SchemeConfig(settle_steps=500),
        output=OutputConfig(t_star_end=1.0, output_interval=0.1, snapshot_t_star=(0.0,)),
    )
    return base.replace(**sections)


def narrow_tank(nx: int = 40, **scheme) -> SimulationConfig:
    """A single-fluid tank 0.4 m long and 0.2 m deep (dp = 0.01 m, 40 x 20 particles)."""
    config = small_config(case={"name": "tank", "nx": nx, "tank_length": 0.4})
    return dataclasses.replace(config, scheme=dataclasses.replace(config.scheme, **scheme))
