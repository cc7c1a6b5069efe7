"""2D rectilinear cell-centred grids (docs/method.md §5).

Cells are indexed ``c = j·nx + i`` (x fastest, as OpenFOAM's blockMesh). Lengths in m; the
out-of-plane depth is 1 m, so a cell's volume is dx·dy·1 m and a face's area its length × 1 m.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Grid:
    """A rectilinear grid from its face coordinates (m, strictly increasing)."""

    x_faces: np.ndarray
    y_faces: np.ndarray

    def __post_init__(self):
        for name in ("x_faces", "y_faces"):
            f = np.asarray(getattr(self, name), dtype=float)
            if f.ndim != 1 or f.size < 2 or not np.all(np.isfinite(f)) or np.any(np.diff(f) <= 0):
                raise ValueError(f"{name} must be >= 2 finite, strictly increasing coordinates")
            object.__setattr__(self, name, f)

    @classmethod
    def uniform(cls, lx: float, ly: float, nx: int, ny: int, x0: float = 0.0,
                y0: float = 0.0) -> Grid:
        """nx × ny equal cells on [x0, x0 + lx] × [y0, y0 + ly]."""
        if nx < 1 or ny < 1 or not (lx > 0 and ly > 0):
            raise ValueError(f"need nx, ny >= 1 and lx, ly > 0 (got {nx}, {ny}, {lx}, {ly})")
        return cls(x0 + np.linspace(0, lx, nx + 1), y0 + np.linspace(0, ly, ny + 1))

    @classmethod
    def graded(cls, lx: float, ly: float, nx: int, ny: int, ratio_x: float = 1.0,
               ratio_y: float = 1.0) -> Grid:
        """Geometric grading: each cell is ``ratio`` times the previous one along the axis."""
        return cls(_graded(lx, nx, ratio_x), _graded(ly, ny, ratio_y))

    @classmethod
    def from_widths(cls, dx, dy, x0: float = 0.0, y0: float = 0.0) -> Grid:
        """The grid of these cell widths (m, > 0) along x and y from (x0, y0)."""
        return cls(x0 + np.concatenate([[0.0], np.cumsum(dx)]),
                   y0 + np.concatenate([[0.0], np.cumsum(dy)]))

    @property
    def nx(self) -> int:
        return self.x_faces.size - 1

    @property
    def ny(self) -> int:
        return self.y_faces.size - 1

    @property
    def n(self) -> int:
        return self.nx * self.ny

    @property
    def dx(self) -> np.ndarray:
        return np.diff(self.x_faces)

    @property
    def dy(self) -> np.ndarray:
        return np.diff(self.y_faces)

    @property
    def xc(self) -> np.ndarray:
        return 0.5 * (self.x_faces[1:] + self.x_faces[:-1])

    @property
    def yc(self) -> np.ndarray:
        return 0.5 * (self.y_faces[1:] + self.y_faces[:-1])

    @property
    def volumes(self) -> np.ndarray:
        """Cell volumes dx·dy·1 m, m³, [n]."""
        return np.outer(self.dy, self.dx).ravel()

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell-centre coordinates (X, Y), each [n]."""
        x, y = np.meshgrid(self.xc, self.yc)
        return x.ravel(), y.ravel()

    def nearest_cell(self, x: float, y: float) -> int:
        """Index of the cell whose centre is nearest to (x, y); ties go to the lower index."""
        i = int(np.argmin(np.abs(self.xc - x) + 1e-12 * np.arange(self.nx)))
        j = int(np.argmin(np.abs(self.yc - y) + 1e-12 * np.arange(self.ny)))
        return j * self.nx + i


def _graded(length: float, n: int, ratio: float) -> np.ndarray:
    if n < 1 or not length > 0 or not ratio > 0:
        raise ValueError(f"need n >= 1, length > 0 and ratio > 0 (got {n}, {length}, {ratio})")
    widths = ratio ** np.arange(n)
    return np.concatenate([[0.0], np.cumsum(widths / widths.sum() * length)])


def wall_layer(length: float, n: int, first: float, ratio: float) -> np.ndarray:
    """n cell widths (m) filling ``length`` from a wall at the low end: the first ``first``,
    each next one ``ratio`` (> 1) times the last, until the cells left fill the rest evenly
    with cells no larger than the next graded one would be. The widths never shrink and no
    two neighbours differ by more than ``ratio``; the uniform rest is the coarsest part.
    Refused (ValueError) where ``first`` is not below length/n (no refinement) or where n
    graded cells fall short of ``length`` (a larger ratio or first)."""
    if n < 1 or not length > 0 or not first > 0 or not ratio > 1:
        raise ValueError(f"need n >= 1, length > 0, first > 0 and ratio > 1 (got {n}, "
                         f"{length}, {first}, {ratio})")
    if not first < length / n:
        raise ValueError(f"the first cell ({first:g} m) must be smaller than the uniform one "
                         f"({length / n:g} m = {length:g} m / {n})")
    graded = first * ratio ** np.arange(n)
    filled = np.concatenate([[0.0], np.cumsum(graded)])
    for k in range(1, n):  # k graded cells, n − k even ones of width (length − S_k)/(n − k)
        rest = (length - filled[k]) / (n - k)
        if rest <= graded[k]:
            widths = np.concatenate([graded[:k], np.full(n - k, rest)])
            break
    else:  # even k = n − 1 leaves a last cell wider than the next graded one: they fall short
        raise ValueError(f"{n} cells from {first:g} m growing by {ratio:g} reach only "
                         f"{filled[n]:.4g} m of {length:g} m: a larger ratio or first")
    return widths * (length / widths.sum())  # the round-off of the sum, not a rescaling


def aligned_wall_layer(cell: float, first: float, ratio: float,
                       limit: int = 4096) -> tuple[int, int]:
    """A wall layer that replaces whole uniform cells: (k, m), the fewest uniform cells of
    width ``cell`` (m) whose span k·cell holds a :func:`wall_layer` of m cells from ``first``
    (m) growing by ``ratio`` with no cell wider than ``cell`` and the last within ``ratio``
    of it (so the step into the uniform cells is no larger than the layer's own), and for that
    k the fewest m. Beyond the layer the faces are the uniform grid's. ValueError where
    ``first`` ≥ ``cell``."""
    if not 0 < first < cell or not ratio > 1:
        raise ValueError(f"need 0 < first < cell and ratio > 1 (got first {first:g} m, cell "
                         f"{cell:g} m, ratio {ratio:g})")
    graded = first * ratio ** np.arange(int(np.log(cell / first) / np.log(ratio)) + 1)
    reach = float(np.sum(graded[graded < cell]))  # the cells below the uniform width
    for k in range(max(1, int(np.ceil(reach / cell - 1e-9))), limit):
        for m in range(k + 1, limit):
            try:
                widths = wall_layer(k * cell, m, first, ratio)
            except ValueError:
                continue
            if widths.max() > cell * (1 + 1e-12):
                continue
            if widths[-1] * ratio >= cell * (1 - 1e-12):
                return k, m
            break  # more cells only shrink the last one: a wider span
        if k * cell > 2 * reach + 2 * cell:  # past any layer the ratio asks for
            break
    raise ValueError(f"no wall layer from {first:g} m by {ratio:g} fits in {limit} cells")
