"""Pair-force kernel: Eq. 5–8 over the Verlet half list, equal and opposite (docs/method.md §2).

Arrays in, arrays out: the kernel adds each listed pair's contact force and torque to
``force`` and ``torque`` and updates the pair's tangential history ``ft`` in place.
"""
from __future__ import annotations

import math

from numba import njit

from .contact_laws import normal_force, pair_stiffness, tangential_force

STATUS_OK = 0
STATUS_LIST_OVERFLOW = 1
STATUS_NOT_FINITE = 2
STATUS_OVERLAP = 3
STATUS_NAMES = {STATUS_OK: "ok", STATUS_LIST_OVERFLOW: "contact list overflow",
                STATUS_NOT_FINITE: "non-finite state", STATUS_OVERLAP: "overlap above the guard"}


@njit(cache=True)
def accumulate_pair_forces(x, v, omega, radius, start, nbr, ft, young_modulus, stiffness_ratio,
                           friction_coefficient, dt, max_overlap_fraction, force, torque, info):
    """Add the contact forces of all listed pairs (Eq. 5–8).

    For a pair (i, j) with unit normal n from i to j and tangent t = (−n_y, n_x), the force
    on i is ``−s_n δ n + f_t t`` and j gets the opposite; the torques are
    ``M_i = a_i f_t`` and ``M_j = a_j f_t`` with lever arms ``a = r − δ/2`` (the distance of
    the contact point from each centre). The tangential spring f_t is incremented by the
    relative tangential slip of the contact point over the step, ``v_t dt`` (Eq. 6), and is
    dropped when the pair separates.

    Args:
        x: positions, m, [n, 2]; v: velocities, m/s, [n, 2]; omega: spins, rad/s, [n].
        radius: m, [n]. start, nbr: the half list (see :mod:`.neighbors`).
        ft: tangential force per list entry, N, [capacity], updated in place.
        young_modulus: E, Pa. stiffness_ratio: ν. friction_coefficient: tan φ. dt: s.
        max_overlap_fraction: blow-up guard on δ / min(r_i, r_j).
        force: N, [n, 2], accumulated. torque: N·m, [n], accumulated.
        info: int64 [4], set to (status, -, i, j) when the guard trips.

    Returns:
        STATUS_OK, or STATUS_OVERLAP when an overlap exceeds the guard.
    """
    n = x.shape[0]
    for i in range(n):
        xi = x[i, 0]
        yi = x[i, 1]
        ri = radius[i]
        fxi = 0.0
        fyi = 0.0
        ti = 0.0
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            dx = x[j, 0] - xi
            dy = x[j, 1] - yi
            rj = radius[j]
            reach = ri + rj
            d2 = dx * dx + dy * dy
            if d2 >= reach * reach:
                ft[k] = 0.0
                continue
            d = math.sqrt(d2)
            overlap = reach - d
            if overlap > max_overlap_fraction * min(ri, rj):
                info[0] = STATUS_OVERLAP
                info[2] = i
                info[3] = j
                return STATUS_OVERLAP
            nx = dx / d
            ny = dy / d
            sn = pair_stiffness(young_modulus, ri, rj)
            fn = normal_force(sn, overlap)
            ai = ri - 0.5 * overlap
            aj = rj - 0.5 * overlap
            vt = ((v[i, 1] - v[j, 1]) * nx - (v[i, 0] - v[j, 0]) * ny
                  + omega[i] * ai + omega[j] * aj)
            f_t = tangential_force(ft[k], stiffness_ratio * sn, vt * dt, fn, friction_coefficient)
            ft[k] = f_t
            fx = -fn * nx - f_t * ny
            fy = -fn * ny + f_t * nx
            fxi += fx
            fyi += fy
            ti += ai * f_t
            force[j, 0] -= fx
            force[j, 1] -= fy
            torque[j] += aj * f_t
        force[i, 0] += fxi
        force[i, 1] += fyi
        torque[i] += ti
    return STATUS_OK
