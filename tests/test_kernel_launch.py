"""A kernel launched again without Taichi's per-call work in Python (``kernel_launch``):
the same results as Taichi's own call, Taichi's own errors, and Taichi's own call
wherever the short path does not apply."""

import numpy as np
import pytest
import taichi as ti
from taichi.lang.exception import TaichiRuntimeTypeError

from taichi_sph import runtime
from taichi_sph.config import RuntimeConfig
from taichi_sph.kernel_launch import Launcher, data_oriented


@ti.data_oriented
class Counter:
    """A field of counts; ``add`` adds to it what a template object gives."""

    def __init__(self, n: int) -> None:
        self.counts = ti.field(ti.f64, n)

    @ti.kernel
    def add(self, source: ti.template(), scale: ti.f64, first: ti.i32) -> ti.i32:
        touched = 0
        for i in range(first, self.counts.shape[0]):
            self.counts[i] += scale * source.weight(i)
            touched += 1
        return touched

    @ti.kernel
    def add_array(self, source: ti.template(), values: ti.types.ndarray()):
        for i in range(self.counts.shape[0]):
            self.counts[i] += values[i] * source.weight(i)

    @ti.kernel
    def bump(self, source: ti.template(), by: ti.f64):
        for i in range(self.counts.shape[0]):
            self.counts[i] += by * source.weight(i)


@ti.data_oriented
class Weights:
    def __init__(self, factor: float) -> None:
        self.factor = factor

    @ti.func
    def weight(self, i):
        return self.factor * (i + 1)


def calls_to_taichi(monkeypatch) -> list:
    """Count the calls that go through Taichi's own ``Kernel.__call__``."""
    from taichi.lang import kernel_impl

    calls = []
    own = kernel_impl.Kernel.__call__

    def counted(kernel, *args, **kwargs):
        calls.append(kernel.func.__name__)
        return own(kernel, *args, **kwargs)

    monkeypatch.setattr(kernel_impl.Kernel, "__call__", counted)
    return calls


def test_a_launcher_gives_what_taichis_call_gives_and_calls_taichi_once(monkeypatch):
    runtime.init(RuntimeConfig(threads=1))
    mine, theirs, weights = Counter(16), Counter(16), Weights(0.5)
    calls = calls_to_taichi(monkeypatch)
    launch = Launcher(mine.add, weights)
    for k, (scale, first) in enumerate([(1.0, 0), (0.25, 3), (np.float32(2.0), np.int64(15))]):
        assert launch(scale, first) == theirs.add(weights, scale, first) == 16 - first
        assert np.array_equal(mine.counts.to_numpy(), theirs.counts.to_numpy())
        assert calls.count("add") == k + 2  # the launcher's first call, then Taichi's only
    assert launch.templates == (weights,)


def test_a_launcher_raises_taichis_errors_for_arguments_of_the_wrong_type():
    runtime.init(RuntimeConfig(threads=1))
    counter, weights = Counter(4), Weights(1.0)
    launch = Launcher(counter.add, weights)
    launch(1.0, 0)
    with pytest.raises(TaichiRuntimeTypeError) as raised:
        launch(1.0, 0.5)  # a float for an integer
    with pytest.raises(TaichiRuntimeTypeError) as taichis:
        counter.add(weights, 1.0, 0.5)
    assert str(raised.value).split("(type")[0] == str(taichis.value).split("(type")[0]
    with pytest.raises(TypeError):
        launch(1.0)
    assert np.array_equal(counter.counts.to_numpy(), [1.0, 2.0, 3.0, 4.0])  # nothing more


def test_a_kernel_the_short_path_cannot_launch_goes_through_taichi_every_time(monkeypatch):
    runtime.init(RuntimeConfig(threads=1))
    counter, weights = Counter(3), Weights(1.0)
    calls = calls_to_taichi(monkeypatch)
    launch = Launcher(counter.add_array, weights)
    for _ in range(3):
        assert launch(np.ones(3)) is None
    assert calls == ["add_array"] * 3
    assert np.array_equal(counter.counts.to_numpy(), [3.0, 6.0, 9.0])


