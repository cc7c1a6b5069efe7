"""DEM disks onto the FVM grid: the rule that makes a disk field comparable to a cell field.

**Point-to-disk rule.** The temperature of the DEM over a set of cells is the volume-weighted
mean (weights: disk areas, i.e. heat capacities) of the disks whose *centres* lie in those
cells. A probe at a point (x, y) reads the window of 3 × 3 cells centred on the cell that
holds the point (the nearest cell centre, ties to the lower index; :meth:`.Grid.nearest_cell`)
in both models: the DEM's disks in the window (~90 disks on the paper's grid, against ~10 in
one cell) and the FVM's mean of the same nine cells, so the two values stand for the same
95 mm square. Profiles are the rows or columns of the
same cell field; the mean temperature is over all disks with at least one contact (disk or
heated wall): a disk with none never exchanges heat and is left out (docs/method.md §6).
"""
from __future__ import annotations

import numpy as np


def cell_of_disks(x: np.ndarray, x_faces: np.ndarray, y_faces: np.ndarray) -> np.ndarray:
    """Row-major cell index (j · nx + i) of each disk centre (m, [n, 2]), [n]; centres on or
    beyond the outer faces go to the edge cells."""
    nx, ny = x_faces.size - 1, y_faces.size - 1
    i = np.clip(np.searchsorted(x_faces, x[:, 0], side="right") - 1, 0, nx - 1)
    j = np.clip(np.searchsorted(y_faces, x[:, 1], side="right") - 1, 0, ny - 1)
    return j * nx + i


class CellSampler:
    """Volume-weighted cell means of disk values on a rectilinear grid.

    Args:
        x: disk centres, m, [n, 2]. weight: disk weights (areas, m²), [n].
        x_faces, y_faces: the grid's faces, m. active: bool [n], disks that take part
            (default all).
    """

    def __init__(self, x: np.ndarray, weight: np.ndarray, x_faces: np.ndarray,
                 y_faces: np.ndarray, active: np.ndarray | None = None):
        self.nx, self.ny = x_faces.size - 1, y_faces.size - 1
        self.x_faces, self.y_faces = np.asarray(x_faces, float), np.asarray(y_faces, float)
        active = np.ones(len(weight), bool) if active is None else np.asarray(active, bool)
        self.cell = cell_of_disks(np.asarray(x, float), self.x_faces, self.y_faces)
        self.weight = np.where(active, np.asarray(weight, float), 0.0)
        self.cell_weight = np.bincount(self.cell, self.weight, self.nx * self.ny)
        self.total_weight = float(self.weight.sum())

    def field(self, values: np.ndarray) -> np.ndarray:
        """Cell means [ny, nx] of disk values [n] (NaN where no active disk has its centre)."""
        sums = np.bincount(self.cell, self.weight * values, self.nx * self.ny)
        with np.errstate(invalid="ignore", divide="ignore"):
            return (sums / self.cell_weight).reshape(self.ny, self.nx)

    def mean(self, values: np.ndarray) -> np.ndarray:
        """Volume-weighted mean over the active disks: values [n] or [m, n] → scalar or [m]."""
        return values @ self.weight / self.total_weight


def nearest_index(centres: np.ndarray, value: float) -> int:
    """Index of the nearest centre; ties go to the lower index (as :meth:`.Grid.nearest_cell`)."""
    return int(np.argmin(np.abs(np.asarray(centres) - value) + 1e-12 * np.arange(len(centres))))
