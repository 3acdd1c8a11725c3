"""Launching a compiled kernel again without Taichi's work in Python on every call.

Taichi 1.7 spends about 100 us in Python on each launch of a ``@ti.data_oriented``
kernel with a template argument, where the launch itself takes 2 us (the project's VM,
docs/performance.md, "Version 0.8.11"): it finds the compiled instance from the
arguments (35 us: ``isinstance`` tests on the template objects, each a lookup through
``@ti.data_oriented``'s attribute hook), then sets each argument through a chain of type
tests (40 us). A time step is one launch, so at 300 x 30 that is 5 % of a step on two
threads, and most of a small run's step.

:class:`Launcher` does that work once for a kernel with its template arguments fixed: the
first call goes through Taichi (which compiles, or loads from its cache); later calls
set the remaining arguments on a launch context and launch the same compiled kernel,
which gives the same results as Taichi's own call. Anything it does not handle (a
kernel that prints, autodiff, arguments other than numbers, a return value other than
one number, another Taichi runtime since) goes through Taichi, unless the kernel's
objects were built in a runtime that has been restarted: then it raises.

:func:`data_oriented` is ``ti.data_oriented`` with a shorter way through the attribute
hook it installs: Taichi's hook asks every attribute read from Python whether it is a
kernel, and for an attribute that is itself a ``@ti.data_oriented`` object the question
goes through that object's hook too (2.9 us to read ``solver.integrator``, 0.85 us an
integer, against 0.07 us for a plain object's attribute). Its objects also remember the
Taichi runtime they were built in: once that runtime has been restarted (which frees
every field), reading one of their kernels, properties or fields raises
:class:`~taichi_sph.errors.RuntimeRestarted`, where Taichi would crash the process.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from types import FunctionType, MethodType
from typing import Any, TypeVar

import numpy as np
import taichi as ti
from taichi.lang import impl
from taichi.lang.enums import AutodiffMode
from taichi.lang.exception import (
    TaichiCompilationError,
    TaichiRuntimeError,
    TaichiRuntimeTypeError,
    handle_exception_from_cpp,
)
from taichi.lang.field import Field
from taichi.lang.util import cook_dtype
from taichi.types import primitive_types
from taichi.types.annotations import template
from taichi.types.utils import is_signed

from .errors import RuntimeRestarted

REALS = (float, int, np.floating, np.integer)
INTEGERS = (int, np.integer)

Class = TypeVar("Class", bound=type)
KERNEL_MARK = "_is_wrapped_kernel"
"""The attribute ``ti.kernel`` sets on the function it returns (Taichi 1.7)."""
BUILT_IN = "_taichi_runtime"
"""The attribute in which an object of a :func:`data_oriented` class keeps the Taichi
runtime that was running when its ``__init__`` returned (None if none had started)."""


def ensure_alive(obj: object) -> None:
    """Raise :class:`~taichi_sph.errors.RuntimeRestarted` if ``obj`` was built in a
    Taichi runtime that has been restarted since (its fields are gone; using them would
    crash the process)."""
    try:
        born = object.__getattribute__(obj, BUILT_IN)  # past the hooks
    except AttributeError:  # not an object of a data_oriented class
        return
    if born is not None and born is not impl.get_runtime():
        raise RuntimeRestarted(
            f"this {type(obj).__name__} was built in a Taichi runtime that has been "
            f"restarted since (by a solver built with other runtime settings, or by "
            f"runtime.reset or ti.init), which freed its fields: build it again (a state "
            f"saved before, save_state() or a checkpoint, restores it)"
        )


def _current_runtime() -> object | None:
    # Taichi's runtime, if it has started
    runtime = impl.get_runtime()
    return runtime if runtime.prog is not None else None


def data_oriented(cls: Class) -> Class:
    """``ti.data_oriented(cls)``, where an attribute that cannot be a kernel is read
    without Taichi's hook asking whether it is one. Taichi's hook reads this class's
    kernels, properties and static methods, and any function or method that carries
    Taichi's kernel mark (an inherited kernel, or one set on the object). An object
    keeps the runtime running when its ``__init__`` returned; reading a kernel, a
    property or a Taichi field from it once that runtime has been restarted raises
    :class:`~taichi_sph.errors.RuntimeRestarted` (:func:`ensure_alive`)."""
    cls = ti.data_oriented(cls)
    taichis = cls.__getattribute__
    asked = {
        name
        for name, member in cls.__dict__.items()
        if isinstance(member, (property, staticmethod)) or hasattr(member, KERNEL_MARK)
    }
    # what super(cls, self).__getattribute__ finds: the next hook in the method order
    # (a base class's, installed when it was defined), or object's
    following = next(
        c.__dict__["__getattribute__"] for c in cls.__mro__[1:] if "__getattribute__" in c.__dict__
    )
    members = cls.__dict__

    def __getattribute__(self, item):
        if item in asked:
            ensure_alive(self)
            return taichis(self, item)
        value = following(self, item)
        kind = type(value)
        if kind is MethodType:  # this class's own methods are known not to be kernels
            function = value.__func__
            marked = members.get(item) is not function and hasattr(function, KERNEL_MARK)
        elif kind is FunctionType:
            marked = hasattr(value, KERNEL_MARK)
        else:
            if issubclass(kind, Field):  # (isinstance would read __class__ through a hook)
                ensure_alive(self)
            return value
        if marked:
            ensure_alive(self)
            return taichis(self, item)
        return value

    cls.__getattribute__ = __getattribute__
    build = cls.__dict__.get("__init__")
    if build is not None:

        @functools.wraps(build)
        def __init__(self, *args, **kwargs):
            build(self, *args, **kwargs)  # which may start Taichi (a solver does)
            object.__setattr__(self, BUILT_IN, _current_runtime())

        cls.__init__ = __init__
    return cls


class Launcher:
    """``kernel`` (a kernel of a ``@ti.data_oriented`` object, read as ``obj.name``)
    with its first parameters after ``self``, all templates, fixed to ``templates``;
    called with the remaining arguments, it returns what the kernel returns."""

    def __init__(self, kernel: Callable[..., Any], *templates: object) -> None:
        self._kernel = kernel
        self.templates = templates
        self._prepared: _Prepared | None = None
        self._through_taichi = False
        """True once the kernel was found to need Taichi's own call every time."""

    @classmethod
    def kept(
        cls, current: Launcher | None, owner: object, name: str, *templates: object
    ) -> Launcher:
        """``current`` if it fixes these very template objects, else a new launcher of
        ``owner``'s kernel ``name`` with them (for an owner that keeps its launcher)."""
        same = current is not None and len(current.templates) == len(templates)
        if same and all(a is b for a, b in zip(current.templates, templates, strict=True)):
            return current
        return cls(getattr(owner, name), *templates)

    def __call__(self, *values: object) -> Any:
        prepared, runtime = self._prepared, impl.get_runtime()
        if (
            prepared is not None
            and prepared.runtime is runtime
            and not (runtime.target_tape or runtime.fwd_mode_manager)
        ):
            return prepared.launch(values)
        for obj in (*self.templates, getattr(self._kernel, "_kernel_owner", None)):
            if obj is not None:
                ensure_alive(obj)
        result = self._kernel(*self.templates, *values)
        if not self._through_taichi:
            self._prepared = _prepare(self._kernel, self.templates, values)
            self._through_taichi = self._prepared is None
        return result


