"""Files of an FVM run: series (CSV), profiles (JSON), temperature maps (PNG), VTK (meshio):
one ``.vtu`` per output time and the ``.pvd`` collection that ParaView opens as one
time-dependent dataset."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

from .grid import Grid


def write_outputs(out: Path, grid: Grid, solver, times, mean_series, probe_series: dict,
                  snapshots: dict, profiles: dict, micro) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, Any] = {}
    header = ["time_s", "mean_temperature_k", *[f"{name}_k" for name in probe_series]]
    table = np.column_stack([times, mean_series, *probe_series.values()])
    np.savetxt(out / "series.csv", table, delimiter=",", header=",".join(header), comments="")
    files["series"] = str(out / "series.csv")
    (out / "profiles.json").write_text(json.dumps(profiles))
    files["profiles"] = str(out / "profiles.json")
    files["maps"] = [str(_map(out / f"temperature_{t:g}s.png", grid, snap, t))
                     for t, snap in sorted(snapshots.items())]
    vtk = {t: _vtk(out / f"temperature_{t:g}s.vtu", grid, snap, solver, micro)
           for t, snap in sorted(snapshots.items())}
    files["vtk"] = [str(path) for path in vtk.values()]
    files["pvd"] = str(write_pvd(out / "temperature.pvd", vtk))
    return files


def write_pvd(path: Path, datasets: dict[float, Path]) -> Path:
    """A ParaView collection (``.pvd``) of ``datasets`` ({time in s: .vtu file}), each named
    relative to ``path``'s folder, so the folder can be moved as a whole."""
    entries = "".join(
        f'    <DataSet timestep="{float(t)!r}" group="" part="0" '
        f'file={quoteattr(Path(f).relative_to(path.parent).as_posix())}/>\n'
        for t, f in sorted(datasets.items()))
    path.write_text('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1" '
                    'byte_order="LittleEndian">\n  <Collection>\n' + entries
                    + "  </Collection>\n</VTKFile>\n")
    return path


def _map(path: Path, grid: Grid, temperature: np.ndarray, t: float) -> Path:
    import matplotlib  # noqa: PLC0415 (the plots extra)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415 (the plots extra)

    lx = grid.x_faces[-1] - grid.x_faces[0]
    ly = grid.y_faces[-1] - grid.y_faces[0]
    fig, ax = plt.subplots(figsize=(10, max(2.0, 10 * ly / lx + 1.0)))
    mesh = ax.pcolormesh(grid.x_faces, grid.y_faces, temperature.reshape(grid.ny, grid.nx),
                         cmap="inferno", shading="flat")
    fig.colorbar(mesh, ax=ax, label="T (K)")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"temperature at t = {t:g} s")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _vtk(path: Path, grid: Grid, temperature: np.ndarray, solver, micro) -> Path:
    """An unstructured quad mesh with cell data (ParaView opens .vtu)."""
    import meshio  # noqa: PLC0415 (the plots extra)

    xs, ys = np.meshgrid(grid.x_faces, grid.y_faces)
    points = np.column_stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)])
    nxp = grid.nx + 1
    j, i = np.divmod(np.arange(grid.n), grid.nx)
    p0 = j * nxp + i
    quads = np.column_stack([p0, p0 + 1, p0 + 1 + nxp, p0 + nxp])
    k = solver.conductivity
    data = {"temperature_K": temperature, "Kxx": k[:, 0], "Kyy": k[:, 1], "Kxy": k[:, 2],
            "porosity": micro.porosity}
    meshio.Mesh(points, [("quad", quads)],
                cell_data={name: [np.asarray(v, float)] for name, v in data.items()}).write(path)
    return path
