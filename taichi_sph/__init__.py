"""taichi-sph: two-phase weakly-compressible SPH for lock-exchange gravity currents.

Importing the package does not start Taichi; building a :class:`Solver` does.
The public API is loaded lazily::

    import taichi_sph
    result = taichi_sph.run(taichi_sph.SimulationConfig(), progress=True)
    taichi_sph.run_study("quick", out="results/quick")
    ds = taichi_sph.open_study("results/quick")

(the README's "Python" section and ``examples/`` show more).
"""

import os
from importlib import import_module

__version__ = "0.8.13"

os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "false")  # no Taichi banner, unless asked

_API = {
    "SimulationConfig": "config",
    "CaseConfig": "config",
    "SchemeConfig": "config",
    "RuntimeConfig": "config",
    "OutputConfig": "config",
    "ConfigError": "config",
    "scheme_preset": "config",
    "Solver": "solver",
    "SimulationError": "health",
    "RuntimeRestarted": "errors",
    "run": "simulation",
    "RunResult": "simulation",
    "run_study": "study",
    "load_study": "study",
    "open_study": "study",
    "write_dataset": "result_dataset",
    "read_config": "result_dataset",
    "snapshot_figure": "rendering",
}

__all__ = ["__version__", *_API]


def __getattr__(name: str):
    if name in _API:
        return getattr(import_module(f".{_API[name]}", __name__), name)
    raise AttributeError(f"module 'taichi_sph' has no attribute {name!r}")
