"""Per-particle Taichi fields (structure of arrays)."""

import numpy as np
import taichi as ti

from .energy_budget import FORCE_TERMS, PARTICLE_TERMS
from .kernel_launch import data_oriented
from .runtime import serial_loops

BUDGET_TERMS = len(PARTICLE_TERMS)

CHECKPOINT_KEYS = {"advection_velocity": "transport_velocity"}
"""Checkpoint keys of the carried fields whose names changed since version 0.3.1 (the
keys did not, so that its checkpoints resume)."""


@data_oriented
class FluidParticles:
    """Fluid particles of both phases. Rest density and mass are per particle.

    Fields (SI units): ``position``, ``velocity`` (m, m s-1),
    ``advection_velocity`` (``v + eps xi``, the XSPH-corrected velocity that moves
    particles, m s-1), ``xsph_sum`` (the XSPH sum ``xi``, m s-1),
    ``acceleration`` (m s-2), ``density``, ``rest_density`` (kg m-3),
    ``density_rate`` (kg m-3 s-1; ``diffusion_rate``: the density diffusion's share
    of it, kept for the energy budget), ``pressure`` (Pa), ``sound_speed`` (m s-1),
    ``specific_volume`` (``1/density``, m3 kg-1), ``tensile_stress`` (the tensile
    correction's ``R_k = 0.01 |p_k| / rho_k^2``, m5 kg-1 s-2, zero where ``p >= 0``),
    ``smoothing_length`` (m), ``mass`` (kg m-1), ``phase`` (:class:`ParticleKind`),
    ``concentration_gradient`` (``sum_j V_j grad W_ij``, m-1, for particle shifting),
    ``velocity_gradient`` (``d v_a / d x_b``, s-1, for the shifting's velocity
    correction),
    ``displacement`` (path length since the last neighbour sort, m),
    ``particle_id`` (index in the initial layout; stable across reordering),
    ``term_acceleration`` (row ``k``: the acceleration of force term
    ``FORCE_TERMS[k]`` in the last force pass, m s-2), ``term_work`` (entry ``k``: the
    particle's share of ``PARTICLE_TERMS[k]`` in the energy budget since gate
    removal, J m-1, double precision; :mod:`~taichi_sph.energy_budget`),
    ``budget_mass`` (a copy of ``mass`` that only the budget's per-term force sums
    read: sharing ``mass[j] * f`` with the momentum sum let fast math regroup that sum,
    which changed results at round-off; ``docs/performance.md``, version 0.5.0).
    """

    VECTORS = ("position", "velocity", "advection_velocity", "acceleration")
    SCALARS = (
        "density",
        "rest_density",
        "density_rate",
        "diffusion_rate",
        "smoothing_length",
        "mass",
        "displacement",
    )
    DERIVED = ("pressure", "sound_speed", "specific_volume", "tensile_stress")
    DERIVED_VECTORS = ("xsph_sum", "concentration_gradient")
    CARRIED_EXTRA = ("phase", "particle_id", "term_work", "budget_mass")
    """Carried fields of their own types (integers; the double-precision budget)."""

    def __init__(self, n: int, real: type) -> None:
        self.n = n
        for name in self.VECTORS:
            setattr(self, name, ti.Vector.field(2, real, n))
            setattr(self, f"_{name}_scratch", ti.Vector.field(2, real, n))
        for name in self.SCALARS:
            setattr(self, name, ti.field(real, n))
            setattr(self, f"_{name}_scratch", ti.field(real, n))
        for name in self.DERIVED:
            setattr(self, name, ti.field(real, n))
        for name in self.DERIVED_VECTORS:
            setattr(self, name, ti.Vector.field(2, real, n))
        self.phase = ti.field(ti.i32, n)
        self.particle_id = ti.field(ti.i32, n)
        self._phase_scratch = ti.field(ti.i32, n)
        self._particle_id_scratch = ti.field(ti.i32, n)
        self.budget_mass = ti.field(real, n)
        self._budget_mass_scratch = ti.field(real, n)
        self.term_acceleration = ti.Matrix.field(len(FORCE_TERMS), 2, real, n)
        self.velocity_gradient = ti.Matrix.field(2, 2, real, n)
        self.term_work = ti.Vector.field(len(PARTICLE_TERMS), ti.f64, n)
        self._term_work_scratch = ti.Vector.field(len(PARTICLE_TERMS), ti.f64, n)
        self.scratch_density = ti.field(real, n)
        self._dtype = np.float64 if real == ti.f64 else np.float32
        carried = self.VECTORS + self.SCALARS + self.CARRIED_EXTRA
        self._carried = [getattr(self, name) for name in carried]
        self._scratch = [getattr(self, f"_{name}_scratch") for name in carried]

    def carried_fields(self) -> dict:
        """The fields that carry state from step to step, by name."""
        names = self.VECTORS + self.SCALARS + self.CARRIED_EXTRA
        return dict(zip(names, self._carried, strict=True))

    def state(self) -> dict[str, np.ndarray]:
        """The carried fields in slot order, by checkpoint key (:data:`CHECKPOINT_KEYS`)."""
        names = tuple(self.carried_fields())
        arrays = self._read(names, by_id=False)
        return {CHECKPOINT_KEYS.get(name, name): arrays[name] for name in names}

    def restore(self, state: dict[str, np.ndarray]) -> None:
        """Continue from :meth:`state`."""
        self.load(
            **{name: state[CHECKPOINT_KEYS.get(name, name)] for name in self.carried_fields()}
        )

    @ti.kernel
    def clear_term_work(self):
        """Start every particle's energy budget from zero."""
        for i in range(self.n):
            self.term_work[i] = ti.Vector.zero(ti.f64, BUDGET_TERMS)

    def total_term_work(self) -> np.ndarray:
        """The budget's terms summed over the particles in initial order (so the sum is
        the same whatever the slot order), J m-1, shape (len(PARTICLE_TERMS),)."""
        return self.to_numpy(("term_work",))["term_work"].sum(axis=0)

    @ti.func
    def gather(self, order: ti.template()):
        """Copy every carried field into its scratch so that scratch slot ``k`` holds
        particle ``order[k]`` (a parallel loop); :meth:`put_back`, slot by slot in a
        later loop, completes the reordering."""
        ti.loop_config(serialize=ti.static(serial_loops()))
        for k in range(self.n):
            src = order[k]
            for m in ti.static(range(len(self._carried))):
                self._scratch[m][k] = self._carried[m][src]

    @ti.func
    def put_back(self, k):
        """Slot ``k`` of every carried field from the scratch that :meth:`gather` filled."""
        for m in ti.static(range(len(self._carried))):
            self._carried[m][k] = self._scratch[m][k]

    def load_at_rest(self, state) -> None:
        """Load an :class:`~taichi_sph.initial_conditions.InitialState`, at rest."""
        n, zeros = self.n, np.zeros_like(state.position)
        self.load(
            position=state.position,
            velocity=zeros,
            advection_velocity=zeros,
            acceleration=zeros,
            density=state.density,
            rest_density=state.rest_density,
            density_rate=np.zeros(n),
            diffusion_rate=np.zeros(n),
            smoothing_length=state.smoothing_length,
            mass=state.mass,
            budget_mass=state.mass,
            phase=state.phase.astype(np.int32),
            particle_id=np.arange(n, dtype=np.int32),
        )

    def load(self, **arrays: np.ndarray) -> None:
        """Copy numpy arrays into the fields slot by slot: in initial order only until
        the first sort (:meth:`to_numpy` reads back in initial order at any time)."""
        for layout, packed in self._packings(tuple(arrays)):
            for name, (_, first, shape) in layout.items():
                width = _columns(shape)
                packed[:, first : first + width] = np.reshape(arrays[name], (self.n, width))
            self._copy_in(tuple(layout.values()), packed)

    def to_numpy(self, names: tuple[str, ...]) -> dict[str, np.ndarray]:
        """Named fields as numpy arrays, back in the initial particle order."""
        return self._read(names, by_id=True)

    def _read(self, names: tuple[str, ...], by_id: bool) -> dict[str, np.ndarray]:
        """Named fields as numpy arrays, in initial order (``by_id``) or slot order."""
        out = {}
        for layout, packed in self._packings(names):
            self._copy_out(tuple(layout.values()), by_id, packed)
            for name, (_, first, shape) in layout.items():
                out[name] = packed[:, first : first + _columns(shape)].reshape((self.n, *shape))
        return out

    def _packings(self, names: tuple[str, ...]) -> list[tuple[dict, np.ndarray]]:
        """The fields ``names`` packed side by side, one array of columns per element
        type (so one copy kernel per type, where each field's own ``to_numpy`` or
        ``from_numpy`` compiles one per field): ``({name: (field, first column, element
        shape)}, array)`` for each type."""
        by_type: dict = {}
        for name in names:
            field = getattr(self, name)
            by_type.setdefault(field.dtype, {})[name] = (field, _element_shape(field))
        packings = []
        for dtype, fields in by_type.items():
            layout, first = {}, 0
            for name, (field, shape) in fields.items():
                layout[name] = (field, first, shape)
                first += _columns(shape)
            packings.append((layout, np.empty((self.n, first), _NUMPY_TYPES[dtype])))
        return packings

    @ti.kernel
    def _copy_out(self, layout: ti.template(), by_id: ti.template(), out: ti.types.ndarray()):
        """Each field of ``layout`` into its columns of ``out`` (row-major within an
        element), in row ``particle_id`` (``by_id``) or in its slot's row."""
        for i in range(self.n):
            row = i
            if ti.static(by_id):
                row = self.particle_id[i]
            for m in ti.static(range(len(layout))):
                field, first, shape = ti.static(layout[m][0], layout[m][1], layout[m][2])
                if ti.static(len(shape) == 0):
                    out[row, first] = field[i]
                elif ti.static(len(shape) == 1):
                    for k in ti.static(range(shape[0])):
                        out[row, first + k] = field[i][k]
                else:
                    for r, c in ti.static(ti.ndrange(shape[0], shape[1])):
                        out[row, first + r * shape[1] + c] = field[i][r, c]

    @ti.kernel
    def _copy_in(self, layout: ti.template(), packed: ti.types.ndarray()):
        """The reverse of :meth:`_copy_out`, slot by slot: each field of ``layout`` from
        its columns of ``packed``."""
        for i in range(self.n):
            for m in ti.static(range(len(layout))):
                field, first, shape = ti.static(layout[m][0], layout[m][1], layout[m][2])
                if ti.static(len(shape) == 0):
                    field[i] = packed[i, first]
                elif ti.static(len(shape) == 1):
                    for k in ti.static(range(shape[0])):
                        field[i][k] = packed[i, first + k]
                else:
                    for r, c in ti.static(ti.ndrange(shape[0], shape[1])):
                        field[i][r, c] = packed[i, first + r * shape[1] + c]


