"""Verlet neighbour list with a skin, built on a cell grid in O(N) (docs/method.md §2; DESIGN.md).

The list is a half list in CSR form: the neighbours j > i of disk i are
``nbr[start[i]:start[i+1]]``, sorted, each pair once. A pair is listed when its gap is below
the skin, ``|x_i − x_j| < r_i + r_j + skin``; the list stays valid while no disk has moved
more than half the skin since the build. Each entry carries the pair's tangential-spring
history ``ft`` (N), moved to the new list by pair key at every rebuild.

Capacity is fixed by the caller: a build that needs more entries than ``nbr`` holds writes
none past the end and returns the count it needed, so the driver can regrow and build again
(never a silent truncation).
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def build_verlet_list(x, radius, skin, start, nbr):
    """Build the half list of pairs closer than ``r_i + r_j + skin``.

    Args:
        x: positions, m, shape [n, 2].
        radius: radii, m, shape [n].
        skin: Verlet skin, m.
        start: output, int64 [n + 1]; CSR offsets.
        nbr: output, int64 [capacity]; neighbour indices.

    Returns:
        The number of entries the list needs. If it exceeds ``len(nbr)`` the list is
        incomplete and must be rebuilt with a larger ``nbr``.
    """
    n = x.shape[0]
    if n == 0:
        start[0] = 0
        return 0
    r_max = radius.max()
    cell = 2.0 * r_max + skin
    x_min = x[:, 0].min()
    y_min = x[:, 1].min()
    nx = int((x[:, 0].max() - x_min) / cell) + 1
    ny = int((x[:, 1].max() - y_min) / cell) + 1
    head = np.full(nx * ny, -1, np.int64)
    following = np.empty(n, np.int64)
    cell_x = np.empty(n, np.int64)
    cell_y = np.empty(n, np.int64)
    for i in range(n - 1, -1, -1):
        cx = min(int((x[i, 0] - x_min) / cell), nx - 1)
        cy = min(int((x[i, 1] - y_min) / cell), ny - 1)
        cell_x[i] = cx
        cell_y[i] = cy
        c = cy * nx + cx
        following[i] = head[c]
        head[c] = i
    capacity = nbr.shape[0]
    count = 0
    for i in range(n):
        start[i] = count
        first = count
        xi = x[i, 0]
        yi = x[i, 1]
        ri = radius[i]
        for cy in range(max(cell_y[i] - 1, 0), min(cell_y[i] + 2, ny)):
            for cx in range(max(cell_x[i] - 1, 0), min(cell_x[i] + 2, nx)):
                j = head[cy * nx + cx]
                while j >= 0:
                    if j > i:
                        dx = x[j, 0] - xi
                        dy = x[j, 1] - yi
                        reach = ri + radius[j] + skin
                        if dx * dx + dy * dy < reach * reach:
                            if count < capacity:
                                nbr[count] = j
                            count += 1
                    j = following[j]
        if count <= capacity:
            _insertion_sort(nbr, first, count)
    start[n] = count
    return count


@njit(cache=True, inline="always")
def _insertion_sort(a, lo, hi):
    """Sort ``a[lo:hi]`` in place (segments hold a handful of entries)."""
    for k in range(lo + 1, hi):
        v = a[k]
        m = k - 1
        while m >= lo and a[m] > v:
            a[m + 1] = a[m]
            m -= 1
        a[m + 1] = v


@njit(cache=True)
def transfer_history(old_start, old_nbr, old_ft, new_start, new_nbr, new_ft):
    """Carry each pair's tangential history from the old list to the new one by pair key.

    Both lists are sorted per row, so a two-pointer merge per disk costs O(entries). Pairs
    absent from the old list start with zero history.
    """
    n = new_start.shape[0] - 1
    for i in range(n):
        a = old_start[i]
        a_end = old_start[i + 1]
        for k in range(new_start[i], new_start[i + 1]):
            j = new_nbr[k]
            while a < a_end and old_nbr[a] < j:
                a += 1
            if a < a_end and old_nbr[a] == j:
                new_ft[k] = old_ft[a]
            else:
                new_ft[k] = 0.0


@njit(cache=True)
def max_displacement_sq(x, x_at_build):
    """Largest squared displacement since the last build, m²."""
    worst = 0.0
    for i in range(x.shape[0]):
        dx = x[i, 0] - x_at_build[i, 0]
        dy = x[i, 1] - x_at_build[i, 1]
        d2 = dx * dx + dy * dy
        if d2 > worst:
            worst = d2
    return worst
