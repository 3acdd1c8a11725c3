"""What Taichi's translation of a kernel recomputes, kept once per process.

Taichi's Python front end translates every kernel of every ``@ti.data_oriented``
instance anew (its offline cache keeps the machine code, keyed by what the translation
gives), and inlines each ``@ti.func`` by reading, wrapping and parsing its source again
at every call site. So each solver, and each run of a study or a test in one process,
pays for it: for the tests' 40 x 4 case with its kernels in the cache, about half of a
run's 2 s (docs/performance.md, "Version 0.8.10"). What depends
only on a function's source text is kept here and handed out again, so a translation
gives the same intermediate code, and the same error messages, as before.
:func:`remember` installs it all (``runtime.init`` calls it); each part is idempotent,
and changes nothing if this Taichi lacks what it replaces (another version).
"""

from __future__ import annotations

import functools
import textwrap
import weakref
from collections.abc import Callable

from taichi.lang import kernel_impl
from taichi.lang.ast import ast_transformer_utils


def remember() -> None:
    """Install :func:`remember_source_excerpts` and :func:`remember_function_sources`."""
    remember_source_excerpts()
    remember_function_sources()


def remember_source_excerpts() -> None:
    """Let Taichi format each kernel line's source excerpt once per process.

    Taichi's translation of a kernel formats, for every node, the excerpt its error
    messages would quote (the line, carets under the node, wrapped at 80 columns): with
    the kernels in the offline cache that was a fifth of a solver's start-up, 0.5 s of
    2.3-2.45 s (docs/performance.md, "Version 0.8.1"). An excerpt depends only on the
    node's place in the source and that source text, so the same text is kept and
    handed out again: error messages are unchanged."""
    context = getattr(ast_transformer_utils, "ASTTransformerContext", None)
    format_excerpt = getattr(context, "get_pos_info", None)
    if format_excerpt is None or getattr(format_excerpt, "remembers", False):
        return
    excerpts: dict[tuple, str] = {}

    def get_pos_info(ctx, node) -> str:
        try:
            key = (
                ctx.file,
                ctx.lineno_offset,
                ctx.indent,
                ctx.func.func.__name__,
                type(node).__name__,
                node.lineno,
                node.end_lineno,
                node.col_offset,
                node.end_col_offset,
                tuple(ctx.src[node.lineno - 1 : node.end_lineno]),
            )
        except (AttributeError, TypeError):
            return format_excerpt(ctx, node)
        excerpt = excerpts.get(key)
        if excerpt is None:
            excerpt = excerpts[key] = format_excerpt(ctx, node)
        return excerpt

    get_pos_info.remembers = True  # type: ignore[attr-defined]
    get_pos_info.formats = format_excerpt  # type: ignore[attr-defined]
    context.get_pos_info = get_pos_info


def remember_function_sources() -> None:
    """Let Taichi read each Python function's source once per process.

    Before translating a kernel or inlining a ``@ti.func``, Taichi finds the function's
    file and lines with ``inspect`` (which tokenises the file to find the function's
    end) and passes every line through ``textwrap.fill``: 357 times for one run of the
    tests' 40 x 4 case, 0.8 s of its 3.8 s under ``cProfile``. A function object's
    source cannot change while it lives (a new definition is a new object), so the file
    and lines are kept per function object, for as long as it lives, and each line's
    fill per line's text; the same text is handed out again, and translated as before."""
    read_lines = getattr(kernel_impl, "getsourcelines", None)
    read_file = getattr(kernel_impl, "getsourcefile", None)
    if read_lines is None or read_file is None or not hasattr(kernel_impl, "textwrap"):
        return
    if getattr(read_lines, "remembers", False):
        return
    kept_lines = _per_function(read_lines)

    def getsourcelines(function) -> tuple[list[str], int]:
        lines, start = kept_lines(function)
        return list(lines), start  # a fresh list: a caller may change the one it gets

    getsourcelines.remembers = True  # type: ignore[attr-defined]
    getsourcelines.reads = read_lines  # type: ignore[attr-defined]
    kernel_impl.getsourcelines = getsourcelines
    kernel_impl.getsourcefile = _per_function(read_file)
    kernel_impl.textwrap = _RememberedFills()


def _per_function(read: Callable) -> Callable:
    """``read(function)``, kept per function object while it lives (read afresh where
    the object cannot be referred to weakly)."""
    kept: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    def remembered(function):
        try:
            return kept[function]
        except KeyError:
            value = kept[function] = read(function)
            return value
        except TypeError:  # not weakly referable
            return read(function)

    remembered.reads = read  # type: ignore[attr-defined]
    return remembered


class _RememberedFills:
    """The ``textwrap`` module to Taichi's translator, with ``fill`` kept per line and
    its arguments (every other name is the module's own)."""

    fill = staticmethod(functools.lru_cache(maxsize=None)(textwrap.fill))

    def __getattr__(self, name: str):
        return getattr(textwrap, name)
