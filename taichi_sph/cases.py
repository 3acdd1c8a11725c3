"""The physical cases, one class each: what differs between a lock exchange, the
static two-layer tank and a single-fluid tank (layout, time scale, diagnostics,
report). Every other module asks the case instead of testing its name.

A new case is one subclass of :class:`Case` here: :data:`CASE_CLASSES` finds it, and
``CaseConfig.name`` accepts its name.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from .errors import ConfigError

if TYPE_CHECKING:
    from .config import CaseConfig


class Case:
    """A case laid out on the fluid lattice of :class:`CaseConfig` (SI units)."""

    name: ClassVar[str]
    two_fluids: ClassVar[bool] = True
    """The case needs ``density_light < density_heavy`` to run."""
    has_gate: ClassVar[bool] = False
    """A gate at ``x = L/2`` holds the fluids apart until ``t = 0``."""
    report_figures: ClassVar[tuple[str, ...]] = ()
    """Names of the :mod:`taichi_sph.figures` functions a study report draws for it."""
    report_table: ClassVar[bool] = False
    """A study report tabulates its fronts, depths and Froude numbers."""

    def __init__(self, config: CaseConfig) -> None:
        self.config = config

    def dense_layer_depth(self, x: np.ndarray) -> np.ndarray:
        """Initial thickness of the dense layer in the column at ``x``, m."""
        raise NotImplementedError

    def dense(self, z: np.ndarray, dense_depth: np.ndarray) -> np.ndarray:
        """Which lattice particles (at height ``z``) start as dense fluid."""
        return z < dense_depth

    @property
    def initial_interface(self) -> float:
        """Height of the initial flat interface the mixing diagnostics track, m."""
        raise NotImplementedError

    @property
    def lock_depth(self) -> float:
        """``D`` of the diagnostics: the dense fluid's initial depth at the gate, m."""
        return self.config.tank_depth

    @property
    def reduced_gravity(self) -> float:
        """The gravity that drives the flow: ``g'`` (two fluids), m s-2."""
        return self.config.reduced_gravity

    @property
    def time_scale(self) -> float:
        """Seconds per unit of ``t*``: ``sqrt(H / g')`` (ConfigError if ``g' = 0``)."""
        return self.config.time_scale

    def check_densities(self, light: str = "density_light", heavy: str = "density_heavy") -> None:
        """Raise :class:`ConfigError` if a two-fluid case has ``density_light >=
        density_heavy``; ``light`` and ``heavy`` name the two settings in the message."""
        case = self.config
        if self.two_fluids and case.density_light >= case.density_heavy:
            raise ConfigError(
                f"{light} ({case.density_light:g}) must be below {heavy} "
                f"({case.density_heavy:g}) for a two-fluid case"
            )


class LockExchange(Case):
    """Dense fluid ``D`` deep left of a gate at ``x = L/2``, light fluid everywhere else."""

    name = "lock-exchange"
    has_gate = True
    report_figures = ("current_shapes", "front_convergence", "depth_and_froude", "pressure_field")
    report_table = True

    def dense_layer_depth(self, x: np.ndarray) -> np.ndarray:
        return np.where(x < 0.5 * self.config.tank_length, self.config.lock_depth, 0.0)

    @property
    def initial_interface(self) -> float:
        return self.config.lock_depth

    @property
    def lock_depth(self) -> float:
        return self.config.lock_depth


class StaticTwoLayer(Case):
    """Dense bottom half, light top half, at rest (the paper's Fig. 11)."""

    name = "static"
    report_figures = ("static_interface",)

    @property
    def initial_interface(self) -> float:
        return (self.config.nz // 2) * self.config.particle_spacing

    def dense_layer_depth(self, x: np.ndarray) -> np.ndarray:
        return np.full_like(x, self.initial_interface)


class Tank(Case):
    """One fluid (``density_heavy``) at rest; ``t*`` is measured in ``sqrt(H/g)``."""

    name = "tank"
    two_fluids = False

    @property
    def initial_interface(self) -> float:
        return self.config.nz * self.config.particle_spacing

    def dense_layer_depth(self, x: np.ndarray) -> np.ndarray:
        return np.full_like(x, self.initial_interface)

    def dense(self, z: np.ndarray, dense_depth: np.ndarray) -> np.ndarray:
        return np.ones(z.shape, dtype=bool)

    @property
    def reduced_gravity(self) -> float:
        return self.config.gravity

    @property
    def time_scale(self) -> float:
        return math.sqrt(self.config.tank_depth / self.config.gravity)


CASE_CLASSES: dict[str, type[Case]] = {case.name: case for case in Case.__subclasses__()}
"""Every case by its ``CaseConfig.name`` (every subclass of :class:`Case`)."""


def case_of(config: CaseConfig) -> Case:
    """The :class:`Case` that ``config`` describes."""
    return CASE_CLASSES[config.name](config)
