"""taichi-sph: two-phase weakly-compressible SPH for lock-exchange gravity currents.

Importing the package does not start Taichi; building a :class:`Solver` does.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
