"""Repulsive boundary particles (Monaghan & Kajtar 2009; SCHEME.md 2, "Boundary"):
the paper's wall lines (``wall_model = "repulsive"``) and, under every model, the
gate of a lock exchange.

A boundary particle ``b`` pushes fluid particle ``i`` along ``r_ib``:

    f_ib = (K / beta) * (r_ib / |r_ib|^2) * Wb(|r_ib| / h) * 2 m_b / (m_i + m_b)

(``"inverse-distance"`` form) or with ``r_ib / (|r_ib| (|r_ib| - db))``
(``"gap-corrected"``), ``Wb`` the 1D Wendland quintic. The lines sit ``wall_gap * dp``
outside the outermost particle rows, ``db = dp / beta`` apart.
"""

import numpy as np
import taichi as ti

from ..config import SimulationConfig
from ..kernel_launch import data_oriented
from ..parameters import Parameters
from ..smoothing_kernels import boundary_quintic, wendland_c2_derivative
from .base import TankWalls, WallContext, WallLayout, WallParticles, line_points

INVERSE_DISTANCE = 0
GAP_CORRECTED = 1
FORCE_FORMS = {"inverse-distance": INVERSE_DISTANCE, "gap-corrected": GAP_CORRECTED}


@ti.func
def boundary_force(
    r_ib, r, h, stiffness_over_beta, w0, mass_i, mass_b, spacing, form: ti.template()
):
    """Acceleration of fluid particle ``i`` from boundary particle ``b``, m s-2.

    ``stiffness_over_beta`` is ``K/beta`` (m2 s-2), ``spacing`` the boundary
    spacing ``db`` (m), ``h`` the fluid particle's smoothing length (m).
    """
    mass_factor = 2.0 * mass_b / (mass_i + mass_b)
    distance_factor = 1.0 / (r * r)
    if ti.static(form == GAP_CORRECTED):
        distance_factor = 1.0 / (r * ti.max(r - spacing, 0.01 * spacing))
    return stiffness_over_beta * distance_factor * boundary_quintic(r / h, w0) * mass_factor * r_ib


@data_oriented
class RepulsiveWalls(WallParticles):
    """The repulsive boundary particles of a run: the model's lines and the gate."""

    has_own_particles = False
    MODEL_FIELDS = ("wall_gap",)
    FORCE_FIELDS = (
        "boundary_beta",
        "boundary_stiffness_factor",
        "boundary_kernel_normalisation",
        "boundary_force_form",
    )
    """The fields the force of the repulsive particles (lines or gate) reads."""

    @staticmethod
    def layout(config: SimulationConfig, parameters: Parameters) -> WallLayout:
        """Lines ``wall_gap * dp`` outside the fluid lattice: bed, side walls up to the
        lid (or to ``1.5 H`` for a free surface) and the lid."""
        case = config.case
        dp, db = case.particle_spacing, parameters.boundary_spacing
        offset = (config.scheme.wall_gap - 0.5) * dp
        left, right, bed = -offset, case.tank_length + offset, -offset
        lid = case.tank_depth + offset if case.lid else None
        top = lid if lid is not None else 1.5 * case.tank_depth
        lines = [
            line_points((left, bed), (right, bed), db),
            line_points((left, bed), (left, top), db)[1:],
            line_points((right, bed), (right, top), db)[1:],
        ]
        if lid is not None:
            lines[1] = lines[1][:-1]
            lines[2] = lines[2][:-1]
            lines.append(line_points((left, lid), (right, lid), db))
        return WallLayout(
            TankWalls(left=left, right=right, bed=bed, lid=lid, top=top),
            repulsive_lines=np.concatenate(lines),
            particles=np.zeros((0, 2)),
        )

    def __init__(self, position: np.ndarray, is_gate: np.ndarray, context: WallContext) -> None:
        super().__init__(position, context)
        self._initial = np.asarray(position, dtype=float)
        self._is_gate = np.asarray(is_gate, dtype=bool)
        parameters, scheme = context.parameters, context.config.scheme
        self.stiffness_over_beta = parameters.boundary_stiffness / scheme.boundary_beta
        self.w0 = parameters.boundary_w0
        self.boundary_mass = parameters.boundary_mass
        self.spacing = parameters.boundary_spacing
        self.force_form = FORCE_FORMS[scheme.boundary_force_form]

    def remove_gate(self) -> None:
        self.load(self._initial[~self._is_gate])

    def state(self) -> dict[str, np.ndarray]:
        """The active particles (checkpoint key ``boundary_position``: the gate may be gone)."""
        return {"boundary_position": self.positions()}

    def restore(self, state: dict[str, np.ndarray]) -> None:
        self.load(state["boundary_position"].astype(float))

    @ti.func
    def add_force(self, i, slot, acc):
        x_i, v_i, rho_i = self.fluid.position[i], self.fluid.velocity[i], self.fluid.density[i]
        h_i, c_i = self.fluid.smoothing_length[i], self.fluid.sound_speed[i]
        total = acc
        for k in range(self.listed_count[slot]):
            b = self.listed[slot, k]
            r_ib = x_i - self.particles.position[b]
            r2 = r_ib.dot(r_ib)
            if r2 < 4.0 * h_i * h_i:
                r = ti.sqrt(r2)
                total += boundary_force(
                    r_ib,
                    r,
                    h_i,
                    self.stiffness_over_beta,
                    self.w0,
                    self.fluid.mass[i],
                    self.boundary_mass,
                    self.spacing,
                    self.force_form,
                )
                if ti.static(self.terms.wall_viscosity):
                    grad_w = wendland_c2_derivative(r, h_i) / r * r_ib
                    visc = self.terms.viscosity.pair(c_i, v_i, r_ib, r, rho_i)
                    total -= self.boundary_mass * visc * grad_w
        return total


WALL_MODEL = RepulsiveWalls
