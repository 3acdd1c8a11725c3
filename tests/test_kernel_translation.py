"""Taichi's translation with what depends only on the source kept once per process
(``kernel_translation``): the same kernels, the same error messages."""

import contextlib
import textwrap

import pytest
import taichi as ti
from taichi.lang import kernel_impl
from taichi.lang.ast.ast_transformer_utils import ASTTransformerContext

from taichi_sph import kernel_translation, runtime
from taichi_sph.config import RuntimeConfig


@contextlib.contextmanager
def taichis_own_translation():
    """Taichi's own formatting and source reading while the block runs."""
    kept = (
        ASTTransformerContext.get_pos_info,
        kernel_impl.getsourcelines,
        kernel_impl.getsourcefile,
        kernel_impl.textwrap,
    )
    ASTTransformerContext.get_pos_info = kept[0].formats
    kernel_impl.getsourcelines, kernel_impl.getsourcefile = kept[1].reads, kept[2].reads
    kernel_impl.textwrap = textwrap
    try:
        yield
    finally:
        ASTTransformerContext.get_pos_info = kept[0]
        kernel_impl.getsourcelines, kernel_impl.getsourcefile, kernel_impl.textwrap = kept[1:]


def test_remembered_translation_leaves_taichis_error_messages_as_they_were():
    # A translation error must read the same as with Taichi's own formatting and source
    # reading, the first time and when remembered.
    runtime.init(RuntimeConfig())
    assert getattr(ASTTransformerContext.get_pos_info, "remembers", False)
    assert getattr(kernel_impl.getsourcelines, "remembers", False)

    @ti.func
    def doubled():
        return not_a_name_anywhere * 2.0  # noqa: F821 (the error under test)

    @ti.kernel
    def broken() -> ti.f32:
        return doubled()

    def message() -> str:
        with pytest.raises(ti.TaichiCompilationError) as error:
            broken()
        return str(error.value)

    first, remembered = message(), message()
    with taichis_own_translation():
        taichis_own = message()
    assert first == remembered == taichis_own
    assert "test_kernel_translation.py" in first and "^" in first
    assert "not_a_name_anywhere" in first


def test_each_function_is_read_as_its_own_source():
    # The sources are kept per function object: two kernels of the same name, each
    # translated after the other was, run their own bodies.
    runtime.init(RuntimeConfig())

    def first():
        @ti.kernel
        def value() -> ti.i32:
            return 1

        return value

    def second():
        @ti.kernel
        def value() -> ti.i32:
            return 2

        return value

    assert (first()(), second()(), first()()) == (1, 2, 1)


def test_remembered_sources_are_taichis_and_a_caller_cannot_change_them():
    runtime.init(RuntimeConfig())
    read = kernel_impl.getsourcelines
    lines, start = read(test_each_function_is_read_as_its_own_source)
    assert (lines, start) == read.reads(test_each_function_is_read_as_its_own_source)
    lines.clear()
    assert read(test_each_function_is_read_as_its_own_source)[0]
    line = "    x = 1  # a line\n"
    assert kernel_impl.textwrap.fill(line, tabsize=4, width=9999) == textwrap.fill(
        line, tabsize=4, width=9999
    )
    assert kernel_impl.textwrap.dedent is textwrap.dedent


def test_installing_twice_changes_nothing():
    runtime.init(RuntimeConfig())
    installed = (
        ASTTransformerContext.get_pos_info,
        kernel_impl.getsourcelines,
        kernel_impl.getsourcefile,
        kernel_impl.textwrap,
    )
    kernel_translation.remember()
    assert installed == (
        ASTTransformerContext.get_pos_info,
        kernel_impl.getsourcelines,
        kernel_impl.getsourcefile,
        kernel_impl.textwrap,
    )
