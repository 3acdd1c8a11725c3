"""The energy budget: what each term of the scheme does to the kinetic, potential and
compression energy of the fluid, per unit width (J m-1), cumulative from gate removal.

With ``E = sum_i m_i (|v_i|^2 / 2 + g z_i + e(rho_i))``, ``e`` the Tait compression
energy per unit mass (:func:`~taichi_sph.equation_of_state.compression_energy`), one
midpoint step (see :mod:`~taichi_sph.time_integration`) changes ``E`` by the sum of:

- each force term ``k`` (pressure, viscosity, tensile, walls): its work on the
  kinetic energy, ``m dt a_k . (v^n + v^{n+1}) / 2`` (the kick is
  ``v^{n+1} = v^n + dt sum_k a_k``, so these sum to the change of kinetic energy);
- ``hydrostatic``: the body force's work plus the potential energy the particles gain
  moving with ``(v^n + v^{n+1}) / 2``, ``m dt (a_body + g z^) . v_mean``: zero for
  plain gravity, the work of the hydrostatic split's pressure ``g rho_s / rho``
  (SCHEME.md 2, split) otherwise;
- ``xsph`` and ``shifting``: the potential energy gained by the part of each drift
  that is not the velocity, ``m g dz`` (the XSPH correction ``dt/2 eps xi`` of both
  half drifts; the shifting displacement), and for ``shifting`` with its velocity
  correction also the kinetic energy that correction changes;
- ``compression`` and ``density_diffusion``: the compression energy stored by the
  density change of each half step, ``m w drho``, split between the continuity
  equation's rate and the diffusion's, with ``w`` the trapezoidal mean of ``p/rho^2``
  over the change (exact to third order in ``drho``);
- ``shepard``: the compression energy the Shepard filter adds, ``m (e(rho') - e(rho))``.

The pressure-type terms (pressure, walls, hydrostatic) and ``compression`` exchange
energy reversibly: their sum is what the pressure discretisation dissipates (or
makes). What the sum of the terms misses of the measured change is ``residual``
(round-off and the trapezoid's error: a test holds it at that level).
"""

from __future__ import annotations

import numpy as np

FORCE_TERMS = ("pressure", "viscosity", "tensile", "walls")
"""Force terms whose accelerations the force pass keeps apart, in this order."""
MECHANICAL_TERMS = (*FORCE_TERMS, "hydrostatic", "xsph", "shifting")
"""The terms that change the kinetic plus potential energy."""
COMPRESSION_TERMS = ("compression", "density_diffusion", "shepard")
"""The terms that change the compression energy."""
PARTICLE_TERMS = (*MECHANICAL_TERMS, *COMPRESSION_TERMS)
"""The terms each particle books its share of (the run file's ``term`` coordinate,
before ``residual``)."""
TERMS = (*PARTICLE_TERMS, "residual")
"""The run file's ``term`` coordinate."""
TERM_WORK_COMMENT = (
    "cumulative change of the fluid's kinetic, potential and compression energy "
    "sum m (v^2/2 + g z + e(rho)) since gate removal caused by each term of the scheme: "
    "the work of the pressure, viscosity, tensile and wall forces on the velocities; "
    "hydrostatic: the body force's work plus the potential energy gained along the "
    "velocity (zero for plain gravity, the hydrostatic split's pressure otherwise); "
    "xsph, shifting: the potential energy gained by those displacements (and the "
    "kinetic energy of the shifting's velocity correction); compression, "
    "density_diffusion, shepard: the compression energy stored by the continuity "
    "equation's density change, by density diffusion and by the Shepard filter; "
    "residual: the measured change not accounted for"
)


def with_residual(
    term_work: np.ndarray, kinetic: np.ndarray, potential: np.ndarray, compression: np.ndarray
) -> np.ndarray:
    """``term_work`` (shape (len(PARTICLE_TERMS), n_t), J m-1, cumulative from the first
    output) with the ``residual`` row appended: the change of ``kinetic + potential +
    compression`` (J m-1, shape (n_t,)) since the first output minus the sum of the
    terms."""
    term_work = np.asarray(term_work, dtype=float)
    energy = sum(np.asarray(e, dtype=float) for e in (kinetic, potential, compression))
    residual = (energy - energy[:1]) - term_work.sum(axis=0)
    return np.vstack([term_work, residual[None, :]])
