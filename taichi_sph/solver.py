"""The two-phase WCSPH solver: one ``@ti.data_oriented`` object owning its fields.

The solver does no file I/O, printing or plotting: it exposes :meth:`Solver.step`,
:meth:`Solver.settle`, :meth:`Solver.remove_gate`, :meth:`Solver.advance_to`
and :meth:`Solver.snapshot` (numpy arrays out). Equation names refer to
``shared/SCHEME.md`` section 2.

One step (Kajtar & Monaghan 2008, with ``v^`` the XSPH-corrected velocity)::

    x   += dt/2 v^n                ; rho += dt/2 D^n ; h *= 1 - dt/4 D^n/rho^n
    F    = forces(x^{n+1/2}, rho^{n+1/2}, v^n)           (neighbour pass 1)
    v   += dt F                    ; x += dt/2 v^{n+1}
    D, xi = density rate and XSPH at (x, v^{n+1})         (neighbour pass 2)
    x   += dt/2 eps xi             ; rho += dt/2 D^{n+1} ; h /= 1 + dt/4 D^{n+1}/rho^{n+1}

*(choice)* Viscosity at the half step uses ``v^n``, the only velocity defined
there; the XSPH shift ``dt/2 eps xi`` of the second half drift is applied after
pass 2, so ``D^{n+1}`` is evaluated before that small shift.
"""

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import taichi as ti

from . import runtime
from .config import SimulationConfig
from .equation_of_state import density_from_pressure, density_jump, pressure, sound_speed
from .initial_conditions import (
    SMOOTHING_LENGTH_HEADROOM,
    InitialState,
    Phase,
    Walls,
    build_initial_state,
)
from .momentum import (
    MAX_SHIFT,
    PRESSURE_GRADIENTS,
    artificial_viscosity,
    density_diffusion,
    density_rate,
    particle_shift,
    pressure_term,
    shepard_weights,
    signal_velocity,
    tensile_coefficient,
    tensile_term,
    xsph_correction,
)
from .neighbour_grid import PAIR_LOOP_BLOCK, NeighbourGrid, NeighbourList
from .particles import BoundaryParticles, FluidParticles, WallParticles
from .smoothing_kernels import boundary_w0, wendland_c2, wendland_c2_derivative, wendland_c2_pair
from .time_integration import (
    courant_time_step,
    force_time_step,
    full_step_smoothing_length,
    half_step_smoothing_length,
    settling_damping,
)
from .wall_boundary import FORCE_FORMS, boundary_force, dummy_pressure_weights

ROWS_PER_SUPPORT = 1
COLUMNS_PER_SUPPORT = 2
"""Neighbour cells are as tall as the support ``2 h0`` and half as wide (measured
at 500 x 50: finer rows were slower, despite fewer candidates)."""
LIST_SKIN = 0.1
"""Neighbour lists reach this many particle spacings beyond the widest pair support
on each side; they are rebuilt (and the particles re-sorted) once particles may have
moved that far. A wider skin rebuilds less often but sums more pairs that fall
outside their support (which add exactly zero)."""
LIST_ROOM = 2.0
"""Room in each neighbour list, as a multiple of the particles a uniform lattice puts
within the list radius at the largest allowed smoothing length."""
SEARCH_MARGIN = 1.0e-4
"""Relative widening of the neighbour search radius, against round-off in cell indices."""


class SimulationError(RuntimeError):
    """The run went unstable; ``reason`` says how, where and which particles.

    ``quantity`` names what failed (``"nonfinite"``, ``"outside"``, ``"density"``,
    ``"smoothing_length"``, ``"time_step"``, ``"neighbours"``) and ``particles`` the offending
    particles by their initial index, worst first.
    """

    def __init__(self, reason: str, quantity: str = "", particles: tuple[int, ...] = ()) -> None:
        super().__init__(reason)
        self.reason = reason
        self.quantity = quantity
        self.particles = particles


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
    phase: np.ndarray
    boundary_x: np.ndarray
    boundary_z: np.ndarray


