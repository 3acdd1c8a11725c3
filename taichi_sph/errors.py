"""The package's own exceptions for bad input (importable without Taichi)."""

import difflib
from collections.abc import Iterable


class ConfigError(ValueError):
    """A configuration value is missing, of the wrong type or impossible."""


class ArchUnavailable(RuntimeError):
    """The requested arch (e.g. ``cuda``) is not available on this machine."""


class RuntimeRestarted(RuntimeError):
    """An object's Taichi fields were freed: the Taichi runtime it was built in has been
    restarted since (Taichi runs one runtime per process)."""


def suggestion(wrong: str, known: Iterable[str]) -> str:
    """``" (did you mean 'x'?)"`` for the known name nearest ``wrong``, or ``""``."""
    close = difflib.get_close_matches(wrong, list(known), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def require(condition: bool, message: str) -> None:
    """Raise :class:`ConfigError` with ``message`` unless ``condition`` holds."""
    if not condition:
        raise ConfigError(message)