@dataclass(frozen=True)
class _Prepared:
    runtime: object
    """Taichi's runtime the kernel was compiled in (a new ``ti.init`` makes another)."""
    program: Any
    compiled: Any
    """The compiled kernel (Taichi's ``compile_kernel``, found in its caches)."""
    kernel: Any
    """Taichi's C++ kernel, which makes the launch contexts."""
    setters: tuple[tuple[str, type, tuple, str], ...]
    """Per remaining argument: the context's setter, the Python type it is converted to,
    the types Taichi accepts for it, and the type's name (for the error)."""
    result: str | None
    """The context's getter of the one returned number, or None."""

    def launch(self, values: tuple) -> Any:
        if len(values) != len(self.setters):
            raise TypeError(f"{len(self.setters)} argument(s) needed but {len(values)} provided")
        context = self.kernel.make_launch_context()
        for index, ((setter, convert, accepted, name), value) in enumerate(
            zip(self.setters, values, strict=True)
        ):
            if not isinstance(value, accepted):
                raise _as_taichi_raises(TaichiRuntimeTypeError.get((index,), name, type(value)))
            getattr(context, setter)((index,), convert(value))
        try:
            self.program.launch_kernel(self.compiled, context)
        except Exception as error:
            raise _as_taichi_raises(handle_exception_from_cpp(error)) from None
        if self.result is None:
            return None
        self.program.synchronize()
        return getattr(context, self.result)((0,))


