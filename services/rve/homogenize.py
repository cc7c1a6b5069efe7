"""Homogenized porosity, fabric (Eq. 12) and conductivity (Eq. 17) of a packing's final state.

Eq. 17 is purely geometric: ``K = (1/V) Σ_c k a_p l_p n⊗n`` over the considered contacts,
with a_p = chord × 1 m, l_p the centre distance, V = hull area × 1 m, so K̃ = K/k needs no
heat solve. The fabric is Oda's ``F = (1/n_c) Σ_c n⊗n`` (trace 1), and f = F_xx − F_yy.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..dem.thermal import overlap_chords
from .classify import considered, touches_wall
from .hull import convex_hull, polygon_area, porosity_in_hull


@dataclass(frozen=True)
class Homogenized:
    """What docs/method.md §3 step 5 measures on one packing.

    Attributes:
        porosity: η within the hull, dimensionless. fabric: F, [2, 2]. conductivity: K̃ = K/k,
        [2, 2], dimensionless. hull: vertices, m, [k, 2]. hull_area: m². internal: bool [n].
        contacts: all disk–disk contacts, [m, 2]; considered: bool [m].
    """

    porosity: float
    fabric: np.ndarray
    conductivity: np.ndarray
    hull: np.ndarray
    hull_area: float
    internal: np.ndarray
    contacts: np.ndarray
    considered: np.ndarray

    @property
    def scalar_fabric(self) -> float:
        """f = F_xx − F_yy (docs/method.md §3)."""
        return float(self.fabric[0, 0] - self.fabric[1, 1])

    @property
    def counts(self) -> dict:
        return {"particles": int(self.internal.size), "internal": int(self.internal.sum()),
                "contacts": int(len(self.contacts)), "considered": int(self.considered.sum())}


def fabric_tensor(normals: np.ndarray) -> np.ndarray:
    """Oda's fabric F = (1/n_c) Σ n⊗n of unit normals [n_c, 2] (Eq. 12), [2, 2]."""
    if len(normals) == 0:
        raise ValueError("the fabric needs at least one contact")
    return _symmetric_sum(np.full(len(normals), 1.0 / len(normals)), normals)


def conductivity_tensor(normals: np.ndarray, widths: np.ndarray, lengths: np.ndarray,
                        volume: float) -> np.ndarray:
    """K̃ = (1/V) Σ a_p l_p n⊗n (Eq. 17 over k), dimensionless, [2, 2].

    widths: contact chords, m (× 1 m = a_p); lengths: centre distances l_p, m;
    volume: V, m² (per metre of rod).
    """
    return _symmetric_sum(widths * lengths / volume, normals)


def _symmetric_sum(weights: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Σ w n⊗n, [2, 2], with the off-diagonal computed once (exactly symmetric)."""
    nx, ny = normals[:, 0], normals[:, 1]
    xy = float(np.sum(weights * nx * ny))
    return np.array([[np.sum(weights * nx * nx), xy], [xy, np.sum(weights * ny * ny)]])


def contact_pairs(x: np.ndarray, radius: np.ndarray, candidates: np.ndarray) -> np.ndarray:
    """The candidate pairs ([m, 2]) whose disks overlap."""
    candidates = np.asarray(candidates, dtype=np.int64).reshape(-1, 2)
    d = np.hypot(*(x[candidates[:, 1]] - x[candidates[:, 0]]).T)
    return candidates[d < radius[candidates[:, 0]] + radius[candidates[:, 1]]]


def overlap_pairs(x: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Every disk–disk pair that overlaps (centre distance d < r_i + r_j), int64 [m, 2] with
    i < j, sorted: the contacts of a packing whose file stores none. A k-d tree over the
    centres finds the candidates within the largest possible reach 2 max r, O(n log n).

    x: centres, m, [n, 2]; radius: m, [n].
    """
    from scipy.spatial import cKDTree  # noqa: PLC0415 (scipy.spatial: only for imports)

    x = np.asarray(x, dtype=float).reshape(-1, 2)
    if len(x) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    candidates = cKDTree(x).query_pairs(2.0 * float(np.max(radius)), output_type="ndarray")
    pairs = contact_pairs(x, np.asarray(radius, dtype=float), np.sort(candidates, axis=1))
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


def homogenize(x: np.ndarray, radius: np.ndarray, wall_pos: np.ndarray, pairs: np.ndarray,
               overlap_corrected: bool = False) -> Homogenized:
    """Homogenize a final state: x (m, [n, 2]), radius (m, [n]), walls (m, [4]) and the
    overlapping disk pairs ([m, 2], e.g. ``DemSimulation.contacts()[0]``)."""
    internal = ~touches_wall(x, radius, wall_pos)
    keep = considered(pairs, internal)
    chosen = pairs[keep]
    if len(chosen) == 0:
        raise ValueError("no considered contacts: the packing is not jammed")
    members = np.unique(chosen)
    hull = convex_hull(x[members])
    area = polygon_area(hull)
    eta = porosity_in_hull(x, radius, hull, pairs, overlap_corrected)
    i, j = chosen[:, 0], chosen[:, 1]
    delta = x[j] - x[i]
    lengths = np.hypot(delta[:, 0], delta[:, 1])
    normals = delta / lengths[:, None]
    widths = overlap_chords(radius[i], radius[j], lengths)
    return Homogenized(porosity=eta, fabric=fabric_tensor(normals),
                       conductivity=conductivity_tensor(normals, widths, lengths, area),
                       hull=hull, hull_area=area, internal=internal, contacts=pairs,
                       considered=keep)
