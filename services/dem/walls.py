"""Four axis-aligned flat walls: four comparisons per disk, no geometry search (docs/method.md §2).

Wall w has a coordinate ``wall_pos[w]`` and an inward unit normal ``e_w``::

    w = 0  x_lo  e = (+1, 0)        w = 2  y_lo  e = (0, +1)
    w = 1  x_hi  e = (−1, 0)        w = 3  y_hi  e = (0, −1)

A disk at centre-to-wall distance h overlaps the wall by δ = r − h. The normal force is
``s_n δ e`` with s_n = factor·E·r (Eq. 7). Walls are frictionless by default; with a wall
friction coefficient > 0 the same incremental Coulomb spring as between disks acts along
``t_w = (−e_y, e_x)``, with its history per disk and wall.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .contact_laws import normal_force, tangential_force, wall_stiffness

X_LO, X_HI, Y_LO, Y_HI = 0, 1, 2, 3
WALL_NAMES = ("x_lo", "x_hi", "y_lo", "y_hi")
INWARD_NORMALS = ((1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0))


@njit(cache=True, inline="always")
def centre_to_wall(w, px, py, wall_pos):
    """Signed distance h from a centre to wall ``w``, m (positive inside the box)."""
    if w == X_LO:
        return px - wall_pos[X_LO]
    if w == X_HI:
        return wall_pos[X_HI] - px
    if w == Y_LO:
        return py - wall_pos[Y_LO]
    return wall_pos[Y_HI] - py


@njit(cache=True, inline="always")
def inward_normal(w):
    """Inward unit normal (e_x, e_y) of wall ``w``."""
    if w == X_LO:
        return 1.0, 0.0
    if w == X_HI:
        return -1.0, 0.0
    if w == Y_LO:
        return 0.0, 1.0
    return 0.0, -1.0


@njit(cache=True, inline="always")
def wall_forces_on(i, x, v, omega, radius, wall_pos, wall_ft, young_modulus, stiffness_factor,
                   stiffness_ratio, wall_friction, dt, wall_load):
    """Force (N, N), torque (N·m) and largest overlap (m) of the walls on disk ``i``.

    Adds the normal force of each wall to ``wall_load[w]`` (N per metre of rod) and updates
    the wall tangential history ``wall_ft[i, w]`` when the walls have friction.
    """
    px = x[i, 0]
    py = x[i, 1]
    r = radius[i]
    fx = 0.0
    fy = 0.0
    tq = 0.0
    worst = 0.0
    for w in range(4):
        h = centre_to_wall(w, px, py, wall_pos)
        overlap = r - h
        if overlap <= 0.0:
            if wall_friction > 0.0:
                wall_ft[i, w] = 0.0
            continue
        if overlap > worst:
            worst = overlap
        ex, ey = inward_normal(w)
        sn = wall_stiffness(young_modulus, r, stiffness_factor)
        fn = normal_force(sn, overlap)
        fx += fn * ex
        fy += fn * ey
        wall_load[w] += fn
        if wall_friction > 0.0:
            lever = r - overlap
            slip = (v[i, 1] * ex - v[i, 0] * ey - omega[i] * lever) * dt
            f_t = tangential_force(wall_ft[i, w], stiffness_ratio * sn, slip, fn, wall_friction)
            wall_ft[i, w] = f_t
            fx -= f_t * ey
            fy += f_t * ex
            tq -= lever * f_t
    return fx, fy, tq, worst


def wall_distances(x, wall_pos):
    """Signed centre-to-wall distances h (m, [n, 4]) of every disk to every wall (NumPy)."""
    return np.stack([x[:, 0] - wall_pos[X_LO], wall_pos[X_HI] - x[:, 0],
                     x[:, 1] - wall_pos[Y_LO], wall_pos[Y_HI] - x[:, 1]], axis=1)
