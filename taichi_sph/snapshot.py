"""One particle state as numpy arrays, and the per-particle variables stored from it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .particle_kinds import ParticleKind


@dataclass(frozen=True)
class Snapshot:
    """Particle state at one time, numpy arrays in initial particle order (SI units)."""

    time: float
    x: np.ndarray
    z: np.ndarray
    u: np.ndarray
    w: np.ndarray
    density: np.ndarray
    rest_density: np.ndarray
    pressure: np.ndarray
    mass: np.ndarray
    smoothing_length: np.ndarray
    phase: np.ndarray
    boundary_x: np.ndarray
    boundary_z: np.ndarray

    FLUID_FIELDS = (
        "position",
        "velocity",
        "density",
        "rest_density",
        "pressure",
        "mass",
        "smoothing_length",
        "phase",
    )
    """The fluid particles' fields a snapshot is made of."""

    @classmethod
    def of(cls, time: float, fluid: dict[str, np.ndarray], walls: np.ndarray) -> Snapshot:
        """A snapshot from the :data:`FLUID_FIELDS` (initial particle order) and the wall
        particles' positions (m, shape (n, 2)), at ``time`` (s)."""
        walls = walls.astype(float)
        return cls(
            time=time,
            x=fluid["position"][:, 0].astype(float),
            z=fluid["position"][:, 1].astype(float),
            u=fluid["velocity"][:, 0].astype(float),
            w=fluid["velocity"][:, 1].astype(float),
            density=fluid["density"].astype(float),
            rest_density=fluid["rest_density"].astype(float),
            pressure=fluid["pressure"].astype(float),
            mass=fluid["mass"].astype(float),
            smoothing_length=fluid["smoothing_length"].astype(float),
            phase=fluid["phase"].astype(np.int8),
            boundary_x=walls[:, 0],
            boundary_z=walls[:, 1],
        )

    @property
    def dense(self) -> np.ndarray:
        """Which fluid particles are of the dense phase."""
        return self.phase == ParticleKind.DENSE

    @property
    def volume(self) -> np.ndarray:
        """Particle volumes ``m / rho``, m2 (per metre of width)."""
        return self.mass / self.density


def particle_arrays(snap: Snapshot) -> dict[str, np.ndarray]:
    """Fluid then boundary particles, as stored in ``particle_*`` variables (walls at
    rest; their pressure, density, mass and smoothing length NaN)."""
    n_b = len(snap.boundary_x)
    at_rest, unknown = np.zeros(n_b), np.full(n_b, np.nan)
    return {
        "particle_x": np.concatenate([snap.x, snap.boundary_x]),
        "particle_z": np.concatenate([snap.z, snap.boundary_z]),
        "particle_phase": np.concatenate([snap.phase, np.full(n_b, ParticleKind.BOUNDARY)]).astype(
            np.int8
        ),
        "particle_pressure": np.concatenate([snap.pressure, unknown]),
        "particle_speed": np.concatenate([np.hypot(snap.u, snap.w), at_rest]),
        "particle_u": np.concatenate([snap.u, at_rest]),
        "particle_w": np.concatenate([snap.w, at_rest]),
        "particle_density": np.concatenate([snap.density, unknown]),
        "particle_mass": np.concatenate([snap.mass, unknown]),
        "particle_smoothing_length": np.concatenate([snap.smoothing_length, unknown]),
    }
