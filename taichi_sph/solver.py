"""The two-phase WCSPH solver: it composes the scheme's parts and sums their terms in
fused neighbour passes. Equation names refer to ``shared/SCHEME.md`` section 2.

The parts, each in its own module: the derived :mod:`~taichi_sph.parameters`, the
:mod:`~taichi_sph.cases`, the fluid :mod:`~taichi_sph.particles` and their
:mod:`~taichi_sph.neighbour_grid`, the :mod:`~taichi_sph.walls` models, the
:mod:`~taichi_sph.scheme`'s terms, the :mod:`~taichi_sph.time_integration` and the
:mod:`~taichi_sph.health` checks. The solver owns the two fused neighbour passes (the
momentum equation; continuity with XSPH and the shifting gradient), in which every
term and wall model adds its share of each pair, and the clock.

The solver does no file I/O, printing or plotting: it exposes :meth:`Solver.step`,
:meth:`Solver.settle`, :meth:`Solver.remove_gate`, :meth:`Solver.advance_to` and
:meth:`Solver.snapshot` (numpy arrays out), and the passes themselves
(:meth:`Solver.compute_forces`, ...) for tests of single operators.
"""

import math
from collections.abc import Callable

import numpy as np
import taichi as ti

from . import runtime
from .config import SimulationConfig
from .continuity import density_rate
from .health import HEALTH_CHECK_INTERVAL, HealthMonitor, SimulationError
from .initial_conditions import InitialState, build_initial_state
from .kernel_launch import data_oriented
from .neighbour_grid import PAIR_LOOP_BLOCK, FluidNeighbourhood, GridGeometry, pair_lanes
from .parameters import derive
from .particle_motion import velocity_gradient_pair, xsph_correction
from .particles import FluidParticles
from .scheme import build_scheme
from .smoothing_kernels import wendland_c2_pair
from .snapshot import Snapshot
from .time_integration import (
    BAD_TIME_STEP,
    TARGET_REACHED,
    MidpointIntegrator,
    arrival_time,
    settling_damping,
)
from .walls import WallContext, build_walls

NEAR_WALL_ROOM = 2.0
"""Slots for the wall lists of fluid particles near the walls, as a multiple of the fluid
particles the cells marked near a wall hold at the rest spacing (at most one a particle)."""
WALL_OWN_LISTS_SHORT = 2
"""The mark a wall model's own lists leave when one runs out of room
(:meth:`~taichi_sph.walls.base.WallParticles.list_fluid`)."""


