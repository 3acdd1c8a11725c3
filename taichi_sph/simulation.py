"""One run: connects the solver, the diagnostics and the result file.

The solver knows nothing of files or progress; this layer settles it, removes
the gate, advances it to each output time, turns snapshots into diagnostics
and builds the DATASET.md dataset.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from . import diagnostics as diag
from . import runtime
from .cases import case_of
from .checkpoint import Checkpoint, Checkpointer, CheckpointPolicy, check_resumable
from .config import SimulationConfig
from .health import SimulationError
from .interruption import INTERRUPTED, Interrupted, StopRequest
from .parameters import derive
from .preflight import check_memory
from .progress import RunProgress
from .result_dataset import RunRecord, build_run_dataset, config_attributes
from .snapshot import Snapshot, particle_arrays
from .solver import Solver

ProgressCallback = Callable[[str, float, float, int], None]
"""``progress(stage, done, total, steps)``: stage ``"settling"`` counts steps,
stage ``"running"`` counts t*."""


@dataclass(frozen=True)
class RunResult:
    """A finished, failed or interrupted run: its dataset, status and cost.

    ``checkpoint`` is the checkpoint written when the run was interrupted, or
    the last good state saved when it failed (``None`` without checkpoints).
    """

    dataset: xr.Dataset
    status: str
    steps: int
    wall_seconds: float
    checkpoint: Path | None = None

    @property
    def completed(self) -> bool:
        """True when the run reached its last output time."""
        return self.status == "completed"

    @property
    def interrupted(self) -> bool:
        """True when a stop signal ended the run early."""
        return self.status == INTERRUPTED


def geometry_of(config: SimulationConfig) -> diag.Geometry:
    """The case geometry the diagnostics need."""
    case = config.case
    return diag.Geometry(
        tank_length=case.tank_length,
        tank_depth=case.tank_depth,
        lock_depth=case_of(case).lock_depth,
        particle_spacing=case.particle_spacing,
        gravity=case.gravity,
    )


def record_output(
    record: RunRecord,
    snap: Snapshot,
    config: SimulationConfig,
    x_edges: np.ndarray,
    z_edges: np.ndarray,
) -> None:
    """Append the diagnostics of one snapshot to ``record``."""
    geometry, parameters = geometry_of(config), derive(config)
    volume, dense = snap.volume, snap.dense
    fronts, depths = diag.fronts_and_depths(snap.x, volume, dense, geometry)
    pressure, fraction = diag.kernel_profiles(
        snap.x,
        snap.z,
        volume,
        dense,
        snap.pressure,
        snap.smoothing_length,
        diag.centres(x_edges),
        diag.centres(z_edges),
    )
    record.front_position.append(fronts)
    record.current_depth.append(depths)
    record.interface_height.append(diag.layer_thickness(snap.x, volume, dense, x_edges))
    record.pressure.append(pressure)
    record.dense_fraction.append(fraction)
    record.bed_pressure.append(
        diag.bed_pressure(snap.x, snap.z, snap.density, snap.pressure, x_edges, geometry)
    )
    record.kinetic_energy.append(diag.kinetic_energy(snap.mass, snap.u, snap.w))
    record.potential_energy.append(diag.potential_energy(snap.mass, snap.z, geometry.gravity))
    record.compression_energy.append(
        diag.compression_energy(
            snap.mass,
            snap.density,
            snap.rest_density,
            parameters.reference_pressure_of(snap.rest_density),
            parameters.eos_exponent,
        )
    )
    record.buoyancy_energy.append(
        diag.buoyancy_energy(snap.mass, snap.z, dense, config.case.density_ratio, geometry.gravity)
    )
    columns = diag.interface_columns(geometry.tank_length, geometry.particle_spacing)
    rms, crossed = diag.interface_departure(
        snap.x, snap.z, volume, dense, case_of(config.case).initial_interface, columns
    )
    record.interface_rms_departure.append(rms)
    record.crossed_fraction.append(crossed)


def run(
    config: SimulationConfig,
    progress: ProgressCallback | bool | None = None,
    on_snapshot: Callable[[float, dict[str, np.ndarray]], None] | None = None,
    checkpoints: CheckpointPolicy | None = None,
    resume: Checkpoint | None = None,
    stop: StopRequest | None = None,
) -> RunResult:
    """Run one case to ``config.output.t_star_end`` and return its dataset.

    ``progress=True`` shows a live bar in a terminal or a notebook (plain lines
    elsewhere); a callable is called as ``progress(stage, done, total, steps)``.
    ``on_snapshot(t_star, particle_arrays)`` is called at each snapshot time as
    the run goes (e.g. to write PNG frames). A run that goes unstable stops and
    returns what it has with ``status = "failed: <reason>"`` (and, with
    ``checkpoints``, saves its last good state). ``checkpoints`` writes periodic
    checkpoints; ``resume`` continues from one, bit for bit (ConfigError if it
    is of another configuration). When ``stop`` is requested the run ends after
    the current step, writes a checkpoint and returns ``status = "interrupted"``.
    A checkpoint that cannot be written raises ``OSError``.
    """
    if progress is True:
        with RunProgress() as bar:
            return _run(config, bar, on_snapshot, checkpoints, resume, stop)
    return _run(config, progress or None, on_snapshot, checkpoints, resume, stop)


def _run(
    config: SimulationConfig,
    progress: ProgressCallback | None,
    on_snapshot: Callable[[float, dict[str, np.ndarray]], None] | None,
    checkpoints: CheckpointPolicy | None,
    resume: Checkpoint | None,
    stop: StopRequest | None,
) -> RunResult:
    case = config.case
    case_of(case).check_densities()
    check_memory(config)
    x_edges, z_edges = diag.profile_edges(
        case.tank_length, case.tank_depth, config.output.profile_bin
    )
    output_times = config.output.output_times()
    snapshot_times = set(config.output.snapshot_times())
    if resume is not None:
        check_resumable(resume, config)
        record = resume.record
    else:
        record = RunRecord(
            t_star=output_times,
            x=diag.centres(x_edges),
            z=diag.centres(z_edges),
            snapshot_t_star=sorted(snapshot_times),
        )
    solver = Solver(config)
    parameters = solver.parameters
    time_scale = parameters.time_scale
    if resume is not None:
        solver.restore_state(resume.solver_state)
    duties = Checkpointer(
        solver, record, checkpoints, stop, resume.wall_seconds if resume is not None else 0.0
    )
    status = "completed"
    saved: Path | None = None
    try:
        if not solver.gate_removed:
            if progress is not None:
                progress("settling", solver.settled_steps, config.scheme.settle_steps, 0)
            solver.settle(
                callback=None
                if progress is None
                else lambda done, total: progress("settling", done, total, solver.step_count),
                between_steps=duties,
            )
            solver.remove_gate()
        for t_star in output_times[record.recorded :]:
            solver.advance_to(t_star * time_scale, between_steps=duties)
            snap = solver.snapshot()
            record_output(record, snap, config, x_edges, z_edges)
            if config.output.energy_budget:
                record.term_work.append(solver.term_work())
            if t_star in snapshot_times:
                record.snapshots[t_star] = particle_arrays(snap)
                if on_snapshot is not None:
                    on_snapshot(t_star, record.snapshots[t_star])
            if progress is not None:
                progress("running", t_star, output_times[-1], solver.step_count)
    except SimulationError as error:
        status = f"failed: {error.reason}"
        saved = duties.write_last_good()
    except Interrupted:
        status = INTERRUPTED
        saved = duties.write()
    times = np.asarray(output_times[: record.recorded]) * time_scale
    fronts = np.asarray(record.front_position).reshape(-1, 2)
    speeds = np.array([diag.front_speed(times, fronts[:, k], case.tank_depth) for k in range(2)])
    wall = duties.wall_seconds
    reduced_gravity = parameters.reduced_gravity
    attrs = config_attributes(config, parameters)
    attrs.update(
        {
            "fluid_particles": solver.n_fluid,
            "boundary_particles": solver.n_boundary,
            "steps": solver.step_count,
            "wall_time": wall,
            "cpu_threads": runtime.threads_in_use(),
            "status": status,
        }
    )
    ds = build_run_dataset(config, record, attrs, speeds, time_scale, reduced_gravity)
    return RunResult(
        dataset=ds, status=status, steps=solver.step_count, wall_seconds=wall, checkpoint=saved
    )
