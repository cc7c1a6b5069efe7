"""Scalar contact laws, one function per equation of docs/method.md §2 (Eq. 5–11).

All functions are ``numba.njit(inline="always")`` scalars so that the pair-loop kernels in
:mod:`.forces`, :mod:`.walls` and :mod:`.thermal` compile them into one loop; they are plain
Python callables too, which the NumPy references in the tests use. Disks are rods of unit
length (1 m): stiffnesses are in N/m per metre of rod, forces in N, conductances in W/K.

Sign convention: for a pair (i, j) the unit normal ``n`` points from i to j, the tangent is
``t = (−n_y, n_x)``. In 2D the tangential spring is a scalar along ``t``, so it turns with the
contact frame by construction (docs/method.md §2, "rotate the stored tangential force").
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

Real = float | np.ndarray  # the Eq. 7 stiffnesses also take radius arrays (Python side)


@njit(cache=True, inline="always")
def pair_stiffness(young_modulus: float, r1: Real, r2: Real) -> Real:
    """Normal stiffness of a disk pair, s_n = 2E r1 r2/(r1 + r2), N/m (Eq. 7); radii m,
    scalars in the kernels or arrays on the Python side."""
    return 2.0 * young_modulus * r1 * r2 / (r1 + r2)


@njit(cache=True, inline="always")
def wall_stiffness(young_modulus: float, radius: Real, factor: float) -> Real:
    """Normal stiffness of a disk against a flat wall, s_n = factor·E·r, N/m (Eq. 7; the
    method: factor 2)."""
    return factor * young_modulus * radius


@njit(cache=True, inline="always")
def normal_force(stiffness: float, overlap: float) -> float:
    """Magnitude of the repulsive normal force |f_cn| = s_n δ_n, N, zero unless δ_n > 0 (Eq. 5)."""
    return stiffness * overlap if overlap > 0.0 else 0.0


@njit(cache=True, inline="always")
def tangential_force(previous: float, stiffness_t: float, slip_increment: float,
                     normal: float, friction_coefficient: float) -> float:
    """Incremental tangential spring with a Coulomb cap, N (Eq. 6).

    f_t ← f_t − s_t Δu_t, then |f_t| ≤ tan φ · |f_cn|. ``slip_increment`` Δu_t (m) is the
    relative tangential displacement of the contact point of the first body over one step.
    """
    trial = previous - stiffness_t * slip_increment
    cap = friction_coefficient * normal
    if trial > cap:
        return cap
    if trial < -cap:
        return -cap
    return trial


@njit(cache=True, inline="always")
def damping_factor(damping: float, contact_force: float, speed: float) -> float:
    """Non-viscous damping, Eq. 9: f_d = −μ |f_c| v/|v|; returns the factor μ|f_c|/|v| (N·s/m).

    The damping force is ``−factor · v``; zero for a disk at rest.
    """
    if speed > 0.0:
        return damping * contact_force / speed
    return 0.0


@njit(cache=True, inline="always")
def overlap_chord(r1: float, r2: float, distance: float) -> float:
    """In-plane width of the contact a_p: the common chord of two overlapping circles, m.

    Zero when the circles do not overlap; the smaller diameter when one contains the other's
    centre region entirely (docs/method.md §2, Eq. 11 in 2D; multiply by 1 m for the area).
    """
    if distance >= r1 + r2:
        return 0.0
    if distance <= abs(r1 - r2):
        return 2.0 * min(r1, r2)
    s = ((-distance + r1 - r2) * (-distance - r1 + r2)
         * (-distance + r1 + r2) * (distance + r1 + r2))
    return math.sqrt(max(s, 0.0)) / distance


@njit(cache=True, inline="always")
def wall_chord(radius: float, centre_to_wall: float) -> float:
    """Width of the chord of a circle cut by a line at ``centre_to_wall`` from its centre, m."""
    if centre_to_wall >= radius:
        return 0.0
    h = max(centre_to_wall, 0.0)
    return 2.0 * math.sqrt(radius * radius - h * h)


@njit(cache=True, inline="always")
def pipe_conductance(conductivity: float, width: float, length: float) -> float:
    """Thermal pipe conductance G = k a_p / l_p with a_p = width × 1 m, W/K (Eq. 11).

    The heat flow into the first body is q_c = G (T_other − T_self).
    """
    return conductivity * width / length
