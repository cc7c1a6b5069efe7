"""Homogenization in the squares of a grid over a box (docs/method.md §6, "local microstructure").

The box [x0, x1] × [y0, y1] is split into ``rows × columns`` rectangles (square for the
validation box). In each rectangle S, with the same Eq. 12 and Eq. 17 as an RVE
(:mod:`.homogenize`) but S in place of the hull:

- **porosity** η = 1 − Σ_i |disk_i ∩ S| / |S|: every disk's area clipped to S, overlaps not
  subtracted (the *nominal* porosity of docs/method.md §3; ``overlap_corrected`` subtracts each
  contact's lens, counted in the rectangle of its contact point);
- **contacts**: every disk–disk contact belongs to the one rectangle that holds its contact
  point (the centre of its chord, on the line of centres), so each contact counts once and the
  rectangles' sums add up to the whole box's; rectangles are half-open, [x_lo, x_hi) ×
  [y_lo, y_hi), and contacts whose point lies outside the box are not counted; disk–wall
  contacts are left out (a wall is not
  a particle: its resistance is a boundary condition of the continuum problem, not part of
  the material's conductivity); unlike an RVE there is no internal/peripheral rule, since
  the rectangles' edges are not walls;
- **fabric** F = (1/n_c) Σ n⊗n over the rectangle's contacts (Eq. 12), f = Fxx − Fyy;
- **conductivity** K̃ = (1/|S|) Σ a_p l_p n⊗n over the rectangle's contacts (Eq. 17 over k);
- **stress** (given the material's E, and the tangential springs where the packing kept
  them): the Love–Weber σ = (1/|S|) Σ sym(F ⊗ l) over the rectangle's contacts
  (:mod:`.stress`), the state that (η, f) cannot see.

Row 0 is the bottom row, column 0 the left column.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..dem.thermal import overlap_chords
from .hull import clipped_disk_areas, lens_area
from .stress import contact_forces, love_weber_stress


@dataclass(frozen=True)
class SubregionMaps:
    """Per-rectangle measures, arrays [rows, columns] (row 0 at the bottom).

    Attributes:
        porosity: η, dimensionless. fabric: F as (Fxx, Fyy, Fxy), [rows, columns, 3].
        conductivity: K̃ = K/k as (K̃xx, K̃yy, K̃xy), [rows, columns, 3], dimensionless.
        contacts: contacts counted in each rectangle, int. x_edges, y_edges: m.
        stress: Love–Weber σ as (σxx, σyy, σxy), Pa, [rows, columns, 3], compression
        positive; None unless asked for.
    """

    porosity: np.ndarray
    fabric: np.ndarray
    conductivity: np.ndarray
    contacts: np.ndarray
    x_edges: np.ndarray
    y_edges: np.ndarray
    stress: np.ndarray | None = None
    disks: np.ndarray | None = None  # disks whose centre lies in each rectangle, int

    @property
    def coordination(self) -> np.ndarray:
        """z = 2 n_c / n_d, [rows, columns]: the contacts counted in a rectangle (by contact
        point) per disk whose centre lies in it (rattlers count); NaN without a disk."""
        assert self.disks is not None
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.disks > 0, 2.0 * self.contacts / self.disks, np.nan)

    @property
    def scalar_fabric(self) -> np.ndarray:
        """f = Fxx − Fyy, [rows, columns]."""
        return self.fabric[..., 0] - self.fabric[..., 1]

    @property
    def stress_anisotropy(self) -> np.ndarray | None:
        """s = (σxx − σyy) / (σxx + σyy), [rows, columns] (None without the stress)."""
        if self.stress is None:
            return None
        with np.errstate(invalid="ignore", divide="ignore"):
            return (self.stress[..., 0] - self.stress[..., 1]) / (self.stress[..., 0]
                                                                 + self.stress[..., 1])


def contact_points(x: np.ndarray, radius: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """Centre of each contact's chord, m, [m, 2]: on the line of centres at distance
    (d² + r_i² − r_j²)/(2d) from disk i."""
    i, j = pairs[:, 0], pairs[:, 1]
    delta = x[j] - x[i]
    d = np.hypot(delta[:, 0], delta[:, 1])
    a = (d * d + radius[i] ** 2 - radius[j] ** 2) / (2.0 * d)
    return x[i] + (a / d)[:, None] * delta


def homogenize_subregions(x: np.ndarray, radius: np.ndarray, pairs: np.ndarray,
                          box: tuple[float, float, float, float], rows: int, columns: int,
                          overlap_corrected: bool = False, young_modulus: float | None = None,
                          tangential: np.ndarray | None = None) -> SubregionMaps:
    """η, F and K̃ in each of ``rows × columns`` equal rectangles of ``box`` = (x0, x1, y0, y1).

    x: centres, m, [n, 2]; radius: m, [n]; pairs: disk–disk contacts (overlapping), [m, 2].
    A rectangle with no contact gets NaN fabric and zero conductivity; its η is still defined.
    With ``young_modulus`` (E, Pa) also the Love–Weber stress, with the tangential springs of
    ``pairs`` (N per metre of rod, [m]) where given.
    """
    if rows < 1 or columns < 1:
        raise ValueError(f"rows and columns must be >= 1, got {rows} × {columns}")
    x0, x1, y0, y1 = map(float, box)
    if not (x1 > x0 and y1 > y0):
        raise ValueError(f"box must have x0 < x1 and y0 < y1, got {box}")
    x = np.ascontiguousarray(x, dtype=float)
    radius = np.ascontiguousarray(radius, dtype=float)
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    x_edges = np.linspace(x0, x1, columns + 1)
    y_edges = np.linspace(y0, y1, rows + 1)
    area = (x_edges[1] - x_edges[0]) * (y_edges[1] - y_edges[0])

    # contacts: geometry, and the rectangle of each contact point
    i, j = pairs[:, 0], pairs[:, 1]
    delta = x[j] - x[i]
    lengths = np.hypot(delta[:, 0], delta[:, 1])
    normals = delta / lengths[:, None]
    widths = overlap_chords(radius[i], radius[j], lengths)
    point = contact_points(x, radius, pairs)
    inside = ((point[:, 0] >= x0) & (point[:, 0] < x1) & (point[:, 1] >= y0)
              & (point[:, 1] < y1))
    tangential_in = None if tangential is None else np.asarray(tangential, float)[inside]
    pairs, lengths, normals, widths, point = (a[inside] for a in
                                              (pairs, lengths, normals, widths, point))
    i, j = pairs[:, 0], pairs[:, 1]
    col = np.clip(np.searchsorted(x_edges, point[:, 0], side="right") - 1, 0, columns - 1)
    row = np.clip(np.searchsorted(y_edges, point[:, 1], side="right") - 1, 0, rows - 1)
    cell = row * columns + col
    n_cells = rows * columns
    count = np.bincount(cell, minlength=n_cells)
    nx, ny = normals[:, 0], normals[:, 1]
    outer = np.column_stack([nx * nx, ny * ny, nx * ny])
    fabric_sum = np.column_stack([np.bincount(cell, outer[:, c], n_cells) for c in range(3)])
    weight = widths * lengths
    k_sum = np.column_stack([np.bincount(cell, weight * outer[:, c], n_cells)
                             for c in range(3)])
    with np.errstate(invalid="ignore", divide="ignore"):
        fabric = fabric_sum / count[:, None]

    # porosity: disk areas clipped to each rectangle (only disks that reach it)
    solid = np.zeros(n_cells)
    for r in range(rows):
        for c in range(columns):
            lo_x, hi_x, lo_y, hi_y = x_edges[c], x_edges[c + 1], y_edges[r], y_edges[r + 1]
            near = ((x[:, 0] + radius > lo_x) & (x[:, 0] - radius < hi_x)
                    & (x[:, 1] + radius > lo_y) & (x[:, 1] - radius < hi_y))
            square = np.array([[lo_x, lo_y], [hi_x, lo_y], [hi_x, hi_y], [lo_x, hi_y]])
            solid[r * columns + c] = float(np.sum(clipped_disk_areas(
                np.ascontiguousarray(x[near]), np.ascontiguousarray(radius[near]), square)))
    if overlap_corrected and len(pairs):
        solid -= np.bincount(cell, lens_area(radius[i], radius[j], lengths), n_cells)
    shape = (rows, columns)
    stress: np.ndarray | None = None
    if young_modulus is not None:
        per_cell = np.zeros((n_cells, 3))
        fn = contact_forces(x, radius, pairs, young_modulus)
        for c in np.unique(cell):
            here = cell == c
            sigma = love_weber_stress(x, pairs[here], fn[here], None if tangential_in is None
                                      else tangential_in[here], area)
            per_cell[c] = sigma[0, 0], sigma[1, 1], sigma[0, 1]
        stress = per_cell.reshape(*shape, 3)
    # disks by centre, half-open like the contacts' points
    centred = (x[:, 0] >= x0) & (x[:, 0] < x1) & (x[:, 1] >= y0) & (x[:, 1] < y1)
    d_col = np.clip(np.searchsorted(x_edges, x[centred, 0], side="right") - 1, 0, columns - 1)
    d_row = np.clip(np.searchsorted(y_edges, x[centred, 1], side="right") - 1, 0, rows - 1)
    disks = np.bincount(d_row * columns + d_col, minlength=n_cells)
    return SubregionMaps(porosity=(1.0 - solid / area).reshape(shape),
                         fabric=fabric.reshape(*shape, 3),
                         conductivity=(k_sum / area).reshape(*shape, 3),
                         contacts=count.reshape(shape), x_edges=x_edges, y_edges=y_edges,
                         stress=stress, disks=disks.reshape(shape))
