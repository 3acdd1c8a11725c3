"""Time integration (SCHEME.md 2, "Time integration"): the Kajtar & Monaghan (2008)
midpoint scheme's pointwise updates, the stable time step, and
:class:`MidpointIntegrator`, which owns the order of one step. ``dt`` in s.

One step, with ``v^`` the XSPH-corrected (advection) velocity::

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
from typing import Protocol

import numpy as np
import taichi as ti

from .energy_budget import FORCE_TERMS, PARTICLE_TERMS
from .kernel_launch import Launcher, data_oriented
from .particle_motion import shifted_velocity
from .runtime import serial_loops

HYDROSTATIC_TERM = PARTICLE_TERMS.index("hydrostatic")
XSPH_TERM = PARTICLE_TERMS.index("xsph")
SHIFTING_TERM = PARTICLE_TERMS.index("shifting")
COMPRESSION_TERM = PARTICLE_TERMS.index("compression")
DIFFUSION_TERM = PARTICLE_TERMS.index("density_diffusion")
SHEPARD_TERM = PARTICLE_TERMS.index("shepard")

HALF_DRIFT, FORCES_AND_KICK, RATES_AND_FINISH, STEP_DONE = 0, 1, 2, 3
"""The stages of a step, in order, and "none left" (what :meth:`MidpointIntegrator.step`
resumes from after a re-sort)."""
TARGET_REACHED = 4
"""What a step returns when it finished and the clock reached the target it was given."""
BAD_TIME_STEP = -1
"""What a step returns, having done nothing, when the stable time step is not a positive
number."""
NO_TARGET = 1.0e300
"""The target time of a step with none, s (finite: fast math may drop infinities)."""


def arrival_time(target: float) -> float:
    """The clock counts as at ``target`` (s) from this time on: a relative ``1e-12`` short
    of it, against the round-off of a sum of steps."""
    return target - 1e-12 * max(1.0, target)


@ti.func
def half_step_smoothing_length(h, dt, density_rate, rho):
    """``h^{n+1/2} = h^n (1 - dt/4 D^n / rho^n)``, m."""
    return h * (1.0 - 0.25 * dt * density_rate / rho)


@ti.func
def full_step_smoothing_length(h_half, dt, density_rate, rho_new):
    """``h^{n+1} = h^{n+1/2} / (1 + dt/4 D^{n+1} / rho^{n+1})``, m."""
    return h_half / (1.0 + 0.25 * dt * density_rate / rho_new)


@ti.func
def positive_finite(x, real: ti.template()):
    """True if ``x`` (of type ``real``) is a positive, finite number, read from its bits:
    fast math may fold a test for NaN or infinity away."""
    ok = False
    if ti.static(real == ti.f64):
        bits = ti.bit_cast(x, ti.i64)
        ok = bits > 0 and (bits >> 52) < 0x7FF
    else:
        bits = ti.bit_cast(x, ti.i32)
        ok = bits > 0 and (bits >> 23) < 0xFF
    return ok


@ti.func
def courant_time_step(h, c):
    """Courant limit of one particle, ``h / (2 c)``, s."""
    return h / (2.0 * c)


@ti.func
def force_time_step(h, acceleration_norm):
    """Force limit of one particle, ``sqrt(h / |F|)``, s (infinite when ``F = 0``)."""
    value = 1.0e30
    if acceleration_norm > 0.0:
        value = ti.sqrt(h / acceleration_norm)
    return value


def settling_damping(step: int, settle_steps: int, initial: float) -> float:
    """Share of velocity removed at settling step ``step``: ``initial`` at the start,
    falling to zero at the end on a half cosine, so the kinetic energy is
    removed gradually (SCHEME.md 2, "Start-up")."""
    if settle_steps <= 0:
        return 0.0
    return initial * 0.5 * (1.0 + math.cos(math.pi * step / settle_steps))


@data_oriented
class StableTimeStep:
    """``dt = courant_factor * min_i h_i / (2 c_i)`` and, with a ``force_factor``, at
    most ``force_factor * min_i sqrt(h_i / |F_i|)``."""

    def __init__(self, courant_factor: float, force_factor: float | None, eos) -> None:
        self.courant_factor = courant_factor
        self.force_factor = force_factor or 0.0
        self.eos = eos

    @ti.func
    def of_particle(self, fluid: ti.template(), i, h_i, rho_i):
        """The step particle ``i`` allows with smoothing length ``h_i`` and density
        ``rho_i``, s."""
        c_i = self.eos.sound_speed(rho_i, fluid.rest_density[i])
        dt = self.courant_factor * courant_time_step(h_i, c_i)
        if ti.static(self.force_factor > 0.0):
            acceleration = fluid.acceleration[i]
            dt = ti.min(dt, self.force_factor * force_time_step(h_i, acceleration.norm()))
        return dt


class PairPasses(Protocol):
    """What the integrator asks of the model: the two neighbour passes as Taichi
    functions (parallel loops over the first ``live * n`` particles, ``live`` 0 or 1,
    compiled into the integrator's kernel), and re-sorting when the lists fall due."""

    def rebuild_neighbours(self) -> None: ...

    def compute_density_rate(self) -> None: ...

    def force_pass(self, live) -> None: ...

    def density_rate_pass(self, live) -> None: ...


@data_oriented
class MidpointIntegrator:
    """The midpoint scheme's stages over the fluid particles, the time step they leave
    for the next step and the clock, all kept on the device.

    A step is one kernel launch of its three stages (half drift; forces and kick;
    rates and finish). It takes the step the stability rules allowed at the end of the
    last one (at most what is left to a target time), or a given one. Each stage ends
    with the device's decision whether the neighbour lists are due; once they are, the
    later stages' loops run over no particles and the launch returns the stage to
    resume from after the re-sort. So a step that needs no re-sort reads back one
    number (the stage, or whether the clock reached the target); one that does is
    launched again from there.
    """

    def __init__(
        self, fluid, neighbourhood, terms, budget_gravity: float | None, real: type
    ) -> None:
        self.fluid = fluid
        self.budget = budget_gravity is not None
        """Book the energy budget (``fluid.term_work``)."""
        self.gravity = budget_gravity or 0.0
        """``g`` for the budget's potential energy, m s-2."""
        self.neighbourhood = neighbourhood
        self.terms = terms
        self.real = real
        self._time_step = ti.field(real, ())
        self._clock = ti.field(ti.f64, ())
        """Simulated time, s (advanced by steps that are timed)."""
        self._dt = ti.field(ti.f64, ())
        """The current step's ``dt``, s (the kernel's stages take it in ``real``)."""
        self._live = ti.field(ti.i32, ())
        """1 while the current stage may run (the lists are current), else 0."""
        self._stopped_at = ti.field(ti.i32, ())
        """The stage the lists fell due before (``STEP_DONE``: none)."""
        self._launcher: Launcher | None = None
        """The step's kernel with its passes fixed (made by the first step)."""

    def start(self, passes: PairPasses) -> None:
        """Rates, advection velocity and time step of the initial state."""
        passes.compute_density_rate()
        self._advection_velocity_from_xsph()
        self._compute_time_step()

    def step(
        self,
        passes: PairPasses,
        damping: float = 0.0,
        dt: float | None = None,
        until: float | None = None,
        timed: bool = True,
    ) -> int:
        """One step (``damping``: share of the velocity removed) of ``dt`` seconds or, by
        default, of the stable step, at most what is left to ``until`` (s). A ``timed``
        step advances the clock. Returns ``STEP_DONE``, ``TARGET_REACHED`` (the clock
        reached ``until``) or ``BAD_TIME_STEP`` (nothing done)."""
        args = (
            0.0 if dt is None else dt,
            NO_TARGET if until is None else until,
            NO_TARGET if until is None else arrival_time(until),
            int(timed),
            damping,
        )
        launch = self._launcher = Launcher.kept(self._launcher, self, "_step_from", passes)
        stage = launch(HALF_DRIFT, *args)
        while stage in (FORCES_AND_KICK, RATES_AND_FINISH):
            passes.rebuild_neighbours()
            stage = launch(stage, *args)
        return stage

    @property
    def clock(self) -> float:
        """Simulated time, s (one number read back)."""
        return float(self._clock[None])

    @clock.setter
    def clock(self, time: float) -> None:
        self._clock[None] = time

    def time_step(self) -> float:
        """The step the stability rules allow in the current state, s."""
        return float(self._time_step[None])

    def state(self) -> dict[str, np.ndarray]:
        """The next step's ``dt`` (checkpoint key ``time_step``)."""
        return {"time_step": np.array(self._time_step[None], dtype=np.float64)}

    def restore(self, state: dict[str, np.ndarray]) -> None:
        """Continue from :meth:`state`."""
        self._time_step[None] = float(state["time_step"])

    @ti.kernel
    def _step_from(
        self,
        passes: ti.template(),
        start: ti.i32,
        given_dt: ti.f64,
        target: ti.f64,
        arrival: ti.f64,
        timed: ti.i32,
        damping: float,
    ) -> ti.i32:
        # The stages from `start` on, each while the lists are current; returns the
        # stage they fell due before, or once the step is done STEP_DONE, or
        # TARGET_REACHED when the clock reached `arrival` (arrival_time(target)).
        self._live[None] = 0
        self._stopped_at[None] = STEP_DONE
        first = start
        if start == HALF_DRIFT:
            first = self._choose_time_step(given_dt, target)
        dt = ti.cast(self._dt[None], self.real)
        self._open(first, HALF_DRIFT)
        self._half_drift(dt, self._live[None])
        self.neighbourhood.decide_sort()
        self._open(first, FORCES_AND_KICK)
        passes.force_pass(self._live[None])
        self._kick_and_drift(dt, damping, self._live[None])
        self.neighbourhood.decide_sort()
        self._open(first, RATES_AND_FINISH)
        passes.density_rate_pass(self._live[None])
        self._finish(dt, self._live[None])
        self.neighbourhood.decide_sort()
        outcome = self._stopped_at[None]
        if self._live[None] == 1:  # the step finished in this launch
            if timed:
                self._clock[None] += self._dt[None]
            if self._clock[None] >= arrival:
                outcome = TARGET_REACHED
        return outcome

    @ti.func
    def _choose_time_step(self, given_dt, target):
        # The step's dt: the given one, or the stable step at most the time left to the
        # target. Returns the stage to start from: HALF_DRIFT, or none if the stable
        # step is not a positive number (then the step returns BAD_TIME_STEP).
        first = HALF_DRIFT
        dt = given_dt
        if given_dt <= 0.0:
            stable = self._time_step[None]
            dt = ti.min(ti.cast(stable, ti.f64), target - self._clock[None])
            if not positive_finite(stable, self.real):
                first = STEP_DONE
                self._stopped_at[None] = BAD_TIME_STEP
        self._dt[None] = dt
        return first

    @ti.func
    def _open(self, start, stage):
        # A stage runs if the step resumes there (the lists were just rebuilt) or the
        # stages before it ran and left the lists current.
        if stage == start:
            self._live[None] = 1
        elif self._live[None] == 1 and self.neighbourhood.sort_due[None] == 1:
            self._live[None] = 0
            self._stopped_at[None] = stage

    @ti.func
    def _half_drift(self, dt, live):
        # x^{n+1/2}, rho^{n+1/2}, h^{n+1/2} and the EOS there; the largest h sets the
        # neighbour search.
        if live:
            self.neighbourhood.restart_widest()
        ti.loop_config(serialize=ti.static(serial_loops()))
        for i in range(self.fluid.n * live):
            rho, rate = self.fluid.density[i], self.fluid.density_rate[i]
            h = half_step_smoothing_length(self.fluid.smoothing_length[i], dt, rate, rho)
            self.fluid.smoothing_length[i] = h
            self.neighbourhood.widen(h)
            rho_half = rho + 0.5 * dt * rate
            self.fluid.density[i] = rho_half
            self.terms.update_particle(self.fluid, i)
            advection = self.fluid.advection_velocity[i]
            self.neighbourhood.displace(i, 0.5 * dt * advection)
            if ti.static(self.budget):
                p_old = self.terms.eos.pressure(rho, self.fluid.rest_density[i])
                self._book_compression(i, dt, rho, p_old, rho_half, self.fluid.pressure[i])
                # the drift's lift by the XSPH correction, dt/2 (v^ - v^n)
                # (read whole: reading a component straight from a field element,
                # velocity[i].y, made this loop 3 times slower; docs/performance.md 0.7.1)
                v_n = self.fluid.velocity[i]
                xsph_z = ti.cast(advection.y, ti.f64) - ti.cast(v_n.y, ti.f64)
                self._book_lift(i, XSPH_TERM, 0.5 * ti.cast(dt, ti.f64) * xsph_z)

    @ti.func
    def _kick_and_drift(self, dt, damping, live):
        # v^{n+1} = v^n + dt F^{n+1/2} (damped while settling); x += dt/2 v^{n+1}.
        ti.loop_config(serialize=ti.static(serial_loops()))
        for i in range(self.fluid.n * live):
            v_old = self.fluid.velocity[i]
            v = (v_old + dt * self.fluid.acceleration[i]) * (1.0 - damping)
            self.fluid.velocity[i] = v
            self.neighbourhood.displace(i, 0.5 * dt * v)
            if ti.static(self.budget):
                v_mean = 0.5 * (ti.cast(v_old, ti.f64) + ti.cast(v, ti.f64))
                self._book_force_work(i, dt, v_mean)

    @ti.func
    def _book_force_work(self, i, dt, v_mean):
        # Energy budget: each force term's work m dt a_k . v_mean, and the body force's
        # work plus the potential energy gained along v_mean (energy_budget).
        m_dt = ti.cast(self.fluid.mass[i], ti.f64) * ti.cast(dt, ti.f64)
        work = self.fluid.term_work[i]
        power = ti.cast(self.fluid.term_acceleration[i], ti.f64) @ v_mean
        for k in ti.static(range(len(FORCE_TERMS))):
            work[k] += m_dt * power[k]
        body = ti.cast(
            self.terms.momentum_pressure.body_acceleration(self.fluid.density[i]), ti.f64
        )
        work[HYDROSTATIC_TERM] += m_dt * ((body.y + self.gravity) * v_mean.y + body.x * v_mean.x)
        self.fluid.term_work[i] = work

    @ti.func
    def _book_lift(self, i, term: ti.template(), dz):
        # Energy budget: the potential energy m g dz a drift of dz (m) not made with the
        # velocity gives particle i, booked to ``term``.
        # (read and written, not "+=": on a field that would be an atomic add)
        work = self.fluid.term_work[i]
        work[term] += ti.cast(self.fluid.mass[i], ti.f64) * self.gravity * dz
        self.fluid.term_work[i] = work

    @ti.func
    def _book_velocity_change(self, i, term: ti.template(), v_old, v_new):
        # Energy budget: the kinetic energy m (|v'|^2 - |v|^2) / 2 a velocity change
        # not made by a force gives particle i, booked to ``term``.
        v_old64, v_new64 = ti.cast(v_old, ti.f64), ti.cast(v_new, ti.f64)
        work = self.fluid.term_work[i]
        work[term] += (
            0.5
            * ti.cast(self.fluid.mass[i], ti.f64)
            * (v_new64.dot(v_new64) - v_old64.dot(v_old64))
        )
        self.fluid.term_work[i] = work

    @ti.func
    def _book_compression(self, i, dt, rho_old, p_old, rho_new, p_new):
        # Energy budget: the compression energy m w drho of a half step's density change
        # drho = dt/2 D, w the trapezoidal mean of p/rho^2, split between the continuity
        # rate and the density diffusion's share of D (energy_budget).
        p_old64, p_new64 = ti.cast(p_old, ti.f64), ti.cast(p_new, ti.f64)
        rho_old64, rho_new64 = ti.cast(rho_old, ti.f64), ti.cast(rho_new, ti.f64)
        w = 0.5 * (p_old64 / (rho_old64 * rho_old64) + p_new64 / (rho_new64 * rho_new64))
        m_w_dt = ti.cast(self.fluid.mass[i], ti.f64) * w * 0.5 * ti.cast(dt, ti.f64)
        diffusion = ti.cast(self.fluid.diffusion_rate[i], ti.f64)
        work = self.fluid.term_work[i]
        work[COMPRESSION_TERM] += m_w_dt * (ti.cast(self.fluid.density_rate[i], ti.f64) - diffusion)
        work[DIFFUSION_TERM] += m_w_dt * diffusion
        self.fluid.term_work[i] = work

    @ti.func
    def _finish(self, dt, live):
        # XSPH shift (and particle shifting), rho^{n+1} = rho^{n+1/2} + dt/2 D^{n+1},
        # h^{n+1}; store v^ = v + eps xi; and the next step's dt from the new state.
        if live:
            self._time_step[None] = 1.0e30
        ti.loop_config(serialize=ti.static(serial_loops()))
        for i in range(self.fluid.n * live):
            xsph = self.terms.xsph.velocity_correction(self.fluid.xsph_sum[i])
            shift = 0.5 * dt * xsph
            if ti.static(self.budget):
                self._book_lift(i, XSPH_TERM, 0.5 * ti.cast(dt, ti.f64) * ti.cast(xsph.y, ti.f64))
            if ti.static(self.terms.shifting.active):
                v = self.fluid.velocity[i]
                shifting = self.terms.shifting.shift(
                    self.fluid.smoothing_length[i],
                    v.norm(),
                    dt,
                    self.fluid.concentration_gradient[i],
                )
                shift += shifting
                if ti.static(self.budget):
                    self._book_lift(i, SHIFTING_TERM, ti.cast(shifting.y, ti.f64))
                if ti.static(self.terms.shifting.corrects_velocity):
                    v_new = shifted_velocity(v, self.fluid.velocity_gradient[i], shifting)
                    self.fluid.velocity[i] = v_new
                    if ti.static(self.budget):
                        self._book_velocity_change(i, SHIFTING_TERM, v, v_new)
            self.neighbourhood.displace(i, shift)
            rho_half = self.fluid.density[i]
            rho_new = rho_half + 0.5 * dt * self.fluid.density_rate[i]
            self.fluid.density[i] = rho_new
            if ti.static(self.budget):
                p_new = self.terms.eos.pressure(rho_new, self.fluid.rest_density[i])
                self._book_compression(i, dt, rho_half, self.fluid.pressure[i], rho_new, p_new)
            h_new = full_step_smoothing_length(
                self.fluid.smoothing_length[i], dt, self.fluid.density_rate[i], rho_new
            )
            self.fluid.smoothing_length[i] = h_new
            self.neighbourhood.widen(h_new)
            self.fluid.advection_velocity[i] = self.fluid.velocity[i] + xsph
            ti.atomic_min(
                self._time_step[None],
                self.terms.time_step.of_particle(self.fluid, i, h_new, rho_new),
            )

    @ti.kernel
    def book_shepard(self, sign: float):
        """Energy budget: add ``sign m e(rho)`` to each particle's ``shepard`` term;
        called with -1 before the Shepard filter and +1 after it, it books the
        compression energy the filter adds, ``m (e(rho') - e(rho))``."""
        ti.loop_config(serialize=ti.static(serial_loops()))
        for i in range(self.fluid.n):
            rho = ti.cast(self.fluid.density[i], ti.f64)
            rest = ti.cast(self.fluid.rest_density[i], ti.f64)
            mass = ti.cast(self.fluid.mass[i], ti.f64)
            work = self.fluid.term_work[i]
            e = self.terms.eos.compression_energy(rho, rest)
            work[SHEPARD_TERM] += ti.cast(sign, ti.f64) * mass * e
            self.fluid.term_work[i] = work

    @ti.kernel
    def _advection_velocity_from_xsph(self):
        for i in range(self.fluid.n):
            self.fluid.advection_velocity[i] = self.fluid.velocity[
                i
            ] + self.terms.xsph.velocity_correction(self.fluid.xsph_sum[i])

    @ti.kernel
    def _compute_time_step(self):
        # dt = min_i of the stable steps (at the start; _finish does it after a step).
        self._time_step[None] = 1.0e30
        for i in range(self.fluid.n):
            dt = self.terms.time_step.of_particle(
                self.fluid, i, self.fluid.smoothing_length[i], self.fluid.density[i]
            )
            ti.atomic_min(self._time_step[None], dt)
