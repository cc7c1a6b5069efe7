"""Homogenization volume: the convex hull of the considered contacts, and porosity in it
(docs/method.md §3 step 5).

Solid area within the hull counts each disk's area clipped to the hull polygon. By default
overlaps are not subtracted (the *nominal* porosity of the source's RVE code); with
``overlap_corrected=True`` the lens areas of the given overlapping pairs are subtracted (the
lens is counted whole, an approximation for pairs cut by the hull edge). One function,
:func:`porosity_in_hull`, is used everywhere.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy.spatial import ConvexHull, QhullError


class HullError(ValueError):
    """Too few or collinear points to span a homogenization area."""


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Vertices of the convex hull (m, [k, 2]) in counter-clockwise order."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(points) < 3:
        raise HullError(f"a hull needs at least 3 points, got {len(points)}")
    try:
        hull = ConvexHull(points)
    except QhullError as err:
        raise HullError(f"the points span no area (collinear or coincident): {err}") from None
    return points[hull.vertices]


def polygon_area(vertices: np.ndarray) -> float:
    """Area (m²) of a simple polygon, counter-clockwise positive (shoelace)."""
    x, y = vertices[:, 0], vertices[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


@njit(cache=True, inline="always")
def _circle_triangle_area(ax, ay, bx, by, r):
    """Signed area of the disk of radius r at the origin ∩ the triangle (0, a, b)."""
    dx = bx - ax
    dy = by - ay
    qa = dx * dx + dy * dy
    if qa == 0.0:
        return 0.0
    qb = ax * dx + ay * dy
    qc = ax * ax + ay * ay - r * r
    disc = qb * qb - qa * qc
    ts = np.empty(4)
    ts[0] = 0.0
    m = 1
    if disc > 0.0:
        s = math.sqrt(disc)
        for t in ((-qb - s) / qa, (-qb + s) / qa):
            if 0.0 < t < 1.0:
                ts[m] = t
                m += 1
    ts[m] = 1.0
    m += 1
    area = 0.0
    for k in range(m - 1):
        px = ax + ts[k] * dx
        py = ay + ts[k] * dy
        qx = ax + ts[k + 1] * dx
        qy = ay + ts[k + 1] * dy
        tm = 0.5 * (ts[k] + ts[k + 1])
        mx = ax + tm * dx
        my = ay + tm * dy
        cross = px * qy - py * qx
        if mx * mx + my * my <= r * r:
            area += 0.5 * cross
        else:
            area += 0.5 * r * r * math.atan2(cross, px * qx + py * qy)
    return area


@njit(cache=True)
def clipped_disk_areas(x, radius, vertices):
    """Area (m²) of each disk ∩ the convex polygon ``vertices`` (CCW), [n]."""
    n = x.shape[0]
    k = vertices.shape[0]
    out = np.zeros(n)
    for i in range(n):
        total = 0.0
        for e in range(k):
            a = vertices[e]
            b = vertices[(e + 1) % k]
            total += _circle_triangle_area(a[0] - x[i, 0], a[1] - x[i, 1],
                                           b[0] - x[i, 0], b[1] - x[i, 1], radius[i])
        out[i] = total
    return out


def lens_area(r1: np.ndarray, r2: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Area (m²) of the overlap of two circles at centre distance d (vectorized)."""
    r1, r2, d = np.broadcast_arrays(np.asarray(r1, float), np.asarray(r2, float),
                                    np.asarray(d, float))
    out = np.zeros(r1.shape)
    contained = d <= np.abs(r1 - r2)
    out[contained] = np.pi * np.minimum(r1, r2)[contained] ** 2
    part = (d < r1 + r2) & ~contained
    a, b, c = r1[part], r2[part], d[part]
    alpha = np.arccos(np.clip((c * c + a * a - b * b) / (2 * c * a), -1, 1))
    beta = np.arccos(np.clip((c * c + b * b - a * a) / (2 * c * b), -1, 1))
    out[part] = (a * a * (alpha - np.sin(2 * alpha) / 2) + b * b * (beta - np.sin(2 * beta) / 2))
    return out


def porosity_in_hull(x: np.ndarray, radius: np.ndarray, vertices: np.ndarray,
                     overlapping_pairs: np.ndarray | None = None,
                     overlap_corrected: bool = False) -> float:
    """Porosity η = void area / hull area within the hull (dimensionless, docs/method.md §3)."""
    area = polygon_area(vertices)
    if area <= 0:
        raise HullError("the hull has no area")
    solid = float(np.sum(clipped_disk_areas(np.ascontiguousarray(x, dtype=float),
                                            np.ascontiguousarray(radius, dtype=float),
                                            np.ascontiguousarray(vertices, dtype=float))))
    if overlap_corrected and overlapping_pairs is not None and len(overlapping_pairs):
        i, j = overlapping_pairs[:, 0], overlapping_pairs[:, 1]
        solid -= float(np.sum(lens_area(radius[i], radius[j],
                                        np.hypot(*(x[j] - x[i]).T))))
    return 1.0 - solid / area
