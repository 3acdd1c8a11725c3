"""The mechanical energy budget: what each term of the scheme does to the kinetic plus
potential energy of the fluid, per unit width (J m-1), cumulative from gate removal.

With ``E = sum_i m_i (|v_i|^2 / 2 + g z_i)``, one midpoint step (see
:mod:`~taichi_sph.time_integration`) changes ``E`` by exactly the sum of:

- each force term ``k`` (pressure, viscosity, tensile, walls): its work on the
  kinetic energy, ``m dt a_k . (v^n + v^{n+1}) / 2`` (the kick is
  ``v^{n+1} = v^n + dt sum_k a_k``, so these sum to the change of kinetic energy);
- ``hydrostatic``: the body force's work plus the potential energy the particles gain
  moving with ``(v^n + v^{n+1}) / 2``, ``m dt (a_body + g z^) . v_mean``: zero for
  plain gravity, the work of the hydrostatic split's pressure ``g rho_s / rho``
  (SCHEME.md 2, split) otherwise;
- ``xsph`` and ``shifting``: the potential energy gained by the part of each drift
  that is not the velocity, ``m g dz`` (the XSPH correction ``dt/2 eps xi`` of both
  half drifts; the shifting displacement).

The Shepard filter and density diffusion change densities only: they enter the
budget through the pressures they leave, not as terms of their own. What the sum of
the terms misses of the measured change is ``residual`` (round-off, and anything not
booked: a test holds it at round-off level).
"""

from __future__ import annotations

import numpy as np

FORCE_TERMS = ("pressure", "viscosity", "tensile", "walls")
"""Force terms whose accelerations the force pass keeps apart, in this order."""
PARTICLE_TERMS = (*FORCE_TERMS, "hydrostatic", "xsph", "shifting")
"""The terms each particle books its share of (the run file's ``term`` coordinate,
before ``residual``)."""
TERMS = (*PARTICLE_TERMS, "residual")
"""The run file's ``term`` coordinate."""
TERM_WORK_COMMENT = (
    "cumulative change of the fluid's kinetic plus potential energy sum m (v^2/2 + g z) "
    "since gate removal caused by each term of the scheme: the work of the pressure, "
    "viscosity, tensile and wall forces on the velocities; hydrostatic: the body force's "
    "work plus the potential energy gained along the velocity (zero for plain gravity, "
    "the hydrostatic split's pressure otherwise); xsph, shifting: the potential energy "
    "gained by those displacements; residual: the measured change not accounted for"
)


def with_residual(term_work: np.ndarray, kinetic: np.ndarray, potential: np.ndarray) -> np.ndarray:
    """``term_work`` (shape (len(PARTICLE_TERMS), n_t), J m-1, cumulative from the first
    output) with the ``residual`` row appended: the change of ``kinetic + potential``
    (J m-1, shape (n_t,)) since the first output minus the sum of the terms."""
    term_work = np.asarray(term_work, dtype=float)
    energy = np.asarray(kinetic, dtype=float) + np.asarray(potential, dtype=float)
    residual = (energy - energy[:1]) - term_work.sum(axis=0)
    return np.vstack([term_work, residual[None, :]])