def _as_taichi_raises(error: Exception) -> Exception:
    # The error as a kernel of a @ti.data_oriented object raises it (Taichi 1.7's
    # _BoundedDifferentiableMethod: its message on a line of its own).
    own = isinstance(error, (TaichiCompilationError, TaichiRuntimeError))
    if own and not impl.get_runtime().print_full_traceback:
        return type(error)("\n" + str(error))
    return error


def _prepare(kernel: Any, templates: tuple, values: tuple) -> _Prepared | None:
    # What Kernel.__call__ and Kernel.launch_kernel (Taichi 1.7) find for these
    # arguments, or None where this launch path does not apply.
    primal = getattr(kernel, "_primal", None)
    owner = getattr(kernel, "_kernel_owner", None)
    runtime = impl.get_runtime()
    if primal is None or owner is None or runtime.target_tape or runtime.fwd_mode_manager:
        return None
    if primal.autodiff_mode != AutodiffMode.NONE or primal.has_print:
        return None
    arguments = primal.arguments
    fixed = 1 + len(templates)
    if len(arguments) != fixed + len(values):
        return None
    if not all(isinstance(a.annotation, template) for a in arguments[:fixed]):
        return None
    setters = []
    for argument in arguments[fixed:]:
        setter = _setter(argument.annotation)
        if setter is None:
            return None
        setters.append(setter)
    result = None
    if primal.return_type is not None:
        if len(primal.return_type) != 1:
            return None
        result = _getter(primal.return_type[0])
        if result is None:
            return None
    key = primal.ensure_compiled(owner, *templates, *values)
    program = runtime.prog
    compiled_kernel = primal.compiled_kernels[key]
    compiled = program.compile_kernel(program.config(), program.get_device_caps(), compiled_kernel)
    return _Prepared(runtime, program, compiled, compiled_kernel, tuple(setters), result)


def _setter(annotation: Any) -> tuple[str, type, tuple, str] | None:
    # The launch context's setter for an argument of this type (as Taichi's
    # recursive_set_args), or None for anything but a number.
    if isinstance(annotation, template):
        return None
    if id(annotation) in primitive_types.real_type_ids:
        return "set_arg_float", float, REALS, _name(annotation)
    if id(annotation) in primitive_types.integer_type_ids:
        signed = is_signed(cook_dtype(annotation))
        return ("set_arg_int" if signed else "set_arg_uint"), int, INTEGERS, _name(annotation)
    return None


def _getter(annotation: Any) -> str | None:
    # The launch context's getter of a returned number of this type, or None.
    if annotation in primitive_types.integer_types:
        return "get_struct_ret_int" if is_signed(cook_dtype(annotation)) else "get_struct_ret_uint"
    if annotation in primitive_types.real_types:
        return "get_struct_ret_float"
    return None


def _name(annotation: Any) -> str:
    to_string = getattr(annotation, "to_string", None)
    return to_string() if to_string is not None else getattr(annotation, "__name__", "number")
