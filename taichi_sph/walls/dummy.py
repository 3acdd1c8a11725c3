"""Dummy wall particles (Adami, Hu & Adams 2012, their eq. 27 with a fixed wall
``a_w = 0``): ``wall_model = "dummy"``.

Fixed layers of particles continue the fluid lattice outside the wall planes
``x = 0, L``, ``z = 0`` (and ``z = H`` under a lid), as many as the kernel support
needs. Wall particle ``w`` takes the pressure the fluid around it implies,

    p_w = sum_f (p_f + rho_f g (z_f - z_w)) W_wf / sum_f W_wf,

and enters the continuity and pressure sums of fluid particle ``i`` as a particle of
``i``'s phase at rest (``v_w = 0``) with mass ``m_w = rho0_i dp^2`` (with
``balanced_start``: ``rho_w dp^2``, and ``rho_i dp^2`` in the continuity sum) and
density ``rho_w = rho0_i (1 + p_w/B)^(1/gamma)``, so a particle beside a wall sees a whole
kernel and feels the full pressure gradient along the wall (free slip: no viscosity
or XSPH with walls unless ``boundary_viscosity``). A wall pushes but never pulls, and
at least as hard as a pair at ``wall_pressure_floor``.

``p_w``, the pressure the momentum sums see there and ``1/rho_w`` for each phase (the
fluid particles' rest densities are their phases') are computed once a step for each
wall particle with fluid particles within reach, before the force pass, over its own
list of them (built with the fluid's lists, in the grid walk's order, so the sum is
the walk's); the pair sums over a fluid particle's list are branch-free, in blocks of
``neighbour_grid.PAIR_LANES``.
"""

from __future__ import annotations

import math

import numpy as np
import taichi as ti

from ..config import SimulationConfig
from ..continuity import density_rate
from ..kernel_launch import data_oriented
from ..neighbour_grid import PAIR_LOOP_BLOCK, pair_lanes
from ..parameters import SMOOTHING_LENGTH_HEADROOM, Parameters
from ..runtime import serial_loops
from ..smoothing_kernels import wendland_c2, wendland_c2_pair
from .base import TankWalls, WallContext, WallLayout, WallParticles

FLUID_LIST_ROOM = 1.0
"""Room in a wall particle's list of fluid particles, as a multiple of the particles a
uniform lattice puts in a disc of the widest list reach: the fluid lies on one side of
a wall, so about twice what the lattice puts on that side."""


@ti.func
def dummy_pressure_weights(p_f, rho_f, gravity, height_above_wall, w):
    """Fluid particle ``f``'s share of the numerator and denominator of ``p_w``:
    ``(p_f + rho_f g (z_f - z_w)) W_wf`` (Pa m-2) and ``W_wf`` (m-2)."""
    return (p_f + rho_f * gravity * height_above_wall) * w, w


def dummy_wall_layers(config: SimulationConfig) -> int:
    """Layers of dummy particles that cover the kernel support ``2 h`` for every
    ``h`` the neighbour cells allow (``h <= headroom * eta * dp``)."""
    return math.ceil(2.0 * SMOOTHING_LENGTH_HEADROOM * config.scheme.smoothing_length_factor)


def dummy_wall_particles(config: SimulationConfig, layers: int) -> np.ndarray:
    """Lattice sites within ``layers`` spacings outside the tank's walls, m.

    The side walls rise to the lid (closing the corners), or to ``1.5 H`` for a
    free surface.
    """
    case = config.case
    dp, nx, nz = case.particle_spacing, case.nx, case.nz
    top_rows = nz + layers if case.lid else math.ceil(1.5 * nz)
    i, k = np.meshgrid(np.arange(-layers, nx + layers), np.arange(-layers, top_rows))
    i, k = i.ravel(), k.ravel()
    outside = (i < 0) | (i >= nx) | (k < 0) | (k >= nz if case.lid else False)
    return np.stack([(i[outside] + 0.5) * dp, (k[outside] + 0.5) * dp], axis=1)


