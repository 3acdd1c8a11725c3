"""Theory and the paper's reported values (SCHEME.md sections 3 and 4)."""

from __future__ import annotations

import numpy as np

BENJAMIN_FROUDE = 0.5
"""Benjamin (1968): energy-conserving full-depth current, ``U / sqrt(g' H) = 1/2``."""
BENJAMIN_DEPTH = 0.5
"""... filling half the channel, ``h = H/2``."""
BENJAMIN_MAX_DISSIPATION_DEPTH = 0.347
"""Depth ratio ``h/H`` at which Benjamin's front condition peaks (``Fr_H = 0.527``)."""


def shin_froude(depth_ratio: np.ndarray | float) -> np.ndarray:
    """Shin, Dalziel & Linden (2004): ``Fr_H = U / sqrt(g' H) = 1/2 sqrt(a (2 - a))``,
    ``a = D/H``."""
    a = np.asarray(depth_ratio, dtype=float)
    return 0.5 * np.sqrt(a * (2.0 - a))


def shin_depth_over_lock(depth_ratio: np.ndarray | float) -> np.ndarray:
    """Shin et al. (2004): the current is half the lock depth, ``h/D = 1/2``."""
    return np.full_like(np.asarray(depth_ratio, dtype=float), 0.5)


def benjamin_front_froude(current_depth_ratio: np.ndarray | float) -> np.ndarray:
    """Benjamin's front condition ``Fr_H^2 = a (2 - a)(1 - a)/(1 + a)``, ``a = h/H``."""
    a = np.asarray(current_depth_ratio, dtype=float)
    return np.sqrt(np.clip(a * (2 - a) * (1 - a) / (1 + a), 0.0, None))


PAPER = {
    "froude_full_depth": 0.164 / np.sqrt(9.81 * 0.09 * 0.2),
    "speed_full_depth": 0.164,
    "speed_half_depth": 0.146,
    "depth_full": 0.092,
    "depth_half": 0.058,
    "front_half_depth": {2.55: 0.211, 4.95: 0.388},
    "experiment_front_half_depth": {2.55: 0.220, 4.95: 0.400},
}
"""The paper's s = 0.91 numbers at 300 x 30 (m, m s-1); ``experiment_*`` are Shin et al.'s."""