def _element_shape(field) -> tuple[int, ...]:
    """The shape of one element of a Taichi field: ``()``, ``(n,)`` or ``(n, m)``."""
    if not hasattr(field, "ndim"):
        return ()
    return (field.n,) if field.ndim == 1 else (field.n, field.m)


def _columns(shape: tuple[int, ...]) -> int:
    """Columns one element of ``shape`` takes when packed (1 for a scalar)."""
    return int(np.prod(shape, dtype=int))


_NUMPY_TYPES = {ti.f32: np.float32, ti.f64: np.float64, ti.i32: np.int32}
"""The numpy element type of each Taichi one the particles' fields use."""


@data_oriented
class FixedParticles:
    """Fixed wall particles: positions only (m), the first ``n`` of ``capacity`` active."""

    def __init__(self, capacity: int, real: type) -> None:
        self.capacity = capacity
        self.n = 0
        self._dtype = np.float64 if real == ti.f64 else np.float32
        self.position = ti.Vector.field(2, real, max(capacity, 1))
        self._position_scratch = ti.Vector.field(2, real, max(capacity, 1))

    def load(self, position: np.ndarray) -> None:
        """Replace the active particles by ``position`` (m, shape (n, 2))."""
        if len(position) > self.capacity:
            raise ValueError("more wall particles than allocated")
        self.n = len(position)
        padded = np.zeros((max(self.capacity, 1), 2))
        padded[: self.n] = position
        self.position.from_numpy(padded.astype(self._dtype))

    @ti.kernel
    def reorder(self, order: ti.template(), n: ti.i32):
        """Permute the first ``n`` positions by ``order``."""
        for k in range(n):
            self._position_scratch[k] = self.position[order[k]]
        for k in range(n):
            self.position[k] = self._position_scratch[k]
