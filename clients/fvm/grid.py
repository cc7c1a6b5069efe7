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
