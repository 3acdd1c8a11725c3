"""taichi-sph: two-phase weakly-compressible SPH for lock-exchange gravity currents.

Importing the package does not start Taichi; building a :class:`Solver` does.
The public API is loaded lazily::

    import taichi_sph
    taichi_sph.run_study("quick", out="results/quick")
    ds = taichi_sph.open_study("results/quick")
"""

import os
from importlib import import_module

__version__ = "0.4.0"

os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "false")  # no Taichi banner, unless asked

_API = {
    "SimulationConfig": "config",
    "CaseConfig": "config",
    "SchemeConfig": "config",
    "RuntimeConfig": "config",
    "OutputConfig": "config",
    "ConfigError": "config",
    "Solver": "solver",
    "run": "simulation",
    "run_study": "study",
    "load_study": "study",
    "open_study": "study",
    "write_dataset": "result_dataset",
}

__all__ = ["__version__", *_API]


def __getattr__(name: str):
    if name in _API:
        return getattr(import_module(f".{_API[name]}", __name__), name)
    raise AttributeError(f"module 'taichi_sph' has no attribute {name!r}")