@data_oriented
class DummyWalls(WallParticles):
    """Dummy wall particles and the pressure extrapolated onto them from the fluid."""

    joins_continuity = True
    MODEL_FIELDS = ("wall_pressure_floor",)

    @staticmethod
    def layout(config: SimulationConfig, parameters: Parameters) -> WallLayout:
        """Wall planes half a spacing outside the outermost rows, and the dummy layers."""
        case = config.case
        lid = case.tank_depth if case.lid else None
        return WallLayout(
            TankWalls(
                left=0.0,
                right=case.tank_length,
                bed=0.0,
                lid=lid,
                top=lid if lid is not None else 1.5 * case.tank_depth,
            ),
            repulsive_lines=np.zeros((0, 2)),
            particles=dummy_wall_particles(config, dummy_wall_layers(config)),
        )

    def __init__(self, position: np.ndarray, context: WallContext) -> None:
        super().__init__(position, context)
        self.neighbourhood = context.neighbourhood
        self.real = context.real
        self.pressure = ti.field(context.real, max(len(position), 1))
        """Pressure extrapolated onto each wall particle (cell order), Pa."""
        self.particle_spacing = context.parameters.particle_spacing
        self.smoothing_length = context.parameters.smoothing_length
        self.gravity = context.config.case.gravity
        self.pressure_floor = context.parameters.wall_pressure_floor
        """The least pressure the walls push with, as the momentum sums see it, Pa."""
        case = context.config.case
        self.phase_rest_density = (case.density_light, case.density_heavy)
        """Rest density of each phase (``ParticleKind`` order), kg m-3."""
        self.seen_pressure = ti.field(context.real, max(len(position), 1))
        """``p_w`` as the momentum sums see it at the wall particle's height, Pa."""
        self.phase_volume = ti.field(context.real, (max(len(position), 1), 2))
        """``1 / rho_w`` for a fluid particle of each phase, m3 kg-1."""
        dp = self.particle_spacing
        widest = context.neighbourhood.widest_list_reach / dp
        self.fluid_room = math.ceil(FLUID_LIST_ROOM * math.pi * widest**2)
        """Entries a wall particle's list of fluid particles has room for."""
        self.fluid_listed = ti.field(ti.i32, (max(len(position), 1), self.fluid_room + 1))
        """Wall particle ``w``'s fluid particles within reach where the fluid's lists were
        built: ``fluid_listed[w, 0 .. fluid_count[w] - 1]``, ascending (the grid walk's
        order), then a spare entry (:meth:`list_fluid`)."""
        self.fluid_count = ti.field(ti.i32, max(len(position), 1))
        self.cell_volumes = context.config.scheme.balanced_start
        """Wall particles carry the volume ``dp^2`` of their lattice cell: ``m_w = rho_w
        dp^2`` in the momentum sum, ``rho_i dp^2`` in the continuity sum (else
        ``m_w = rho0_i dp^2``)."""

    def pressures(self) -> np.ndarray:
        """The extrapolated pressure of each wall particle, in :meth:`positions` order, Pa."""
        return self.pressure.to_numpy()[: self.n]

    @ti.func
    def list_fluid(self, reach, short, mark):
        # Until the lists fall due a fluid particle stays within its drift of where the
        # lists were built, and every support plus that drift is within the list radius
        # (mark_near_walls in the solver): the fluid particles within reach of w there
        # are all that can enter its support.
        ti.loop_config(serialize=ti.static(serial_loops()), block_dim=PAIR_LOOP_BLOCK)
        for w in range(self.particles.n):
            found = self.neighbourhood.grid.list_near(
                self.neighbourhood.lists.position,
                self.particles.position[w],
                reach,
                self.fluid_listed,
                w,
                self.fluid_room,
            )
            self.fluid_count[w] = ti.min(found, self.fluid_room)
            if found > self.fluid_room:
                short[None] = mark

    @ti.func
    def prepare_pass(self, live):
        # Adami et al. (2012) eq. 27: p_w from the fluid particles within reach, and what
        # the momentum sums read of w, once for all its pairs. A wall particle with no
        # fluid particle listed has none within its support until the lists fall due
        # (and is in no fluid particle's list): its p_w is 0, as the search would find,
        # and no pair reads the rest.
        ti.loop_config(serialize=ti.static(serial_loops()), block_dim=PAIR_LOOP_BLOCK)
        for w in range(self.particles.n * live):
            p_w = 0.0
            if self.fluid_count[w] > 0:
                x_w = self.particles.position[w]
                p_w = self._extrapolated_pressure(w, x_w)
                self.seen_pressure[w] = self.terms.momentum_pressure.seen(p_w, x_w.y)
                for k in ti.static(range(2)):
                    rest = self.phase_rest_density[k]
                    self.phase_volume[w, k] = 1.0 / self.terms.eos.density(p_w, rest)
            self.pressure[w] = p_w

    @ti.func
    def _extrapolated_pressure(self, w, x_w):
        # p_w of wall particle w at x_w (eq. 27) over its list, Pa: 0 with no fluid
        # particle within the support.
        numerator, denominator = 0.0, 0.0
        for k in range(self.fluid_count[w]):
            f = self.fluid_listed[w, k]
            r_wf = x_w - self.fluid.position[f]
            h = self.terms.pair_smoothing_length.of(
                self.smoothing_length, self.fluid.smoothing_length[f]
            )
            r2 = r_wf.dot(r_wf)
            if r2 < 4.0 * h * h:
                r = ti.sqrt(r2)
                num, den = dummy_pressure_weights(
                    self.fluid.pressure[f],
                    self.fluid.density[f],
                    self.gravity,
                    -r_wf.y,
                    wendland_c2(r, h),
                )
                numerator += num
                denominator += den
        p_w = 0.0
        if denominator > 0.0:
            p_w = numerator / denominator
        return p_w

    @ti.func
    def add_force(self, i, slot, acc):
        # Pressure (and, if set, viscous) force of the listed dummy particles on i: the
        # list in blocks of `lanes` entries, those past its end or beyond the support
        # masked by a select, each lane's sum added up after the list
        # (neighbour_grid.PAIR_LANES).
        x_i, v_i, rho_i = self.fluid.position[i], self.fluid.velocity[i], self.fluid.density[i]
        rest_i, h_i = self.fluid.rest_density[i], self.fluid.smoothing_length[i]
        phase_i, volume_i, c_i = self.fluid.phase[i], 1.0 / rho_i, self.fluid.sound_speed[i]
        seen_i = self.terms.momentum_pressure.seen(self.fluid.pressure[i], x_i.y)
        cell = self.particle_spacing * self.particle_spacing
        rest_cell_mass = rest_i * cell
        inv_h = 1.0 / self.terms.pair_smoothing_length.of(h_i, self.smoothing_length)
        lanes = ti.static(pair_lanes())
        count = self.listed_count[slot]
        acc_x, acc_y = ti.Vector.zero(self.real, lanes), ti.Vector.zero(self.real, lanes)
        for block in range((count + lanes - 1) // lanes):
            for lane in range(lanes):
                k = block * lanes + lane
                w, r_iw, r, inside, f = self._listed_pair(slot, k, count, x_i, inv_h)
                volume_w = self.phase_volume[w, phase_i]
                mass_w = rest_cell_mass
                if ti.static(self.cell_volumes):
                    mass_w = cell / volume_w
                # a wall pushes but never pulls (choice): under a lid the pressure
                # fluctuates about zero and a negative pair term would draw i in;
                # it pushes at least as a pair at the floor pressure would
                floor = 0.0
                if ti.static(self.pressure_floor > 0.0):
                    floor = self.terms.pressure_form.pair(
                        self.pressure_floor, volume_i, self.pressure_floor, volume_w
                    )
                term = ti.max(
                    self.terms.pressure_form.pair(
                        seen_i, volume_i, self.seen_pressure[w], volume_w
                    ),
                    floor,
                )
                if ti.static(self.terms.wall_viscosity):
                    term += self.terms.viscosity.pair(c_i, v_i, r_iw, r, rho_i)
                pair = ti.select(inside, (mass_w * term * f) * r_iw, 0.0)
                acc_x[lane] -= pair.x
                acc_y[lane] -= pair.y
        return acc + ti.Vector([acc_x.sum(), acc_y.sum()])

    @ti.func
    def _listed_pair(self, slot, k, count, x_i, inv_h):
        # Entry k of slot's list of count (k may lie past its end, in the last block): the
        # wall particle w, r_iw, |r_iw|, whether the pair counts (listed and within the
        # support 2 h, inv_h = 1/h) and F, grad_i W_iw = F r_iw.
        w = self.listed[slot, k]
        r_iw = x_i - self.particles.position[w]
        r = r_iw.norm()
        inside = (r * inv_h < 2.0) & (k < count)
        _, f = wendland_c2_pair(r, inv_h)
        return w, r_iw, r, inside, f

    @ti.func
    def add_density_rate(self, i, slot, rate, concentration_gradient):
        # Continuity with the walls at rest, sum_w m_w v_i . grad W_iw, and the walls'
        # share of the concentration gradient, sum_w V_w grad W_iw (in lanes, as
        # add_force).
        x_i, v_i = self.fluid.position[i], self.fluid.velocity[i]
        h_i = self.fluid.smoothing_length[i]
        cell = self.particle_spacing * self.particle_spacing
        mass_w = self.fluid.rest_density[i] * cell
        if ti.static(self.cell_volumes):
            mass_w = self.fluid.density[i] * cell
        inv_h = 1.0 / self.terms.pair_smoothing_length.of(h_i, self.smoothing_length)
        lanes = ti.static(pair_lanes())
        count = self.listed_count[slot]
        grad_x, grad_y = ti.Vector.zero(self.real, lanes), ti.Vector.zero(self.real, lanes)
        for block in range((count + lanes - 1) // lanes):
            for lane in range(lanes):
                k = block * lanes + lane
                _w, r_iw, _r, inside, f = self._listed_pair(slot, k, count, x_i, inv_h)
                grad_w = ti.select(inside, f * r_iw, 0.0)
                grad_x[lane] += grad_w.x
                grad_y[lane] += grad_w.y
        # sum_w m_w v_i . grad W_iw = m_w v_i . sum_w grad W_iw (one mass for all w)
        grad_sum = ti.Vector([grad_x.sum(), grad_y.sum()])
        wall_rate = density_rate(mass_w, v_i, grad_sum)
        grad_c = ti.Vector([0.0, 0.0])
        if ti.static(self.terms.shifting.active):
            grad_c = cell * grad_sum
        return rate + wall_rate, concentration_gradient + grad_c


WALL_MODEL = DummyWalls