def test_a_launcher_without_a_return_value_and_across_a_new_runtime(monkeypatch):
    # After ti.init starts another runtime the prepared kernel belongs to the old one:
    # the launcher goes through Taichi again (and prepares anew for the new objects).
    runtime.init(RuntimeConfig(threads=1))
    counter, weights = Counter(2), Weights(2.0)
    launch = Launcher(counter.bump, weights)
    assert launch(1.0) is None and launch(1.0) is None
    assert np.array_equal(counter.counts.to_numpy(), [4.0, 8.0])
    runtime.reset()
    runtime.init(RuntimeConfig(threads=1))
    counter = Counter(2)
    calls = calls_to_taichi(monkeypatch)
    fresh = Launcher(counter.bump, weights)
    fresh(0.5)
    fresh(0.5)
    assert calls == ["bump"]
    assert np.array_equal(counter.counts.to_numpy(), [2.0, 4.0])


def two_classes(decorate):
    """A base and a derived class, decorated with ``decorate``: kernels (own and
    inherited), a property, a static method, methods and plain attributes."""

    @decorate
    class Base:
        def __init__(self) -> None:
            self.values = ti.field(ti.i32, 3)
            self.count = 3

        @ti.kernel
        def fill(self, value: ti.i32):
            for i in range(3):
                self.values[i] = value

        def total(self) -> int:
            return int(self.values.to_numpy().sum())

    @decorate
    class Derived(Base):
        label = "derived"

        def __init__(self) -> None:
            super().__init__()
            self.partner = Base()

        @ti.kernel
        def double(self):
            for i in range(3):
                self.values[i] *= 2

        @property
        def doubled_total(self) -> int:
            return 2 * self.total()

        @staticmethod
        def name() -> str:
            return "derived"

    return Derived


@pytest.mark.parametrize("decorate", [ti.data_oriented, data_oriented])
def test_data_oriented_reads_every_kind_of_attribute_as_taichis_hook_does(decorate):
    runtime.init(RuntimeConfig(threads=1))
    obj = two_classes(decorate)()
    obj.fill(2)  # an inherited kernel
    obj.double()  # its own kernel
    assert obj.total() == 12 and obj.doubled_total == 24  # a method, a property
    assert obj.name() == "derived" and obj.label == "derived" and obj.count == 3
    obj.partner.fill(5)  # a kernel of an attribute that is itself data-oriented
    assert obj.partner.total() == 15 and obj.total() == 12
    stray = obj.partner.fill  # a bound kernel set on another object runs on its owner
    obj.other = stray
    obj.other(1)
    assert obj.partner.total() == 3 and obj.total() == 12
    with pytest.raises(AttributeError):
        obj.missing  # noqa: B018 (the read is the test)


def test_a_solvers_steps_and_re_sorts_launch_past_taichis_call(monkeypatch):
    # After the first of each, the step's and the re-sort's kernels are launched by their
    # launchers: a change that sent them back through Taichi's call (say, an argument
    # the short path cannot set) would show here, not only as a slower step.
    from taichi_sph.solver import Solver

    from .helpers import TINY

    solver = Solver(TINY)
    solver.settle(until=10)  # a first step and a first re-sort through Taichi
    sort, sorts = solver.neighbourhood.sort, []

    def counted_sort(then: object) -> None:
        sorts.append(solver.step_count)
        sort(then)

    solver.neighbourhood.sort = counted_sort
    calls = calls_to_taichi(monkeypatch)
    solver.settle()
    solver.remove_gate()
    solver.advance_to(0.1 * solver.parameters.time_scale)
    assert solver.step_count > 80 and len(sorts) > 5
    assert "_step_from" not in calls and "_sort_and_list" not in calls


def test_a_solver_whose_runtime_was_restarted_raises_instead_of_crashing():
    # Building a solver with other runtime settings restarts Taichi, which frees every
    # older solver's fields: touching them crashed the process (a segmentation fault or
    # an LLVM assertion, which takes a notebook's whole session with it). Now each way
    # in raises, and what the message advises, a new solver given the saved state,
    # gives that state back.
    from taichi_sph.errors import RuntimeRestarted
    from taichi_sph.solver import Solver

    from .helpers import TINY

    old = Solver(TINY)
    old.remove_gate()
    old.step()
    saved = old.save_state()
    other = Solver(TINY.replace(runtime={"precision": "f64"}))
    attempts = (  # a step, a property, two methods, a field
        old.step,
        lambda: old.time,
        old.snapshot,
        old.save_state,
        lambda: old.fluid.position.to_numpy(),
    )
    for attempt in attempts:
        with pytest.raises(RuntimeRestarted, match="restarted since"):
            attempt()
    assert old.config is TINY and old.step_count == 1  # plain attributes stay readable
    other.remove_gate()
    other.step()
    assert other.step_count == 1
    again = Solver(old.config)
    again.restore_state(saved)
    assert np.array_equal(again.save_state()["position"], saved["position"])