@ti.data_oriented
class Solver:
    """WCSPH model of one case, built from a :class:`SimulationConfig`.

    Creating a solver initialises Taichi for ``config.runtime`` (restarting it,
    and freeing older solvers' fields, if the runtime settings differ).
    """

    def __init__(self, config: SimulationConfig, state: InitialState | None = None) -> None:
        runtime.init(config.runtime)
        self.config = config
        case, scheme = config.case, config.scheme
        self.state = state if state is not None else build_initial_state(config)
        real = runtime.real_type(config.runtime.precision)
        self.walls: Walls = self.state.walls
        self.has_lid = self.walls.lid is not None
        self.lid_height = self.walls.lid if self.walls.lid is not None else 0.0

        dp = case.particle_spacing
        h0 = scheme.smoothing_length_factor * dp
        self.particle_spacing = dp
        self.smoothing_length_factor = scheme.smoothing_length_factor
        self.initial_smoothing_length = h0
        self.max_smoothing_length = h0 * SMOOTHING_LENGTH_HEADROOM
        self.reference_pressure = self.state.reference_pressure
        self.gamma = scheme.eos_exponent
        self.gravity = case.gravity
        self.alpha = (
            scheme.alpha
            if scheme.alpha is not None
            else 8.0 * case.kinematic_viscosity / (h0 * self.state.sound_speed)
        )
        self.xsph_eps = scheme.xsph_eps
        self.boundary_stiffness = scheme.boundary_stiffness_factor * case.gravity * case.tank_depth
        self.stiffness_over_beta = self.boundary_stiffness / scheme.boundary_beta
        self.boundary_w0 = boundary_w0(scheme.boundary_kernel_normalisation)
        self.boundary_spacing = dp / scheme.boundary_beta
        self.boundary_mass = self.state.boundary_mass
        self.force_form = FORCE_FORMS[scheme.boundary_force_form]
        self.mean_pair_h = scheme.pair_smoothing_length == "mean"
        self.use_tensile = scheme.tensile_correction
        self.tensile_coefficient = scheme.tensile_coefficient
        self.tensile_exponent = scheme.tensile_exponent
        self.relative_signal = scheme.signal_velocity_relative
        self.use_boundary_viscosity = scheme.boundary_viscosity
        self.courant_factor = scheme.courant_factor
        self.force_factor = scheme.force_time_step_factor or 0.0
        self.max_density_deviation = scheme.max_density_deviation
        self.dummy_walls = scheme.wall_model == "dummy"
        self.density_diffusion = scheme.density_diffusion
        self.shifting = scheme.particle_shifting
        self.pressure_gradient = PRESSURE_GRADIENTS[scheme.pressure_gradient]
        self.background_pressure = (
            scheme.background_pressure * case.density_heavy * case.gravity * case.tank_depth
        )
        self.hydrostatic_split = scheme.hydrostatic_split
        self.split_density = case.density_light
        self.split_top = case.tank_depth

        n = len(self.state.position)
        self.n_fluid = n
        self.fluid = FluidParticles(n, real)
        self.boundary = BoundaryParticles(len(self.state.boundary_position), real)
        self.wall = WallParticles(len(self.state.wall_position), real)
        cell = 2.0 * self.max_smoothing_length
        walls = self.walls
        walls_and_dummies = np.vstack(
            [[walls.left, walls.bed], [walls.right, walls.top], self.state.wall_position]
        )
        low = walls_and_dummies.min(axis=0) - cell
        high = walls_and_dummies.max(axis=0) + cell
        origin, extent = tuple(low), tuple(high - low)
        width, height = 2.0 * h0 / COLUMNS_PER_SUPPORT, 2.0 * h0 / ROWS_PER_SUPPORT
        self.grid = NeighbourGrid(origin, extent, width, height, n)
        self.boundary_grid = NeighbourGrid(
            origin, extent, width, height, len(self.state.boundary_position)
        )
        self.wall_grid = NeighbourGrid(origin, extent, width, height, self.wall.n)
        self.list_skin = LIST_SKIN * dp
        self.list_radius = 0.0
        """Radius of the neighbour lists at their last build, m."""
        widest = 2.0 * (self.max_smoothing_length + self.list_skin) / dp
        self.neighbours = NeighbourList(n, math.ceil(LIST_ROOM * math.pi * widest**2))

        self._time_step_field = ti.field(real, ())
        self._nonfinite = ti.field(ti.i32, ())
        self._outside = ti.field(ti.i32, ())
        self._worst_density = ti.field(real, ())
        self._worst_particle = ti.field(ti.i32, ())
        self._largest_h = ti.field(real, ())
        self._support_h = ti.field(real, ())

        self.time = 0.0
        """Simulated time since gate removal, s (settling steps are not timed)."""
        self.step_count = 0
        """Steps taken, settling included (sets the Shepard schedule)."""
        self.gate_removed = False
        self.settled_steps = 0
        """Damped settling steps taken (sets the damping schedule)."""

        initial = self.state
        self.fluid.load(
            position=initial.position,
            velocity=np.zeros_like(initial.position),
            transport_velocity=np.zeros_like(initial.position),
            acceleration=np.zeros_like(initial.position),
            density=initial.density,
            rest_density=initial.rest_density,
            density_rate=np.zeros(n),
            smoothing_length=initial.smoothing_length,
            mass=initial.mass,
            phase=initial.phase.astype(np.int32),
            particle_id=np.arange(n, dtype=np.int32),
        )
        self._load_boundary(initial.boundary_position)
        self._load_walls(initial.wall_position)
        self._support_h[None] = max(h0, float(initial.smoothing_length.max()))
        self._sort_fluid()
        self._density_rate_and_xsph()
        self._set_transport_velocity()
        self._compute_time_step()

    # ------------------------------------------------------------------ setup
    def _load_boundary(self, position: np.ndarray) -> None:
        self.boundary.load(position)
        self.boundary_grid.sort(self.boundary.position, self.boundary.n)
        self.boundary.reorder(self.boundary_grid.order, self.boundary.n)
        self.boundary_grid.sort(self.boundary.position, self.boundary.n)

    def _load_walls(self, position: np.ndarray) -> None:
        self.wall.load(position, np.arange(self.wall.n))
        self.wall_grid.sort(self.wall.position, self.wall.n)
        self.wall.load(position, self.wall_grid.order.to_numpy()[: self.wall.n])
        self.wall_grid.sort(self.wall.position, self.wall.n)

    def _sort_fluid(self) -> None:
        """Sort the particles into their cells, list every particle's neighbours and
        evaluate the equation of state in the new order."""
        if self._support_h[None] > self.max_smoothing_length:
            self.check_health()  # the run has gone unstable: name the cause, not the lists
        self.grid.sort(self.fluid.position, self.n_fluid)
        self.fluid.reorder(self.grid.order)
        self._clear_displacement()
        self.list_radius = 2.0 * ((1.0 + SEARCH_MARGIN) * self._support_h[None] + self.list_skin)
        self.neighbours.build(self.grid, self.fluid.position, self.list_radius)
        self._check_neighbour_room()
        self._update_pressure()  # the per-particle factors, in the new slot order

    def _check_neighbour_room(self) -> None:
        most, room = int(self.neighbours.most[None]), self.neighbours.capacity
        if most > room:
            counts = np.zeros(self.n_fluid, dtype=np.int64)
            counts[self.fluid.particle_id.to_numpy()] = self.neighbours.count.to_numpy()
            raise self._failure(
                f"{most} particles within {self.list_radius:.3g} m of one particle (the "
                f"neighbour lists have room for {room}: the particles have clustered)",
                "neighbours",
                counts,
                counts > room,
            )

    def _refresh_neighbours(self) -> None:
        """Re-sort and re-list once a pair within its support might be missing from the
        lists: when the widest support plus twice the drift since the sort outgrow the
        list radius (two particles may each have moved by the drift)."""
        support = 2.0 * (1.0 + SEARCH_MARGIN) * self._support_h[None]
        if support + 2.0 * self.grid.drift[None] > self.list_radius:
            self._sort_fluid()

    @ti.func
    def _search_radius(self):
        # Every pair support 2 h_ij (h_ij <= the largest h), plus the farthest any
        # particle moved since the sort, plus a round-off margin (m).
        return self._wall_search_radius() + self.grid.drift[None]

    @ti.func
    def _wall_search_radius(self):
        # The fixed wall particles around a fluid particle's current position (m).
        return 2.0 * (1.0 + SEARCH_MARGIN) * self._support_h[None]

    # ---------------------------------------------------------------- physics
    @ti.func
    def _pair_h(self, h_i, h_j):
        h = 0.0
        if ti.static(self.mean_pair_h):  # noqa: SIM108 (a compile-time branch)
            h = 0.5 * (h_i + h_j)
        else:
            h = ti.max(h_i, h_j)
        return h

    @ti.func
    def _equation_of_state(self, i):
        # Tait EOS per phase, one common B (SCHEME.md "Equation of state"), and the
        # per-particle factors of the pair terms.
        rho, rest = self.fluid.density[i], self.fluid.rest_density[i]
        p = pressure(rho, rest, self.reference_pressure, self.gamma)
        self.fluid.pressure[i] = p
        self.fluid.sound_speed[i] = sound_speed(rho, rest, self.reference_pressure, self.gamma)
        self.fluid.specific_volume[i] = 1.0 / rho
        self.fluid.tensile_stress[i] = tensile_coefficient(p, rho, self.tensile_coefficient)

    @ti.kernel
    def _update_pressure(self):
        for i in range(self.n_fluid):
            self._equation_of_state(i)

    @ti.kernel
    def _wall_pressure(self):
        # Dummy wall pressure extrapolated from the fluid (Adami et al. 2012, eq. 27).
        ti.loop_config(block_dim=PAIR_LOOP_BLOCK)
        for w in range(self.wall.n):
            x_w = self.wall.position[w]
            numerator, denominator = 0.0, 0.0
            radius = self._search_radius()
            first_row, last_row = self.grid.rows_within(x_w, radius)
            for row in range(first_row, last_row + 1):
                first, end = self.grid.slots_within(x_w, radius, row)
                for f in range(first, end):
                    r_wf = x_w - self.fluid.position[f]
                    h = self._pair_h(self.initial_smoothing_length, self.fluid.smoothing_length[f])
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
            self.wall.pressure[w] = p_w

    @ti.kernel
    def _forces(self):
        # Momentum equation: pressure, artificial viscosity, tensile term, walls, gravity.
        ti.loop_config(block_dim=PAIR_LOOP_BLOCK)
        for i in range(self.n_fluid):
            x_i, v_i, rho_i = self.fluid.position[i], self.fluid.velocity[i], self.fluid.density[i]
            p_i = self._momentum_pressure(self.fluid.pressure[i], x_i.y)
            volume_i, tensile_i = self.fluid.specific_volume[i], self.fluid.tensile_stress[i]
            h_i, c_i = self.fluid.smoothing_length[i], self.fluid.sound_speed[i]
            acc = ti.Vector([0.0, -self.gravity])
            if ti.static(self.hydrostatic_split):
                # -grad p / rho - g z^ = -grad(p - p1) / rho - g (1 - rho1 / rho) z^, with
                # p1 = rho1 g (H - z): the momentum equation rewritten, not approximated
                acc.y += self.gravity * self.split_density / rho_i
            for k in range(self.neighbours.count[i]):
                j = self.neighbours.neighbours[i, k]
                r_ij = x_i - self.fluid.position[j]
                inv_h = 1.0 / self._pair_h(h_i, self.fluid.smoothing_length[j])
                r = r_ij.norm()
                if not r * inv_h < 2.0:  # outside the support (or not finite)
                    continue
                w, f = wendland_c2_pair(r, inv_h)
                v_ij = v_i - self.fluid.velocity[j]
                term = pressure_term(
                    p_i,
                    volume_i,
                    self._momentum_pressure(self.fluid.pressure[j], x_i.y - r_ij.y),
                    self.fluid.specific_volume[j],
                    self.pressure_gradient,
                )
                v_sig = signal_velocity(
                    c_i, self.fluid.sound_speed[j], v_ij, r_ij, r, self.relative_signal
                )
                term += artificial_viscosity(
                    self.alpha, v_sig, v_ij, r_ij, r, 0.5 * (rho_i + self.fluid.density[j])
                )
                if ti.static(self.use_tensile):
                    tensile_j = self.fluid.tensile_stress[j]
                    if tensile_i + tensile_j > 0.0:
                        w_dp, _ = wendland_c2_pair(self.particle_spacing, inv_h)
                        term += tensile_term(tensile_i, tensile_j, w / w_dp, self.tensile_exponent)
                acc -= (self.fluid.mass[j] * term * f) * r_ij
            radius = self._wall_search_radius()
            first_row, last_row = self.boundary_grid.rows_within(x_i, radius)
            for row in range(first_row, last_row + 1):
                first_b, end_b = self.boundary_grid.slots_within(x_i, radius, row)
                for b in range(first_b, end_b):
                    r_ib = x_i - self.boundary.position[b]
                    r2 = r_ib.dot(r_ib)
                    if r2 < 4.0 * h_i * h_i:
                        r = ti.sqrt(r2)
                        acc += boundary_force(
                            r_ib,
                            r,
                            h_i,
                            self.stiffness_over_beta,
                            self.boundary_w0,
                            self.fluid.mass[i],
                            self.boundary_mass,
                            self.boundary_spacing,
                            self.force_form,
                        )
                        if ti.static(self.use_boundary_viscosity):
                            grad_w = wendland_c2_derivative(r, h_i) / r * r_ib
                            visc = artificial_viscosity(self.alpha, c_i, v_i, r_ib, r, rho_i)
                            acc -= self.boundary_mass * visc * grad_w
                if ti.static(self.dummy_walls):
                    acc += self._dummy_wall_force(i, radius, row)
            self.fluid.acceleration[i] = acc

    @ti.func
    def _momentum_pressure(self, p, z):
        # The pressure the momentum pair sums see at height z (Pa): the background
        # pressure added and, if split, the light fluid's hydrostatic pressure removed.
        value = p + self.background_pressure
        if ti.static(self.hydrostatic_split):
            value -= self.split_density * self.gravity * (self.split_top - z)
        return value

    @ti.func
    def _dummy_wall_force(self, i, radius, row):
        # Pressure (and, if set, viscous) force of the dummy walls of one grid row on i.
        x_i, v_i, rho_i, p_i = (
            self.fluid.position[i],
            self.fluid.velocity[i],
            self.fluid.density[i],
            self.fluid.pressure[i],
        )
        rest_i, h_i = self.fluid.rest_density[i], self.fluid.smoothing_length[i]
        mass_w = rest_i * self.particle_spacing * self.particle_spacing
        acc = ti.Vector([0.0, 0.0])
        h = self._pair_h(h_i, self.initial_smoothing_length)
        first, end = self.wall_grid.slots_within(x_i, radius, row)
        for w in range(first, end):
            r_iw = x_i - self.wall.position[w]
            r2 = r_iw.dot(r_iw)
            if r2 < 4.0 * h * h:
                r = ti.sqrt(r2)
                grad_w = wendland_c2_derivative(r, h) / r * r_iw
                p_w = self.wall.pressure[w]
                rho_w = density_from_pressure(p_w, rest_i, self.reference_pressure, self.gamma)
                # a wall pushes but never pulls (choice): under a lid the pressure
                # fluctuates about zero and a negative pair term would draw i in
                term = ti.max(
                    pressure_term(
                        self._momentum_pressure(p_i, x_i.y),
                        1.0 / rho_i,
                        self._momentum_pressure(p_w, x_i.y - r_iw.y),
                        1.0 / rho_w,
                        self.pressure_gradient,
                    ),
                    0.0,
                )
                if ti.static(self.use_boundary_viscosity):
                    c_i = self.fluid.sound_speed[i]
                    term += artificial_viscosity(self.alpha, c_i, v_i, r_iw, r, rho_i)
                acc -= mass_w * term * grad_w
        return acc

    @ti.func
    def _dummy_wall_density_rate(self, i, radius, row):
        # Continuity with the walls at rest, sum_w m_w v_i . grad W_iw, and the walls'
        # share of the concentration gradient, sum_w V_w grad W_iw.
        x_i, v_i = self.fluid.position[i], self.fluid.velocity[i]
        h_i = self.fluid.smoothing_length[i]
        mass_w = self.fluid.rest_density[i] * self.particle_spacing * self.particle_spacing
        rate = 0.0
        grad_c = ti.Vector([0.0, 0.0])
        h = self._pair_h(h_i, self.initial_smoothing_length)
        first, end = self.wall_grid.slots_within(x_i, radius, row)
        for w in range(first, end):
            r_iw = x_i - self.wall.position[w]
            r2 = r_iw.dot(r_iw)
            if r2 < 4.0 * h * h:
                r = ti.sqrt(r2)
                grad_w = wendland_c2_derivative(r, h) / r * r_iw
                rate += density_rate(mass_w, v_i, grad_w)
                if ti.static(self.shifting > 0.0):
                    grad_c += self.particle_spacing * self.particle_spacing * grad_w
        return rate, grad_c

    @ti.func
    def _hydrostatic_density_jump(self, rho_i, p_i, rho_j, height_above_j):
        # rho^H_j - rho_i: the Tait density of i's phase under the hydrostatic pressure
        # p_i + rho_bar g (z_i - z_j), less rho_i (second order in z_i - z_j)
        dp = 0.5 * (rho_i + rho_j) * self.gravity * height_above_j
        return density_jump(rho_i, p_i, self.reference_pressure, self.gamma, dp)

    @ti.kernel
    def _density_rate_and_xsph(self):
        # Continuity D_i and the XSPH sum xi_i, over fluid neighbours of both phases.
        ti.loop_config(block_dim=PAIR_LOOP_BLOCK)
        for i in range(self.n_fluid):
            x_i, v_i, rho_i, h_i = (
                self.fluid.position[i],
                self.fluid.velocity[i],
                self.fluid.density[i],
                self.fluid.smoothing_length[i],
            )
            rate = 0.0
            xsph = ti.Vector([0.0, 0.0])
            grad_c = ti.Vector([0.0, 0.0])
            phase_i, rest_i = self.fluid.phase[i], self.fluid.rest_density[i]
            c0_i = ti.sqrt(self.gamma * self.reference_pressure / rest_i)
            p_i = 0.0
            if ti.static(self.density_diffusion > 0.0):
                p_i = pressure(rho_i, rest_i, self.reference_pressure, self.gamma)
            for k in range(self.neighbours.count[i]):
                j = self.neighbours.neighbours[i, k]
                r_ij = x_i - self.fluid.position[j]
                h_ij = self._pair_h(h_i, self.fluid.smoothing_length[j])
                r = r_ij.norm()
                if not r < 2.0 * h_ij:  # outside the support (or not finite)
                    continue
                w, f = wendland_c2_pair(r, 1.0 / h_ij)
                grad_w = f * r_ij
                v_j = self.fluid.velocity[j]
                rate += density_rate(self.fluid.mass[j], v_i - v_j, grad_w)
                if ti.static(self.shifting > 0.0):
                    grad_c += self.fluid.mass[j] / self.fluid.density[j] * grad_w
                xsph += xsph_correction(
                    self.fluid.mass[j], rho_i, self.fluid.density[j], v_i, v_j, w
                )
                if ti.static(self.density_diffusion > 0.0):  # noqa: SIM102 (compile-time)
                    if self.fluid.phase[j] == phase_i:
                        rate += density_diffusion(
                            self.density_diffusion,
                            h_ij,
                            c0_i,
                            rho_i,
                            self.fluid.density[j],
                            self._hydrostatic_density_jump(
                                rho_i, p_i, self.fluid.density[j], r_ij.y
                            ),
                            self.fluid.mass[j] / self.fluid.density[j],
                            f,
                        )
            if ti.static(self.dummy_walls):
                radius = self._wall_search_radius()
                first_row, last_row = self.wall_grid.rows_within(x_i, radius)
                for row in range(first_row, last_row + 1):
                    wall_rate, wall_grad_c = self._dummy_wall_density_rate(i, radius, row)
                    rate += wall_rate
                    grad_c += wall_grad_c
            self.fluid.density_rate[i] = rate
            if ti.static(self.shifting > 0.0):
                self.fluid.concentration_gradient[i] = grad_c
            self.fluid.transport_velocity[i] = xsph  # the XSPH sum; made a velocity by _finish

    @ti.kernel
    def _shepard_reinitialise(self):
        # Shepard filter over same-phase neighbours only, i included (SCHEME.md "Density
        # re-initialisation"): rho_i = sum m_j W_ij / sum (m_j/rho_j) W_ij.
        ti.loop_config(block_dim=PAIR_LOOP_BLOCK)
        for i in range(self.n_fluid):
            x_i, h_i, phase_i = (
                self.fluid.position[i],
                self.fluid.smoothing_length[i],
                self.fluid.phase[i],
            )
            # i itself first, then its listed neighbours of the same phase
            numerator, denominator = shepard_weights(
                self.fluid.mass[i], self.fluid.density[i], wendland_c2(0.0, h_i)
            )
            for k in range(self.neighbours.count[i]):
                j = self.neighbours.neighbours[i, k]
                if self.fluid.phase[j] == phase_i:
                    r = (x_i - self.fluid.position[j]).norm()
                    h_ij = self._pair_h(h_i, self.fluid.smoothing_length[j])
                    num, den = shepard_weights(
                        self.fluid.mass[j], self.fluid.density[j], wendland_c2(r, h_ij)
                    )
                    numerator += num
                    denominator += den
            self.fluid.scratch_density[i] = numerator / denominator
        for i in range(self.n_fluid):
            rho = self.fluid.scratch_density[i]
            self.fluid.density[i] = rho
            # h = eta sqrt(m/rho): the smoothing length follows the filtered density
            self.fluid.smoothing_length[i] = self.smoothing_length_factor * ti.sqrt(
                self.fluid.mass[i] / rho
            )

    @ti.func
    def _stable_time_step(self, h_i, rho_i, i):
        # Courant condition h_i / (2 c_i), optionally with a force limit (s).
        c_i = sound_speed(rho_i, self.fluid.rest_density[i], self.reference_pressure, self.gamma)
        dt = self.courant_factor * courant_time_step(h_i, c_i)
        if ti.static(self.force_factor > 0.0):
            dt = ti.min(
                dt, self.force_factor * force_time_step(h_i, self.fluid.acceleration[i].norm())
            )
        return dt

    @ti.kernel
    def _compute_time_step(self):
        # dt = min_i of the stable steps (at construction; _finish does it after a step).
        self._time_step_field[None] = 1.0e30
        for i in range(self.n_fluid):
            dt = self._stable_time_step(self.fluid.smoothing_length[i], self.fluid.density[i], i)
            ti.atomic_min(self._time_step_field[None], dt)

    @ti.func
    def _displace(self, i, shift):
        # Move particle i by shift (m), and track how far any particle may be from
        # where the neighbour sort saw it.
        self.fluid.position[i] += shift
        moved = self.fluid.displacement[i] + shift.norm()
        self.fluid.displacement[i] = moved
        ti.atomic_max(self.grid.drift[None], moved)

    @ti.kernel
    def _clear_displacement(self):
        for i in range(self.n_fluid):
            self.fluid.displacement[i] = 0.0

    @ti.kernel
    def _half_drift(self, dt: float):
        # x^{n+1/2}, rho^{n+1/2}, h^{n+1/2} and the EOS there; the largest h sets the
        # neighbour search.
        self._support_h[None] = self.initial_smoothing_length
        for i in range(self.n_fluid):
            rho, rate = self.fluid.density[i], self.fluid.density_rate[i]
            h = half_step_smoothing_length(self.fluid.smoothing_length[i], dt, rate, rho)
            self.fluid.smoothing_length[i] = h
            ti.atomic_max(self._support_h[None], h)
            self.fluid.density[i] = rho + 0.5 * dt * rate
            self._equation_of_state(i)
            self._displace(i, 0.5 * dt * self.fluid.transport_velocity[i])

    @ti.kernel
    def _kick_and_drift(self, dt: float, damping: float):
        # v^{n+1} = v^n + dt F^{n+1/2} (damped while settling); x += dt/2 v^{n+1}.
        for i in range(self.n_fluid):
            v = (self.fluid.velocity[i] + dt * self.fluid.acceleration[i]) * (1.0 - damping)
            self.fluid.velocity[i] = v
            self._displace(i, 0.5 * dt * v)

    @ti.kernel
    def _finish(self, dt: float):
        # XSPH shift, rho^{n+1} = rho^{n+1/2} + dt/2 D^{n+1}, h^{n+1}; store v^ = v + eps xi;
        # and the next step's dt from the new state.
        self._time_step_field[None] = 1.0e30
        for i in range(self.n_fluid):
            xsph = self.xsph_eps * self.fluid.transport_velocity[i]
            shift = 0.5 * dt * xsph
            if ti.static(self.shifting > 0.0):
                shift += particle_shift(
                    self.shifting,
                    self.fluid.smoothing_length[i],
                    self.fluid.velocity[i].norm(),
                    dt,
                    self.fluid.concentration_gradient[i],
                    MAX_SHIFT * self.particle_spacing,
                )
            self._displace(i, shift)
            rho_new = self.fluid.density[i] + 0.5 * dt * self.fluid.density_rate[i]
            self.fluid.density[i] = rho_new
            h_new = full_step_smoothing_length(
                self.fluid.smoothing_length[i], dt, self.fluid.density_rate[i], rho_new
            )
            self.fluid.smoothing_length[i] = h_new
            ti.atomic_max(self._support_h[None], h_new)
            self.fluid.transport_velocity[i] = self.fluid.velocity[i] + xsph
            ti.atomic_min(self._time_step_field[None], self._stable_time_step(h_new, rho_new, i))

    @ti.kernel
    def _set_transport_velocity(self):
        for i in range(self.n_fluid):
            self.fluid.transport_velocity[i] = (
                self.fluid.velocity[i] + self.xsph_eps * self.fluid.transport_velocity[i]
            )

    @ti.kernel
    def _check_health(self):
        self._nonfinite[None] = 0
        self._outside[None] = 0
        self._worst_density[None] = 0.0
        self._largest_h[None] = 0.0
        for i in range(self.n_fluid):
            x, v, rho, h = (
                self.fluid.position[i],
                self.fluid.velocity[i],
                self.fluid.density[i],
                self.fluid.smoothing_length[i],
            )
            total = x.sum() + v.sum() + rho + h
            if not (total == total and ti.abs(total) < 1.0e30):
                ti.atomic_add(self._nonfinite[None], 1)
            outside = x.x < self.walls.left or x.x > self.walls.right or x.y < self.walls.bed
            if ti.static(self.has_lid):
                outside = outside or x.y > self.lid_height
            if outside:
                ti.atomic_add(self._outside[None], 1)
            ti.atomic_max(self._worst_density[None], ti.abs(rho / self.fluid.rest_density[i] - 1.0))
            ti.atomic_max(self._largest_h[None], h)

    # ------------------------------------------------------------- time loop
    def time_step(self) -> float:
        """The step the stability rules allow in the current state, s (reduced on the
        device at the end of each step, so this is one number read back)."""
        return float(self._time_step_field[None])

    def step(self, dt: float, damping: float = 0.0) -> None:
        """Advance one midpoint step of ``dt`` seconds (``damping``: velocity share removed)."""
        interval = self.config.scheme.shepard_interval
        if interval and self.step_count > 0 and self.step_count % interval == 0:
            self._refresh_neighbours()
            self._shepard_reinitialise()
        self._half_drift(dt)
        self._refresh_neighbours()
        if self.dummy_walls:
            self._wall_pressure()
        self._forces()
        self._kick_and_drift(dt, damping)
        self._refresh_neighbours()
        self._density_rate_and_xsph()
        self._finish(dt)
        self.step_count += 1
        if self.gate_removed:
            self.time += dt

    def _checked_time_step(self) -> float:
        dt = self.time_step()
        if not math.isfinite(dt) or dt <= 0.0:
            self._update_pressure()  # sound speeds of the current densities
            state = self.fluid.to_numpy(("smoothing_length", "sound_speed"))
            with np.errstate(all="ignore"):
                limit = (
                    self.courant_factor * state["smoothing_length"] / (2.0 * state["sound_speed"])
                )
            badness = np.where(np.isfinite(limit) & (limit > 0), -limit, np.inf)
            raise self._failure(
                f"time step collapsed to {dt!r} s", "time_step", badness, badness > -np.inf
            )
        return dt

    def settle(
        self,
        until: int | None = None,
        callback=None,
        check_every: int = 200,
        between_steps: Callable[[], None] | None = None,
    ) -> None:
        """Damped settling against the walls with the gate in place (SCHEME.md "Start-up").

        Continues from the settling steps already taken up to ``until`` (default:
        all ``settle_steps``); ``callback(done, total)`` is called every
        ``check_every`` steps, ``between_steps()`` after every step (when the
        state is complete: a checkpoint or a stop may happen there).
        """
        total = self.config.scheme.settle_steps
        stop = total if until is None else min(until, total)
        initial = self.config.scheme.settle_damping
        for k in range(self.settled_steps, stop):
            self.step(self._checked_time_step(), settling_damping(k, total, initial))
            self.settled_steps = k + 1
            if (k + 1) % check_every == 0 or k + 1 == total:
                self.check_health()
                if callback is not None:
                    callback(k + 1, total)
            if between_steps is not None:
                between_steps()

    def remove_gate(self) -> None:
        """Remove the gate particles and start the clock (``t = 0``)."""
        keep = ~self.state.boundary_is_gate
        self._load_boundary(self.state.boundary_position[keep])
        self.gate_removed = True
        self.time = 0.0

    def advance_to(
        self,
        target_time: float,
        check_every: int = 200,
        between_steps: Callable[[], None] | None = None,
    ) -> int:
        """Step until ``time == target_time`` exactly (the last step is shortened), s.

        Returns the number of steps taken. Raises :class:`SimulationError` if the
        run goes unstable; health is checked at step counts that are multiples
        of ``check_every`` (so a resumed run checks where an uninterrupted one
        does) and at ``target_time``. ``between_steps()`` is called after every
        step, as in :meth:`settle`.
        """
        if not self.gate_removed and self.state.boundary_is_gate.any():
            raise RuntimeError("remove_gate() before advancing the clock")
        taken = 0
        while self.time < target_time - 1e-12 * max(1.0, target_time):
            dt = min(self._checked_time_step(), target_time - self.time)
            self.step(dt)
            taken += 1
            if self.step_count % check_every == 0:
                self.check_health()
            if between_steps is not None:
                between_steps()
        self.time = target_time
        self.check_health()
        return taken

    def check_health(self) -> None:
        """Raise :class:`SimulationError` on NaN/inf, particles out of the tank, a density
        outside the window ``|rho/rho0 - 1| <= max_density_deviation`` or a smoothing
        length beyond the neighbour cells; the message names the step, the time and
        the worst particles."""
        self._check_health()
        if self._nonfinite[None] > 0:
            state = self._particle_state()
            finite = np.ones(self.n_fluid, dtype=bool)
            for name in ("position", "velocity", "density", "smoothing_length"):
                values = state[name].reshape(self.n_fluid, -1)
                finite &= np.isfinite(values).all(axis=1) & (np.abs(values) < 1.0e30).all(axis=1)
            raise self._failure(
                f"{self._nonfinite[None]} particle(s) with NaN/inf state",
                "nonfinite",
                np.zeros(self.n_fluid),
                ~finite,
            )
        if self._outside[None] > 0:
            state = self._particle_state()
            x, z = state["position"][:, 0], state["position"][:, 1]
            walls = self.walls
            beyond = np.maximum.reduce(
                [walls.left - x, x - walls.right, walls.bed - z]
                + ([z - self.lid_height] if self.has_lid else [])
            )
            raise self._failure(
                f"{self._outside[None]} particle(s) left the tank", "outside", beyond, beyond > 0
            )
        worst = float(self._worst_density[None])
        if worst > self.max_density_deviation:
            state = self._particle_state()
            deviation = np.abs(state["density"] / state["rest_density"] - 1.0)
            raise self._failure(
                f"density deviates {100 * worst:.1f} % from rest (window "
                f"{100 * self.max_density_deviation:.0f} %)",
                "density",
                deviation,
                deviation > self.max_density_deviation,
            )
        if float(self._largest_h[None]) > self.max_smoothing_length:
            state = self._particle_state()
            h = state["smoothing_length"]
            raise self._failure(
                f"smoothing length grew past {SMOOTHING_LENGTH_HEADROOM} h0",
                "smoothing_length",
                h,
                h > self.max_smoothing_length,
            )

    def _particle_state(self) -> dict[str, np.ndarray]:
        return self.fluid.to_numpy(
            ("position", "velocity", "density", "rest_density", "smoothing_length")
        )

    def _failure(
        self, what: str, quantity: str, badness: np.ndarray, offending: np.ndarray, shown: int = 3
    ) -> SimulationError:
        """A :class:`SimulationError` naming step, time and the ``shown`` worst offending
        particles (initial index, position, density, speed, smoothing length)."""
        ids = np.flatnonzero(offending)
        ids = ids[np.argsort(-badness[ids], kind="stable")][:shown]
        state = self._particle_state()
        described = []
        for i in ids:
            x, z = state["position"][i]
            speed = float(np.hypot(*state["velocity"][i]))
            ratio = state["density"][i] / state["rest_density"][i]
            described.append(
                f"#{i} at (x, z) = ({x:.4g}, {z:.4g}) m, rho/rho0 = {ratio:.4g}, "
                f"|v| = {speed:.3g} m/s, h = {state['smoothing_length'][i]:.3g} m"
            )
        where = f"at step {self.step_count}, t = {self.time:.4f} s"
        first = f"; first offending particle(s): {'; '.join(described)}" if described else ""
        return SimulationError(f"{what} {where}{first}", quantity, tuple(int(i) for i in ids))

    # ------------------------------------------------------------ restart
    def save_state(self) -> dict[str, np.ndarray]:
        """Everything the next step depends on, in the particles' current slot order
        (so a restored solver continues bit for bit), as numpy arrays."""
        state = {name: field.to_numpy() for name, field in self.fluid.carried_fields().items()}
        state["cell_start"] = self.grid.cell_start.to_numpy()
        state["list_position"] = self.neighbours.position.to_numpy()
        state["time_step"] = np.array(self._time_step_field[None], dtype=np.float64)
        state["search"] = np.array(
            [self._support_h[None], self.grid.drift[None], self.list_radius], dtype=np.float64
        )
        state["boundary_position"] = self.boundary.position.to_numpy()[: self.boundary.n]
        state["time"] = np.array(self.time, dtype=np.float64)
        state["counters"] = np.array(
            [self.step_count, self.settled_steps, int(self.gate_removed)], dtype=np.int64
        )
        return state

    def restore_state(self, state: dict[str, np.ndarray]) -> None:
        """Continue from :meth:`save_state` of a solver with the same configuration."""
        for name, field in self.fluid.carried_fields().items():
            field.from_numpy(state[name])
        self.grid.cell_start.from_numpy(state["cell_start"])
        support, drift, self.list_radius = (float(v) for v in state["search"])
        self._support_h[None], self.grid.drift[None] = support, drift
        self._time_step_field[None] = float(state["time_step"])
        self.neighbours.position.from_numpy(state["list_position"])
        self.neighbours.rebuild(self.grid, self.list_radius)
        self._check_neighbour_room()
        self._load_boundary(state["boundary_position"].astype(float))
        self.time = float(state["time"])
        self.step_count, self.settled_steps, gate = (int(v) for v in state["counters"])
        self.gate_removed = bool(gate)

    # ---------------------------------------------------------------- output
    def snapshot(self) -> Snapshot:
        """Current particle state as numpy arrays (initial particle order)."""
        self._update_pressure()
        arrays = self.fluid.to_numpy(
            ("position", "velocity", "density", "rest_density", "pressure", "mass")
        )
        phase = self.fluid.to_numpy(("phase",))["phase"]
        boundary = np.concatenate(
            [
                self.boundary.position.to_numpy()[: self.boundary.n],
                self.wall.position.to_numpy()[: self.wall.n],
            ]
        ).astype(float)
        return Snapshot(
            time=self.time,
            x=arrays["position"][:, 0].astype(float),
            z=arrays["position"][:, 1].astype(float),
            u=arrays["velocity"][:, 0].astype(float),
            w=arrays["velocity"][:, 1].astype(float),
            density=arrays["density"].astype(float),
            rest_density=arrays["rest_density"].astype(float),
            pressure=arrays["pressure"].astype(float),
            mass=arrays["mass"].astype(float),
            phase=phase.astype(np.int8),
            boundary_x=boundary[:, 0],
            boundary_z=boundary[:, 1],
        )

    @property
    def n_boundary(self) -> int:
        """Boundary and dummy wall particles now active (the gate included until removed)."""
        return self.boundary.n + self.wall.n


__all__ = ["Phase", "SimulationError", "Snapshot", "Solver"]
