"""A packing as VTK particles for ParaView: one ``.vtu`` of points (disk centres, z = 0), one
vertex cell each, with the radius and any other per-disk array as point data.

In ParaView: open the file, choose the *Point Gaussian* representation, tick *Scale by array*
with ``radius_m`` and a scale factor of 1 (and *Use Scale Function* off) to see the disks at
their size; colour by ``temperature_K`` where the file has it. This is what a LIGGGHTS user's
``dump custom/vtk`` gives.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np


def write_particles(path: Path, position: np.ndarray, radius: np.ndarray,
                    **point_data: np.ndarray) -> Path:
    """Write disks as VTK particles.

    Args:
        path: the ``.vtu`` file to write (its folder is made).
        position: disk centres [n, 2], m.
        radius: radii [n], m (written as ``radius_m``).
        point_data: more arrays, each [n] or [n, k], by name; name them with their unit
            (``temperature_K``, ``velocity_m_per_s``); booleans are written as 0/1.

    Returns:
        ``path``.
    """
    import meshio  # noqa: PLC0415 (the plots extra; the DEM side runs without it)

    position = np.asarray(position, dtype=float)
    n = len(position)
    if position.shape != (n, 2) or np.shape(radius) != (n,):
        raise ValueError(f"particles: position must be [n, 2] and radius [n], got "
                         f"{position.shape} and {np.shape(radius)}")
    data = {"radius_m": np.asarray(radius, dtype=float)}
    for name, values in point_data.items():
        values = np.asarray(values)
        if values.shape[:1] != (n,):
            raise ValueError(f"particles: {name} must have {n} rows, got {values.shape}")
        data[name] = values.astype(float)
    points = np.column_stack([position, np.zeros(n)])
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    meshio.Mesh(points, [("vertex", np.arange(n).reshape(-1, 1))], point_data=data).write(path)
    return path
