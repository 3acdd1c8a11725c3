"""The clock and the time step stay on the device (``MidpointIntegrator``): a step takes
the stable step there, at most what is left to the target, and says when the clock got
there. These tests check that this gives what the host clock of 0.7.2 gave (the stable
step read back, cut to the time left, summed in double precision): the same steps,
the same output times and the same bits."""

import numpy as np
import pytest
import taichi as ti

from taichi_sph import runtime
from taichi_sph.config import RuntimeConfig
from taichi_sph.runtime import real_type
from taichi_sph.solver import Solver
from taichi_sph.time_integration import positive_finite

from .test_bitwise_golden import variant_config

OUTPUT_TIMES = (0.013, 0.02, 0.0305)
"""s: none a whole number of steps, so each output's last step is cut short."""


def advance_with_host_clock(solver: Solver, target: float) -> int:
    """0.7.2's ``advance_to``: the host reads the stable step, cuts it to the time left,
    passes it in and sums it; returns the steps taken."""
    time, taken = solver.time, 0
    while time < target - 1e-12 * max(1.0, target):
        dt = min(solver.time_step(), target - time)
        solver.step(dt)
        time += dt
        taken += 1
        assert solver.time == time  # the device sums the very same doubles
    solver.time = target
    return taken


def state_bits(solver: Solver) -> dict[str, bytes]:
    """The solver's checkpoint state, bit for bit."""
    return {name: values.tobytes() for name, values in solver.save_state().items()}


@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_the_device_clock_takes_the_host_clocks_steps_to_each_output_time(precision):
    device = Solver(variant_config("improved-0.7", precision, 1))
    host = Solver(variant_config("improved-0.7", precision, 1))
    for solver in (device, host):
        solver.remove_gate()
    for target in OUTPUT_TIMES:
        stable = device.time_step()
        taken = device.advance_to(target)
        assert taken == advance_with_host_clock(host, target)
        assert taken > 1 and stable > 0
        assert device.time == host.time == target
        assert state_bits(device) == state_bits(host)
    # a target the clock is already at takes no step
    assert device.advance_to(OUTPUT_TIMES[-1]) == 0


@pytest.fixture(scope="module")
def paper_solver() -> Solver:
    """A paper-preset solver of the golden runs' case, in f64, before any step."""
    return Solver(variant_config("paper", "f64", 1))


def test_settling_steps_leave_the_clock_alone(paper_solver):
    solver = paper_solver
    solver.settle(until=3)
    assert solver.settled_steps == 3 and solver.time == 0.0


@pytest.mark.parametrize("dt", [0.0, -1e-4, float("nan"), float("inf")])
def test_a_given_time_step_must_be_a_positive_number(paper_solver, dt):
    with pytest.raises(ValueError, match="give a positive number"):
        paper_solver.step(dt)


@pytest.mark.parametrize("precision", ["f32", "f64"])
def test_positive_finite_reads_the_bits(precision):
    # fast math may fold "x == x" or "x < inf" away, so the device's test of the stable
    # step reads the sign and exponent bits instead
    runtime.init(RuntimeConfig(precision=precision, threads=1))
    real = real_type(precision)
    dtype = np.float32 if precision == "f32" else np.float64
    tiny = float(np.finfo(dtype).tiny)  # the smallest normal number (the CPU flushes subnormals)
    values = [1.0, 2.5e-4, tiny, 0.0, -0.0, -1.0, float("inf"), -float("inf"), float("nan")]
    n = len(values)
    field = ti.field(real, n)
    answer = ti.field(ti.i32, n)
    field.from_numpy(np.array(values, dtype=dtype))

    @ti.kernel
    def check():
        for i in range(n):
            answer[i] = ti.cast(positive_finite(field[i], real), ti.i32)

    check()
    assert answer.to_numpy().tolist() == [1, 1, 1, 0, 0, 0, 0, 0, 0]
