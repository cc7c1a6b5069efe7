"""Pure-NumPy O(N²) twins of the numba kernels (STYLE.md practice 13).

Written from docs/method.md Eq. 5–9 directly, vectorized over all pairs, without the Verlet list.
"""
from __future__ import annotations

import numpy as np


def pair_forces_reference(x, v, omega, radius, ft_by_pair, young, nu, mu_f, dt):
    """Forces (N, [n, 2]), torques (N·m, [n]) and new tangential forces {(i, j): N}."""
    n = len(radius)
    i, j = np.triu_indices(n, k=1)
    dx = x[j] - x[i]
    d = np.linalg.norm(dx, axis=1)
    overlap = radius[i] + radius[j] - d
    touch = overlap > 0
    i, j, dx, d, overlap = i[touch], j[touch], dx[touch], d[touch], overlap[touch]
    normal = dx / d[:, None]
    tangent = np.column_stack([-normal[:, 1], normal[:, 0]])
    sn = 2 * young * radius[i] * radius[j] / (radius[i] + radius[j])
    fn = sn * overlap
    ai, aj = radius[i] - overlap / 2, radius[j] - overlap / 2
    vt = np.sum((v[i] - v[j]) * tangent, axis=1) + omega[i] * ai + omega[j] * aj
    previous = np.array([ft_by_pair.get((a, b), 0.0) for a, b in zip(i, j)])
    cap = mu_f * fn
    f_t = np.clip(previous - nu * sn * vt * dt, -cap, cap)
    f_on_i = -fn[:, None] * normal + f_t[:, None] * tangent
    force = np.zeros((n, 2))
    torque = np.zeros(n)
    np.add.at(force, i, f_on_i)
    np.add.at(force, j, -f_on_i)
    np.add.at(torque, i, ai * f_t)
    np.add.at(torque, j, aj * f_t)
    return force, torque, {(a, b): f for a, b, f in zip(i, j, f_t)}


def brute_force_pairs(x, radius, gap):
    """All pairs i < j with |x_i − x_j| < r_i + r_j + gap, as a set of tuples."""
    n = len(radius)
    i, j = np.triu_indices(n, k=1)
    d = np.linalg.norm(x[j] - x[i], axis=1)
    keep = d < radius[i] + radius[j] + gap
    return set(zip(i[keep].tolist(), j[keep].tolist()))
