"""Seeded random placement of disks without overlap (docs/method.md §3, step 1).

Random sequential addition on a cell grid: disks are placed largest first, each at uniform
random positions until one does not overlap any disk placed before (nor the box sides).
numba's own Mersenne Twister, seeded per call, makes a seed reproduce its layout bit for bit.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


class PlacementError(RuntimeError):
    """The disks do not fit: the box is too dense for random sequential addition."""


def box_side_for_porosity(radius: np.ndarray, porosity: float) -> float:
    """Side of the square box (m) in which the disks have box porosity ``porosity``."""
    if not 0.0 < porosity < 1.0:
        raise ValueError(f"porosity must be in (0, 1), got {porosity}")
    return math.sqrt(float(np.sum(np.pi * radius**2)) / (1.0 - porosity))


def random_placement(radius: np.ndarray, side: float, seed: int,
                     max_attempts: int = 200_000, height: float | None = None) -> np.ndarray:
    """Centres (m, [n, 2]) of disks of ``radius`` (m, [n]) in the box
    [−side/2, side/2] × [−height/2, height/2] (``height`` defaults to ``side``: a square).

    Disks are placed in decreasing radius order; the returned rows follow ``radius``.
    Raises :class:`PlacementError` if a disk finds no free spot in ``max_attempts`` tries.
    """
    radius = np.ascontiguousarray(radius, dtype=np.float64)
    height = side if height is None else height
    order = np.argsort(-radius, kind="stable")
    placed, failed = _place(radius[order], float(side), float(height), int(seed),
                            int(max_attempts))
    if failed >= 0:
        raise PlacementError(
            f"disk {int(order[failed])} (r = {radius[order[failed]]:.4g} m) found no free "
            f"spot after {max_attempts} attempts in a box of {side:.4g} m × {height:.4g} m: "
            "lower the initial packing fraction")
    position = np.empty_like(placed)
    position[order] = placed
    return position


@njit(cache=True)
def _place(radius, width, height, seed, max_attempts):
    np.random.seed(seed)
    n = radius.shape[0]
    position = np.zeros((n, 2))
    reach_max = 2.0 * radius.max()
    ncx = max(int(width / reach_max), 1)
    ncy = max(int(height / reach_max), 1)
    cell_x = width / ncx
    cell_y = height / ncy
    head = np.full(ncx * ncy, -1, np.int64)
    following = np.full(n, -1, np.int64)
    half_x = 0.5 * width
    half_y = 0.5 * height
    for i in range(n):
        r = radius[i]
        ok = False
        for _ in range(max_attempts):
            px = -half_x + r + (width - 2.0 * r) * np.random.random()
            py = -half_y + r + (height - 2.0 * r) * np.random.random()
            cx = min(int((px + half_x) / cell_x), ncx - 1)
            cy = min(int((py + half_y) / cell_y), ncy - 1)
            ok = True
            for gy in range(max(cy - 1, 0), min(cy + 2, ncy)):
                for gx in range(max(cx - 1, 0), min(cx + 2, ncx)):
                    j = head[gy * ncx + gx]
                    while j >= 0 and ok:
                        dx = position[j, 0] - px
                        dy = position[j, 1] - py
                        reach = r + radius[j]
                        if dx * dx + dy * dy < reach * reach:
                            ok = False
                        j = following[j]
            if ok:
                position[i, 0] = px
                position[i, 1] = py
                c = cy * ncx + cx
                following[i] = head[c]
                head[c] = i
                break
        if not ok:
            return position, i
    return position, -1
