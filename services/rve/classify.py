"""Internal and peripheral disks, and the considered contacts (docs/method.md §3 step 5).

*Peripheral* disks touch a wall; *internal* disks touch none. *Considered contacts* are
disk–disk contacts with at least one internal disk: wall contacts and peripheral–peripheral
contacts are discarded.
"""
from __future__ import annotations

import numpy as np

from ..dem.walls import wall_distances


def touches_wall(x: np.ndarray, radius: np.ndarray, wall_pos: np.ndarray) -> np.ndarray:
    """Bool [n]: the disk overlaps one of the walls (x_lo, x_hi, y_lo, y_hi), m."""
    h = wall_distances(x, wall_pos)
    return np.any(h < radius[:, None], axis=1)


def considered(pairs: np.ndarray, internal: np.ndarray) -> np.ndarray:
    """Bool [m]: the contact pair (int [m, 2]) has at least one internal disk."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    return internal[pairs[:, 0]] | internal[pairs[:, 1]]
