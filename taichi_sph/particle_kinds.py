"""Particle kinds, as stored in a snapshot's ``particle_phase``."""

from enum import IntEnum

import numpy as np


class ParticleKind(IntEnum):
    """What a particle is: fluid of either phase, or a fixed wall particle."""

    LIGHT = 0
    DENSE = 1
    BOUNDARY = 2


FLAG_VALUES = np.array([int(kind) for kind in ParticleKind], dtype=np.int8)
"""CF ``flag_values`` of ``particle_phase`` (its own type, int8): 0, 1, 2."""
FLAG_MEANINGS = " ".join(kind.name.lower() for kind in ParticleKind)
"""CF ``flag_meanings`` of ``particle_phase``: ``"light dense boundary"``."""
