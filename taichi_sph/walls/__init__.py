"""Wall models, one module each: :mod:`.repulsive` (the paper's Monaghan-Kajtar lines;
the gate under every model) and :mod:`.dummy` (Adami et al.'s dummy particles).

A wall model is a :class:`~.base.WallParticles` subclass with a ``layout`` (its wall
planes, the repulsive lines it needs and its own particles) and the pair sums of its
particles. A new one is a module here, named for the model and naming its class
``WALL_MODEL``, plus its name in ``config.WALL_MODELS``.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING

from ..cases import case_of
from ..config import WALL_MODELS as WALL_MODEL_NAMES
from ..config import SimulationConfig
from .base import TankWalls, WallContext, WallLayout, WallParticles
from .dummy import DummyWalls
from .repulsive import RepulsiveWalls

if TYPE_CHECKING:
    from ..initial_conditions import InitialState

WALL_MODELS: dict[str, type[WallParticles]] = {
    name: import_module(f"{__name__}.{name}").WALL_MODEL for name in WALL_MODEL_NAMES
}
"""Wall models by ``SchemeConfig.wall_model``: module ``walls/<name>.py``'s ``WALL_MODEL``."""


def unread_scheme_fields(config: SimulationConfig) -> set[str]:
    """The wall knobs of :class:`~taichi_sph.config.SchemeConfig` that a run of
    ``config`` does not read: other models' own fields, and the repulsive
    particles' force fields where there are none (no repulsive lines, no gate)."""
    name = config.scheme.wall_model
    others = [model for other, model in WALL_MODELS.items() if other != name]
    unread = {field for model in others for field in model.MODEL_FIELDS}
    has_lines = not WALL_MODELS[name].has_own_particles
    if not (has_lines or case_of(config.case).has_gate):
        unread |= set(RepulsiveWalls.FORCE_FIELDS)
    return unread


def build_walls(state: InitialState, context: WallContext) -> tuple[WallParticles, ...]:
    """The walls of a run in the order their pair sums are added: the repulsive
    particles (the repulsive model's lines and the gate), then the model's own."""
    walls: list[WallParticles] = [RepulsiveWalls(state.repulsive_position, state.is_gate, context)]
    model = WALL_MODELS[context.config.scheme.wall_model]
    if model.has_own_particles:
        walls.append(model(state.wall_position, context))
    return tuple(walls)


__all__ = [
    "WALL_MODELS",
    "DummyWalls",
    "RepulsiveWalls",
    "TankWalls",
    "WallContext",
    "WallLayout",
    "WallParticles",
    "build_walls",
    "unread_scheme_fields",
]
