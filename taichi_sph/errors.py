"""The package's own exceptions for bad input (importable without Taichi)."""


class ConfigError(ValueError):
    """A configuration value is missing, of the wrong type or impossible."""


class ArchUnavailable(RuntimeError):
    """The requested arch (e.g. ``cuda``) is not available on this machine."""


def require(condition: bool, message: str) -> None:
    """Raise :class:`ConfigError` with ``message`` unless ``condition`` holds."""
    if not condition:
        raise ConfigError(message)
