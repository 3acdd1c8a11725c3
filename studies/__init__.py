"""Predefined study files (TOML), shipped in the wheel as ``taichi_sph.studies``."""
