"""The stress state of a packing from its contact forces (Love–Weber), the descriptor that
(η, f) cannot see: at equal contact fabric, a packing held in a vertical stress anisotropy
loads its vertical contacts harder, so they overlap more and conduct more (docs/method.md).

For a contact c between disks i and j, with unit normal n from i to j, tangent
t = (−n_y, n_x), branch vector l = x_j − x_i and the force on j from i
``F = f_n n − f_t t`` (the DEM's sign convention, :mod:`grainheat.services.dem.forces`), the
Love–Weber average stress over a region of area V (× 1 m of rod) is

    σ = (1/V) Σ_c sym(F ⊗ l),   Pa,

positive in compression (the soil-mechanics sign). The normal force is the elastic one of
Eq. 5, f_n = s_n δ with s_n of Eq. 7; f_t is the stored tangential spring (Eq. 6). Damping
forces vanish at rest and are left out. The scalar descriptor, in the manner of
f = Fxx − Fyy, is the stress anisotropy ``s = (σxx − σyy) / (σxx + σyy)``.
"""
from __future__ import annotations

import numpy as np

from ..dem.contact_laws import pair_stiffness


def contact_forces(x: np.ndarray, radius: np.ndarray, pairs: np.ndarray,
                   young_modulus: float) -> np.ndarray:
    """Elastic normal force of each disk–disk contact, f_n = s_n δ (Eq. 5, 7), N (per metre
    of rod), [m]; zero for a pair that does not overlap. x: m, [n, 2]; radius: m, [n];
    pairs: [m, 2]; young_modulus: E, Pa."""
    i, j = pairs[:, 0], pairs[:, 1]
    d = np.hypot(*(x[j] - x[i]).T)
    overlap = np.maximum(radius[i] + radius[j] - d, 0.0)
    return pair_stiffness(young_modulus, radius[i], radius[j]) * overlap


def love_weber_stress(x: np.ndarray, pairs: np.ndarray, normal_force: np.ndarray,
                      tangential_force: np.ndarray | None, volume: float) -> np.ndarray:
    """σ = (1/V) Σ sym(F ⊗ l) over ``pairs`` (module docstring), Pa, [2, 2] symmetric.

    x: centres, m, [n, 2]; pairs: [m, 2]; normal_force, tangential_force: N per metre of rod,
    [m] (None: no tangential springs); volume: V, m² (per metre of rod)."""
    if volume <= 0:
        raise ValueError(f"the region's area must be > 0 m², got {volume}")
    i, j = pairs[:, 0], pairs[:, 1]
    branch = x[j] - x[i]
    length = np.hypot(branch[:, 0], branch[:, 1])
    n = branch / length[:, None]
    t = np.column_stack([-n[:, 1], n[:, 0]])
    force = normal_force[:, None] * n
    if tangential_force is not None:
        force = force - tangential_force[:, None] * t
    sigma = np.einsum("ca,cb->ab", force, branch) / volume
    return 0.5 * (sigma + sigma.T)


def stress_anisotropy(sigma: np.ndarray) -> float:
    """s = (σxx − σyy) / (σxx + σyy), dimensionless (module docstring); NaN without load."""
    mean = float(sigma[0, 0] + sigma[1, 1])
    return float(sigma[0, 0] - sigma[1, 1]) / mean if mean > 0 else float("nan")


def stress_descriptors(x: np.ndarray, radius: np.ndarray, pairs: np.ndarray, volume: float,
                       young_modulus: float) -> dict:
    """The surrogate's stress inputs of a region from its contacts' elastic normal forces
    alone (the tangential springs are not kept for every RVE, and at rest they carry a small
    share of the symmetric stress): ``stress_anisotropy`` s (dimensionless) and
    ``log_mean_stress`` ln(p / 1 Pa) of the mean stress p = (σxx + σyy)/2."""
    sigma = love_weber_stress(x, pairs, contact_forces(x, radius, pairs, young_modulus),
                              None, volume)
    mean = 0.5 * float(sigma[0, 0] + sigma[1, 1])
    return {"stress_anisotropy": stress_anisotropy(sigma),
            "log_mean_stress": float(np.log(mean)) if mean > 0 else float("nan")}