@data_oriented
class Solver:
    """WCSPH model of one case, built from a :class:`SimulationConfig` (and, for tests,
    an :class:`InitialState` of its own).

    Creating a solver initialises Taichi for ``config.runtime`` (restarting it,
    and freeing older solvers' fields, if the runtime settings differ; with
    ``threads`` unset, on :func:`runtime.default_threads` for its fluid particles).
    """

    def __init__(self, config: SimulationConfig, state: InitialState | None = None) -> None:
        runtime.init(config.runtime, config.case.nx * config.case.nz)
        self.config = config
        self.budget = config.output.energy_budget
        """Keep the force terms' accelerations apart for the energy budget."""
        self.parameters = parameters = derive(config)
        self.state = state if state is not None else build_initial_state(config, parameters)
        self.real = real = runtime.real_type(config.runtime.precision)
        self.tank_walls = walls = self.state.tank_walls
        self.terms = build_scheme(config.scheme, parameters, config.case.gravity)
        self.fluid = FluidParticles(len(self.state.position), real)
        self.n_fluid = self.fluid.n
        corners = [[walls.left, walls.bed], [walls.right, walls.top]]
        self.geometry = GridGeometry.around(
            np.vstack([corners, self.state.repulsive_position, self.state.wall_position]),
            2.0 * parameters.max_smoothing_length,
            parameters.smoothing_length,
        )
        self.neighbourhood = FluidNeighbourhood(
            self.fluid,
            self.geometry,
            parameters,
            real,
            runtime.neighbour_layout(config.runtime),
        )
        self.walls = build_walls(
            self.state,
            WallContext(
                config, self.fluid, self.neighbourhood, self.geometry, self.terms, parameters, real
            ),
        )
        self._continuity_walls = tuple(wall for wall in self.walls if wall.joins_continuity)
        self._wall_slot = ti.field(ti.i32, self.n_fluid)
        """The slot of the walls' lists of a particle that some wall particle may be within
        reach of until the lists fall due, else -1 (:meth:`mark_near_walls`); the pair
        passes skip the walls for the others."""
        self._tensile_pair = ti.field(ti.i32, self.n_fluid)
        """1 for a particle with a listed pair of ``R_i + R_j > 0`` in the force pass under
        way (:meth:`_mark_tensile_pairs`), else 0: the others' sums leave the tensile
        term out."""
        self._slots_taken = ti.field(ti.i32, ())
        self._wall_lists_short = ti.field(ti.i32, ())
        """1 if the last listing ran out of slots or of room in a wall list,
        :data:`WALL_OWN_LISTS_SHORT` if a wall model's own lists ran out of room."""
        self._wall_cells = ti.field(ti.i32, self.geometry.n_cells)
        """1 for a grid cell with some wall particle within :attr:`_wall_cell_reach`
        of a point in it (:meth:`_mark_wall_cells`)."""
        self._wall_cell_reach = self.neighbourhood.widest_list_reach
        """The reach of the cells' marks, m: that of any neighbour list while every
        smoothing length is at most the largest allowed."""
        self.health = HealthMonitor(self.fluid, walls, config.scheme, parameters, real)
        self.integrator = MidpointIntegrator(
            self.fluid,
            self.neighbourhood,
            self.terms,
            config.case.gravity if config.output.energy_budget else None,
            real,
        )

        self.step_count = 0
        """Steps taken, settling included (sets the Shepard schedule)."""
        self.gate_removed = False
        self.settled_steps = 0
        """Damped settling steps taken (sets the damping schedule)."""

        self._mark_wall_cells()
        self._allocate_wall_lists()
        self.fluid.load_at_rest(self.state)
        self.neighbourhood.widest_h[None] = max(
            parameters.smoothing_length, float(self.state.smoothing_length.max())
        )
        self.rebuild_neighbours()
        self.integrator.start(self)

    # ------------------------------------------------------------- passes
    def refresh_neighbours(self) -> None:
        """Re-sort and re-list once a pair within its support might be missing."""
        if self.neighbourhood.needs_sort():
            self.rebuild_neighbours()

    def rebuild_neighbours(self) -> None:
        """Sort the particles into their cells, list every particle's neighbours and
        evaluate the equation of state in the new order."""
        if self.neighbourhood.widest_smoothing_length > self.parameters.max_smoothing_length:
            self.check_health()  # the run has gone unstable: name the cause, not the lists
        self.neighbourhood.sort(then=self)
        if self.neighbourhood.ran_short:  # the numbers read back only then
            self.health.check_neighbour_lists(self.neighbourhood, self._where)
            self._check_wall_lists()

    def _allocate_wall_lists(self) -> None:
        # slots for the particles in the cells marked near a wall (NEAR_WALL_ROOM), each
        # model's lists as long as its particles within the widest reach allow
        g = self.geometry
        marked = int(self._wall_cells.to_numpy().sum())
        at_rest = marked * g.cell_width * g.row_height / self.parameters.particle_spacing**2
        self.wall_slots = min(self.n_fluid, math.ceil(NEAR_WALL_ROOM * at_rest))
        for wall in self.walls:
            wall.allocate_lists(self.wall_slots, self._wall_cell_reach, self._wall_cells)

    def _check_wall_lists(self) -> None:
        # SimulationError if the last listing ran out of room (one number read back).
        short = self._wall_lists_short[None]
        if short:
            what = (
                f"more fluid particles near the walls than the {self.wall_slots} slots of "
                f"the wall lists, or more wall particles within reach of one than a list "
                f"holds"
            )
            if short == WALL_OWN_LISTS_SHORT:
                what = "more fluid particles within reach of a wall particle than its list holds"
            raise SimulationError(
                f"{what}, {self._where()}: the particles have clustered against the walls",
                "neighbours",
            )

    @ti.func
    def before_listing(self):
        """What a re-sort does before the loop that lists the neighbours: the walls'
        lists start afresh."""
        self._slots_taken[None] = 0
        self._wall_lists_short[None] = 0

    @ti.func
    def after_listing(self, i):
        """What a re-sort does for particle ``i`` in the loop that lists its neighbours:
        its mark near walls, and its equation of state in the new order."""
        self.mark_near_walls(i)
        self.terms.update_particle(self.fluid, i)

    @ti.func
    def lists_short(self):
        """1 if the walls' lists of the last listing ran out of room, else 0."""
        return ti.cast(self._wall_lists_short[None] != 0, ti.i32)

    @ti.func
    def after_lists(self):
        """What a re-sort does once every particle's lists are built: the wall models'
        lists of the fluid particles near their own."""
        reach = self.neighbourhood.list_reach()
        for m in ti.static(range(len(self.walls))):
            self.walls[m].list_fluid(reach, self._wall_lists_short, WALL_OWN_LISTS_SHORT)

    @ti.kernel
    def _mark_wall_cells(self):
        # A cell is marked if some wall particle is within the reach plus half the
        # cell's diagonal of its centre (so within the reach of some point in it).
        g = self.geometry
        reach = self._wall_cell_reach + 0.5 * ti.sqrt(g.cell_width**2 + g.row_height**2)
        for c in range(g.n_cells):
            centre = ti.Vector(
                [
                    g.origin_x + (c % g.nx + 0.5) * g.cell_width,
                    g.origin_z + (c // g.nx + 0.5) * g.row_height,
                ]
            )
            self._wall_cells[c] = self._any_wall_within(centre, reach)

    def _mark_near_walls(self) -> None:
        self._list_near_walls()
        self._check_wall_lists()

    @ti.kernel
    def _list_near_walls(self):
        self.before_listing()
        ti.loop_config(serialize=ti.static(runtime.serial_loops()))
        for i in range(self.n_fluid):
            self.mark_near_walls(i)
        self.after_lists()

    @ti.func
    def mark_near_walls(self, i):
        # Until the lists fall due a particle stays within its drift of where the lists
        # were built, and every pair support plus that drift is within the list radius
        # (FluidNeighbourhood.decide_sort): the wall particles within reach (the list
        # radius and a skin against round-off) of that place are all that can enter its
        # support. Particles in unmarked cells (marked for the widest lists) have none;
        # the others take a slot and list each model's particles within reach there,
        # which the pair passes sum over. A particle with none gives its slot up (-1),
        # and the passes skip the walls for it (at 500 x 50, 87-91 % of the particles).
        reach = self.neighbourhood.list_reach()
        x_i = self.neighbourhood.lists.position[i]
        cell = self.geometry.cell_holding(x_i)
        slot = -1
        if reach > self._wall_cell_reach or cell < 0 or self._wall_cells[cell]:
            slot = ti.atomic_add(self._slots_taken[None], 1)
            found = 0
            if slot < self.wall_slots:
                for m in ti.static(range(len(self.walls))):
                    listed = self.walls[m].list_within(slot, x_i, reach)
                    found += listed
                    if listed > self.walls[m].list_room:
                        self._wall_lists_short[None] = 1
            else:
                self._wall_lists_short[None] = 1
            if found == 0:
                slot = -1
        self._wall_slot[i] = slot

    @ti.func
    def _any_wall_within(self, x, reach):
        """1 if some wall particle is within ``reach`` (m) of ``x``, else 0."""
        near = 0
        first_row, last_row = self.geometry.rows_within(x, reach)
        for row in range(first_row, last_row + 1):
            for m in ti.static(range(len(self.walls))):
                first, end = self.walls[m].grid.slots_within(x, reach, row)
                for w in range(first, end):
                    r = x - self.walls[m].particles.position[w]
                    if r.dot(r) < reach * reach:
                        near = 1
                        break
        return near

    def update_equation_of_state(self) -> None:
        """Pressure, sound speed and the pair terms' per-particle factors from the
        current densities."""
        self._update_particles()

    def compute_forces(self) -> None:
        """Accelerations (``fluid.acceleration``) of the current state (:meth:`force_pass`)."""
        self._forces()

    def tensile_pair_marks(self) -> np.ndarray:
        """The particles (in slot order) whose force sums the next force pass takes with
        the tensile term, 1, and without it, 0 (:meth:`_mark_tensile_pairs`, from the
        current pair factors); the marks are cleared again."""
        self._mark_tensile_pairs_now()
        marks = self._tensile_pair.to_numpy()
        self._tensile_pair.fill(0)
        return marks

    def compute_density_rate(self) -> None:
        """Density rates, XSPH sums and (with shifting) concentration gradients
        (:meth:`density_rate_pass`)."""
        self._density_rate_and_xsph()

    def shepard_reinitialise(self) -> None:
        """Shepard-filter the densities (:class:`~taichi_sph.continuity.ShepardFilter`),
        booking the compression energy it adds to the energy budget."""
        if self.budget:
            self.integrator.book_shepard(-1.0)
        self.terms.shepard.reinitialise(self.fluid, self.neighbourhood.lists)
        if self.budget:
            self.integrator.book_shepard(1.0)

    @ti.kernel
    def _update_particles(self):
        # The equation of state and the pair terms' per-particle factors of every particle.
        ti.loop_config(serialize=ti.static(runtime.serial_loops()))
        for i in range(self.n_fluid):
            self.terms.update_particle(self.fluid, i)

    @ti.kernel
    def _forces(self):
        self.force_pass(1)

    @ti.kernel
    def _mark_tensile_pairs_now(self):
        self._mark_tensile_pairs(1)

    @ti.kernel
    def _density_rate_and_xsph(self):
        self.density_rate_pass(1)

    @ti.func
    def force_pass(self, live):
        """The walls' prepared state and the tensile marks, then the momentum equation:
        pressure, artificial viscosity, tensile term (for the marked particles), walls,
        gravity (parallel loops; over no particle unless ``live`` is 1)."""
        for m in ti.static(range(len(self.walls))):
            self.walls[m].prepare_pass(live)
        if ti.static(self.terms.tensile.active):
            self._mark_tensile_pairs(live)
        ti.loop_config(serialize=ti.static(runtime.serial_loops()), block_dim=PAIR_LOOP_BLOCK)
        for i in range(self.n_fluid * live):
            body = self.terms.momentum_pressure.body_acceleration(self.fluid.density[i])
            # the terms' shares kept apart for the energy budget (acc is summed as before)
            acc, viscous_acc, tensile_acc = body, ti.Vector([0.0, 0.0]), ti.Vector([0.0, 0.0])
            if ti.static(self.terms.tensile.active):
                if self._tensile_pair[i]:
                    acc, viscous_acc, tensile_acc = self._fluid_force(i, body, True)
                    self._tensile_pair[i] = 0
                else:
                    acc, viscous_acc, tensile_acc = self._fluid_force(i, body, False)
            else:
                acc, viscous_acc, tensile_acc = self._fluid_force(i, body, False)
            fluid_acc = acc
            slot = self._wall_slot[i]
            if slot >= 0:
                for m in ti.static(range(len(self.walls))):
                    acc = self.walls[m].add_force(i, slot, acc)
            self.fluid.acceleration[i] = acc
            if ti.static(self.budget):
                pressure_acc = fluid_acc - body - viscous_acc - tensile_acc
                self.fluid.term_acceleration[i] = ti.Matrix.rows(
                    [pressure_acc, viscous_acc, tensile_acc, acc - fluid_acc]
                )

    @ti.func
    def _mark_tensile_pairs(self, live):
        # Mark the particles with a listed pair of R_i + R_j > 0 for this force pass. R is
        # never negative, so those are the particles with R > 0 and their listed
        # neighbours (the lists are symmetric). Each mark is written 1 by whoever writes
        # it, and cleared by the force pass that reads it.
        ti.loop_config(serialize=ti.static(runtime.serial_loops()))
        for j in range(self.n_fluid * live):
            if self.fluid.tensile_stress[j] > 0.0:
                self._tensile_pair[j] = 1
                for k in range(self.neighbourhood.lists.count[j]):
                    self._tensile_pair[self.neighbourhood.lists.neighbours[j, k]] = 1

    @ti.func
    def _fluid_force(self, i, body, tensile: ti.template()):
        # The momentum equation over i's listed fluid neighbours, from the body
        # acceleration `body` (SCHEME.md "momentum", "artificial viscosity" and, if
        # `tensile`, the tensile correction); returns the acceleration and, for the
        # energy budget, its viscous and tensile shares (m s-2).
        x_i, v_i, rho_i = self.fluid.position[i], self.fluid.velocity[i], self.fluid.density[i]
        p_i = self.terms.momentum_pressure.seen(self.fluid.pressure[i], x_i.y)
        volume_i, tensile_i = self.fluid.specific_volume[i], self.fluid.tensile_stress[i]
        h_i, c_i = self.fluid.smoothing_length[i], self.fluid.sound_speed[i]
        acc = body
        viscous_acc, tensile_acc = ti.Vector([0.0, 0.0]), ti.Vector([0.0, 0.0])
        for k in range(self.neighbourhood.lists.count[i]):
            j = self.neighbourhood.lists.neighbours[i, k]
            r_ij = x_i - self.fluid.position[j]
            inv_h = 1.0 / self.terms.pair_smoothing_length.of(h_i, self.fluid.smoothing_length[j])
            r = r_ij.norm()
            # every listed pair is computed, and one beyond the support (w = f = 0) or
            # not finite is left out by a select, not a branch: a third of the listed
            # pairs lie beyond, and once the flow has stirred the lattice a branch on it
            # is mispredicted (docs/performance.md, version 0.8.0)
            inside = r * inv_h < 2.0
            w, f = wendland_c2_pair(r, inv_h)
            if ti.static(not tensile):
                # F whole, so that fast math groups the momentum sum the same way with and
                # without the budget's viscous share, which reads F too
                # (docs/performance.md, version 0.8.8)
                f = ti.select(inside, f, 0.0)
            v_ij = v_i - self.fluid.velocity[j]
            pressure_term = self.terms.pressure_form.pair(
                p_i,
                volume_i,
                self.terms.momentum_pressure.seen(self.fluid.pressure[j], x_i.y - r_ij.y),
                self.fluid.specific_volume[j],
            )
            term = pressure_term
            v_sig = self.terms.viscosity.signal_speed(c_i, self.fluid.sound_speed[j], v_ij, r_ij, r)
            viscous_term = self.terms.viscosity.pair(
                v_sig, v_ij, r_ij, r, 0.5 * (rho_i + self.fluid.density[j])
            )
            term += viscous_term
            if ti.static(self.budget):
                viscous_acc -= ti.select(
                    inside, (self.fluid.budget_mass[j] * viscous_term * f) * r_ij, 0.0
                )
            if ti.static(tensile):
                tensile_j = self.fluid.tensile_stress[j]
                if tensile_i + tensile_j > 0.0:
                    tensile_term = self.terms.tensile.pair(tensile_i, tensile_j, w, inv_h)
                    term += tensile_term
                    if ti.static(self.budget):
                        tensile_acc -= ti.select(
                            inside, (self.fluid.budget_mass[j] * tensile_term * f) * r_ij, 0.0
                        )
            acc -= ti.select(inside, (self.fluid.mass[j] * term * f) * r_ij, 0.0)
        return acc, viscous_acc, tensile_acc

    @ti.func
    def density_rate_pass(self, live):
        """Continuity ``D_i`` and the XSPH sum ``xi_i``, over fluid neighbours of both
        phases and the walls that join the continuity sum (a parallel loop; over no
        particle unless ``live`` is 1)."""
        ti.loop_config(serialize=ti.static(runtime.serial_loops()), block_dim=PAIR_LOOP_BLOCK)
        for i in range(self.n_fluid * live):
            x_i, v_i, rho_i = self.fluid.position[i], self.fluid.velocity[i], self.fluid.density[i]
            h_i = self.fluid.smoothing_length[i]
            grad_v = ti.Matrix([[0.0, 0.0], [0.0, 0.0]])
            phase_i, rest_i = self.fluid.phase[i], self.fluid.rest_density[i]
            c0_i = self.terms.eos.reference_sound_speed(rest_i)
            p_i = 0.0
            if ti.static(self.terms.density_diffusion.active):
                p_i = self.terms.eos.pressure(rho_i, rest_i)
            # the list in blocks of `lanes` slots, those past its end masked, each sum kept
            # per lane and added up after the list: compiled with no scalar tail
            # (neighbour_grid.PAIR_LANES)
            lanes = ti.static(pair_lanes())
            count = self.neighbourhood.lists.count[i]
            rate_lanes = ti.Vector.zero(self.real, lanes)
            diffusion_lanes = ti.Vector.zero(self.real, lanes)
            grad_c_x, grad_c_y = ti.Vector.zero(self.real, lanes), ti.Vector.zero(self.real, lanes)
            xsph_x, xsph_y = ti.Vector.zero(self.real, lanes), ti.Vector.zero(self.real, lanes)
            for block in range((count + lanes - 1) // lanes):
                for lane in range(lanes):
                    k = block * lanes + lane
                    j = self.neighbourhood.lists.neighbours[i, k]
                    r_ij = x_i - self.fluid.position[j]
                    h_ij = self.terms.pair_smoothing_length.of(h_i, self.fluid.smoothing_length[j])
                    r = r_ij.norm()
                    # a select, not a branch, as in the force pass
                    inside = (r < 2.0 * h_ij) & (k < count)
                    w, f = wendland_c2_pair(r, 1.0 / h_ij)
                    grad_w = f * r_ij
                    v_j = self.fluid.velocity[j]
                    mass_j, rho_j = self.fluid.mass[j], self.fluid.density[j]
                    rate_lanes[lane] += ti.select(
                        inside, density_rate(mass_j, v_i - v_j, grad_w), 0.0
                    )
                    if ti.static(self.terms.shifting.active):
                        grad_c_ij = ti.select(inside, mass_j / rho_j * grad_w, 0.0)
                        grad_c_x[lane] += grad_c_ij.x
                        grad_c_y[lane] += grad_c_ij.y
                    if ti.static(self.terms.shifting.corrects_velocity):
                        grad_v += ti.select(
                            inside, velocity_gradient_pair(mass_j / rho_j, v_i, v_j, grad_w), 0.0
                        )
                    xsph_ij = ti.select(
                        inside, xsph_correction(mass_j, rho_i, rho_j, v_i, v_j, w), 0.0
                    )
                    xsph_x[lane] += xsph_ij.x
                    xsph_y[lane] += xsph_ij.y
                    if ti.static(self.terms.density_diffusion.active):
                        # same-phase pairs only, by a select too (a branch would be a
                        # masked store in the lanes)
                        diffusion_ij = ti.select(
                            inside & (self.fluid.phase[j] == phase_i),
                            self.terms.density_diffusion.pair(
                                h_ij, c0_i, rho_i, rest_i, p_i, rho_j, r_ij.y, mass_j / rho_j, f
                            ),
                            0.0,
                        )
                        rate_lanes[lane] += diffusion_ij
                        if ti.static(self.budget):
                            diffusion_lanes[lane] += diffusion_ij
            rate = rate_lanes.sum()
            diffusion = diffusion_lanes.sum()
            grad_c = ti.Vector([grad_c_x.sum(), grad_c_y.sum()])
            xsph = ti.Vector([xsph_x.sum(), xsph_y.sum()])
            if ti.static(len(self._continuity_walls) > 0):  # noqa: SIM102 (compile-time)
                slot = self._wall_slot[i]
                if slot >= 0:
                    for m in ti.static(range(len(self._continuity_walls))):
                        rate, grad_c = self._continuity_walls[m].add_density_rate(
                            i, slot, rate, grad_c
                        )
            self.fluid.density_rate[i] = rate
            if ti.static(self.budget and self.terms.density_diffusion.active):
                self.fluid.diffusion_rate[i] = diffusion
            if ti.static(self.terms.shifting.active):
                self.fluid.concentration_gradient[i] = grad_c
            if ti.static(self.terms.shifting.corrects_velocity):
                self.fluid.velocity_gradient[i] = grad_v
            self.fluid.xsph_sum[i] = xsph

    # ------------------------------------------------------------- time loop
    @property
    def time(self) -> float:
        """Simulated time since gate removal, s (settling steps are not timed). The clock
        is kept on the device: reading it is one number read back."""
        return self.integrator.clock

    @time.setter
    def time(self, time: float) -> None:
        self.integrator.clock = time

    def time_step(self) -> float:
        """The step the stability rules allow in the current state, s (reduced on the
        device at the end of each step, so this is one number read back)."""
        return self.integrator.time_step()

    def step(self, dt: float | None = None, damping: float = 0.0) -> None:
        """Advance one midpoint step (``damping``: velocity share removed) of ``dt``
        seconds or, by default, of the stable step (:meth:`time_step`, taken on the
        device: nothing is read back). Raises :class:`SimulationError` if the stable
        step is not a positive number, ``ValueError`` if ``dt`` is not."""
        if dt is not None and not (np.isfinite(dt) and dt > 0.0):
            raise ValueError(f"time step dt = {dt!r} s: give a positive number")
        self._step(damping, dt=dt)

    def _step(self, damping: float, dt: float | None = None, until: float | None = None) -> int:
        # One step (see MidpointIntegrator.step), with the Shepard filter when it is due
        # (the stable step checked first, so that a collapse names the unfiltered state).
        if self.terms.shepard.due(self.step_count):
            if dt is None:
                self._check_time_step(self.time_step())
            self.refresh_neighbours()
            self.shepard_reinitialise()
        outcome = self.integrator.step(self, damping, dt, until, timed=self.gate_removed)
        if outcome == BAD_TIME_STEP:
            self._check_time_step(self.time_step())
        self.step_count += 1
        return outcome

    def _check_time_step(self, dt: float) -> None:
        # SimulationError if the stable step dt (s) is not a positive number.
        if not (np.isfinite(dt) and dt > 0.0):
            self.update_equation_of_state()  # sound speeds of the current densities
            self.health.check_time_step(dt, self.config.scheme.courant_factor, self._where)

    def settle(
        self,
        until: int | None = None,
        callback: Callable[[int, int], None] | None = None,
        between_steps: Callable[[], None] | None = None,
    ) -> None:
        """Damped settling against the walls with the gate in place (SCHEME.md "Start-up").

        Continues from the settling steps already taken up to ``until`` (default:
        all ``settle_steps``); ``callback(done, total)`` is called at every health
        check, ``between_steps()`` after every step (when the state is complete: a
        checkpoint or a stop may happen there).
        """
        total = self.config.scheme.settle_steps
        stop = total if until is None else min(until, total)
        initial = self.config.scheme.settle_damping
        for k in range(self.settled_steps, stop):
            self._step(settling_damping(k, total, initial))
            self.settled_steps = k + 1
            if (k + 1) % HEALTH_CHECK_INTERVAL == 0 or k + 1 == total:
                self.check_health()
                if callback is not None:
                    callback(k + 1, total)
            if between_steps is not None:
                between_steps()

    def remove_gate(self) -> None:
        """Remove the gate particles, start the clock (``t = 0``) and the energy budget."""
        for wall in self.walls:
            wall.remove_gate()
        self._mark_wall_cells()
        self._mark_near_walls()
        self.gate_removed = True
        self.time = 0.0
        self.fluid.clear_term_work()

    def near_walls(self) -> np.ndarray:
        """Which particles (initial order) the pair passes sum the walls for until the
        lists fall due: the others have no wall particle within reach."""
        flags = np.empty(self.n_fluid, dtype=bool)
        flags[self.fluid.particle_id.to_numpy()] = self._wall_slot.to_numpy() >= 0
        return flags

    def term_work(self) -> np.ndarray:
        """The energy budget's terms since gate removal (J m-1, in the order of
        :data:`~taichi_sph.energy_budget.PARTICLE_TERMS`; zeros without
        ``output.energy_budget``)."""
        return self.fluid.total_term_work()

    def advance_to(
        self, target_time: float, between_steps: Callable[[], None] | None = None
    ) -> int:
        """Step until ``time == target_time`` exactly (the last step is shortened), s.

        Returns the number of steps taken. Raises :class:`SimulationError` if the
        run goes unstable; health is checked at step counts that are multiples of
        :data:`~taichi_sph.health.HEALTH_CHECK_INTERVAL` (so a resumed run checks
        where an uninterrupted one does) and at ``target_time``. ``between_steps()``
        is called after every step, as in :meth:`settle`.
        """
        if not self.gate_removed and self.state.is_gate.any():
            raise RuntimeError("remove_gate() before advancing the clock")
        taken = 0
        arrived = self.time >= arrival_time(target_time)
        while not arrived:
            arrived = self._step(0.0, until=target_time) == TARGET_REACHED
            taken += 1
            if self.step_count % HEALTH_CHECK_INTERVAL == 0:
                self.check_health()
            if between_steps is not None:
                between_steps()
        self.time = target_time
        self.check_health()
        return taken

    def check_health(self) -> None:
        """Raise :class:`SimulationError` if the run went unstable (see
        :meth:`~taichi_sph.health.HealthMonitor.check`)."""
        self.health.check(self._where)

    def _where(self) -> str:
        return f"at step {self.step_count}, t = {self.time:.4f} s"

    # ------------------------------------------------------------ restart
    def save_state(self) -> dict[str, np.ndarray]:
        """Everything the next step depends on, in the particles' current slot order
        (so a restored solver continues bit for bit), as numpy arrays."""
        state = self.fluid.state()
        state.update(self.neighbourhood.state())
        state.update(self.integrator.state())
        for wall in self.walls:
            state.update(wall.state())
        state["time"] = np.array(self.time, dtype=np.float64)
        state["counters"] = np.array(
            [self.step_count, self.settled_steps, int(self.gate_removed)], dtype=np.int64
        )
        return state

    def restore_state(self, state: dict[str, np.ndarray]) -> None:
        """Continue from :meth:`save_state` of a solver with the same configuration."""
        self.time = float(state["time"])
        self.step_count, self.settled_steps, gate = (int(v) for v in state["counters"])
        self.gate_removed = bool(gate)
        self.fluid.restore(state)
        self.neighbourhood.restore(state)
        self.health.check_neighbour_lists(self.neighbourhood, self._where)
        self.integrator.restore(state)
        for wall in self.walls:
            wall.restore(state)
        self._mark_wall_cells()
        self._mark_near_walls()

    # ---------------------------------------------------------------- output
    def snapshot(self) -> Snapshot:
        """Current particle state as numpy arrays (initial particle order)."""
        self.update_equation_of_state()
        fluid = self.fluid.to_numpy(Snapshot.FLUID_FIELDS)
        walls = np.concatenate([wall.positions() for wall in self.walls])
        return Snapshot.of(self.time, fluid, walls)

    @property
    def n_boundary(self) -> int:
        """Wall particles now active, of every model (the gate included until removed)."""
        return sum(wall.n for wall in self.walls)


__all__ = ["SimulationError", "Snapshot", "Solver"]
