"""Health checks of a run: NaN/inf, particles out of the tank, densities out of their
window, smoothing lengths past the neighbour cells, overfull neighbour lists and a
collapsing time step, each reported with the worst particles.

The solver checks at step counts that are multiples of :data:`HEALTH_CHECK_INTERVAL`
(the one schedule: the checkpoint layer keeps its last good state at the same steps)
and at every output time.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import taichi as ti

from .config import SchemeConfig
from .kernel_launch import data_oriented
from .neighbour_grid import FluidNeighbourhood
from .parameters import SMOOTHING_LENGTH_HEADROOM, Parameters
from .particles import FluidParticles
from .walls.base import TankWalls

HEALTH_CHECK_INTERVAL = 200
"""Steps between two health checks (at step counts that are multiples of it)."""

Where = Callable[[], str]
"""Says where the run is (step and time) for a failure's message; called only when a
check fails (reading the clock is a read-back from the device)."""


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


@data_oriented
class HealthMonitor:
    """Scans the fluid particles on the device and turns what it finds into a
    :class:`SimulationError` naming the worst particles (by initial index)."""

    def __init__(
        self,
        fluid: FluidParticles,
        tank_walls: TankWalls,
        scheme: SchemeConfig,
        parameters: Parameters,
        real: type,
    ) -> None:
        self.fluid = fluid
        self.tank_walls = tank_walls
        self.has_lid = tank_walls.lid is not None
        self.lid_height = tank_walls.lid if tank_walls.lid is not None else 0.0
        self.max_density_deviation = scheme.max_density_deviation
        self.max_smoothing_length = parameters.max_smoothing_length
        self._nonfinite = ti.field(ti.i32, ())
        self._outside = ti.field(ti.i32, ())
        self._worst_density = ti.field(real, ())
        self._largest_h = ti.field(real, ())

    @ti.kernel
    def _scan(self):
        self._nonfinite[None] = 0
        self._outside[None] = 0
        self._worst_density[None] = 0.0
        self._largest_h[None] = 0.0
        for i in range(self.fluid.n):
            x, v, rho, h = (
                self.fluid.position[i],
                self.fluid.velocity[i],
                self.fluid.density[i],
                self.fluid.smoothing_length[i],
            )
            total = x.sum() + v.sum() + rho + h
            if not (total == total and ti.abs(total) < 1.0e30):
                ti.atomic_add(self._nonfinite[None], 1)
            outside = (
                x.x < self.tank_walls.left
                or x.x > self.tank_walls.right
                or x.y < self.tank_walls.bed
            )
            if ti.static(self.has_lid):
                outside = outside or x.y > self.lid_height
            if outside:
                ti.atomic_add(self._outside[None], 1)
            ti.atomic_max(self._worst_density[None], ti.abs(rho / self.fluid.rest_density[i] - 1.0))
            ti.atomic_max(self._largest_h[None], h)

    def check(self, where: Where) -> None:
        """Raise :class:`SimulationError` on NaN/inf, particles out of the tank, a density
        outside the window ``|rho/rho0 - 1| <= max_density_deviation`` or a smoothing
        length beyond the neighbour cells; ``where()`` (step and time) ends the message."""
        self._scan()
        n = self.fluid.n
        if self._nonfinite[None] > 0:
            state = self._particle_state()
            finite = np.ones(n, dtype=bool)
            for name in ("position", "velocity", "density", "smoothing_length"):
                values = state[name].reshape(n, -1)
                finite &= np.isfinite(values).all(axis=1) & (np.abs(values) < 1.0e30).all(axis=1)
            raise self.failure(
                f"{self._nonfinite[None]} particle(s) with NaN/inf state",
                "nonfinite",
                np.zeros(n),
                ~finite,
                where,
            )
        if self._outside[None] > 0:
            state = self._particle_state()
            x, z = state["position"][:, 0], state["position"][:, 1]
            walls = self.tank_walls
            beyond = np.maximum.reduce(
                [walls.left - x, x - walls.right, walls.bed - z]
                + ([z - self.lid_height] if self.has_lid else [])
            )
            raise self.failure(
                f"{self._outside[None]} particle(s) left the tank",
                "outside",
                beyond,
                beyond > 0,
                where,
            )
        worst = float(self._worst_density[None])
        if worst > self.max_density_deviation:
            state = self._particle_state()
            deviation = np.abs(state["density"] / state["rest_density"] - 1.0)
            raise self.failure(
                f"density deviates {100 * worst:.1f} % from rest (window "
                f"{100 * self.max_density_deviation:.0f} %)",
                "density",
                deviation,
                deviation > self.max_density_deviation,
                where,
            )
        if float(self._largest_h[None]) > self.max_smoothing_length:
            self.smoothing_length_failure(where)

    def smoothing_length_failure(self, where: Where) -> None:
        """Raise the error of a smoothing length grown past the neighbour cells."""
        h = self._particle_state()["smoothing_length"]
        raise self.failure(
            f"smoothing length grew past {SMOOTHING_LENGTH_HEADROOM} h0",
            "smoothing_length",
            h,
            h > self.max_smoothing_length,
            where,
        )

    def check_neighbour_lists(self, neighbourhood: FluidNeighbourhood, where: Where) -> None:
        """Raise if the longest neighbour list at the last build exceeds the lists' room."""
        most, room = neighbourhood.longest_list(), neighbourhood.lists.capacity
        if most > room:
            counts = neighbourhood.counts_by_particle()
            raise self.failure(
                f"{most} particles within {neighbourhood.list_radius:.3g} m of one particle (the "
                f"neighbour lists have room for {room}: the particles have clustered)",
                "neighbours",
                counts,
                counts > room,
                where,
            )

    def check_time_step(self, dt: float, courant_factor: float, where: Where) -> None:
        """Raise if the time step ``dt`` (s) is not a positive number, naming the particles
        whose Courant limit (from the current sound speeds) is smallest."""
        if not np.isfinite(dt) or dt <= 0.0:
            state = self.fluid.to_numpy(("smoothing_length", "sound_speed"))
            with np.errstate(all="ignore"):
                limit = courant_factor * state["smoothing_length"] / (2.0 * state["sound_speed"])
            badness = np.where(np.isfinite(limit) & (limit > 0), -limit, np.inf)
            raise self.failure(
                f"time step collapsed to {dt!r} s", "time_step", badness, badness > -np.inf, where
            )

    def _particle_state(self) -> dict[str, np.ndarray]:
        return self.fluid.to_numpy(
            ("position", "velocity", "density", "rest_density", "smoothing_length")
        )

    def failure(
        self,
        what: str,
        quantity: str,
        badness: np.ndarray,
        offending: np.ndarray,
        where: Where,
        shown: int = 3,
    ) -> SimulationError:
        """A :class:`SimulationError` saying ``what`` happened ``where()``, naming the
        ``shown`` worst offending particles (initial index, position, density, speed,
        smoothing length)."""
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
        first = f"; first offending particle(s): {'; '.join(described)}" if described else ""
        return SimulationError(f"{what} {where()}{first}", quantity, tuple(int(i) for i in ids))
