"""Any packing's sub-region maps (``grainheat homogenize``): η, F, f, K per rectangle of an
nx × ny grid over its box, by the validation scene's rules (:mod:`.subregions`), as a JSON-able
summary and as files an FVM scene reads (docs/formats.md).

Files of :func:`write_maps` (arrays [ny, nx], row 0 at the bottom, SI units)::

    subregions.npz   porosity, fabric [ny, nx, 3] (Fxx, Fyy, Fxy), f, k_tilde [ny, nx, 3],
                     kxx, kyy, kxy (W/(m·K)), contacts, x_edges, y_edges (m), box (m)
                     [, stress [ny, nx, 3], Pa]: an FVM ``kind = "file"`` microstructure and a
                     ``provider = "field"`` conductivity on an nx × ny grid
    subregions.csv   one row per rectangle: row, column, its edges (m), the same values
    scene.toml       an FVM scene over the box (its sides, from 0) on that grid with those two
                     files, heated from below as the validation scene
"""
from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from ..dem.params import Material
from .packing import DescribedSpec, Packing
from .subregions import SubregionMaps, homogenize_subregions


def packing_maps(packing: Packing, columns: int, rows: int,
                 stress: bool = False) -> SubregionMaps:
    """η, F and K̃ in ``rows × columns`` rectangles of the packing's box (its walls, any
    origin); with ``stress`` also the Love–Weber stress from the material's E (and the
    tangential springs where the packing kept them)."""
    tangential = packing.state.tangential if packing.state is not None else None
    return homogenize_subregions(packing.position, packing.radius, packing.pairs,
                                 tuple(packing.walls), rows, columns,
                                 young_modulus=packing.spec.material.young_modulus if stress
                                 else None, tangential=tangential if stress else None)


def material_source(packing: Packing, stated: bool) -> str:
    """Where the packing's material comes from: the command line, the file's own spec or (a
    packing made elsewhere, nothing stated) the reference material."""
    if stated:
        return "given (--material and the material flags)"
    if isinstance(packing.spec, DescribedSpec):
        return "the reference material (docs/method.md §1): the file states none"
    return "the packing file's spec"


def maps_summary(packing: Packing, maps: SubregionMaps, material_from: str) -> dict:
    """Everything the maps hold, JSON-able, with the units in the keys; NaN (a rectangle
    without contacts: no fabric) as None. ``material_from``: :func:`material_source`."""
    k = packing.spec.material.conductivity
    w = packing.walls
    empty = [[int(r), int(c)] for r, c in np.argwhere(maps.contacts == 0)]
    warnings = []
    if empty:
        warnings.append(f"{len(empty)} rectangle(s) hold no contact: no fabric (null) and K = "
                        "0; an FVM scene refuses them, use a coarser grid")
    source = packing.provenance.get("source", {})
    out = {
        "packing": {"particles": packing.n, "format": source.get("format", "h5"),
                    "file": source.get("file"), "units": source.get("units", "si"),
                    "box_m": [float(v) for v in w], "origin_m": list(packing.origin),
                    "width_m": float(w[1] - w[0]), "height_m": float(w[3] - w[2]),
                    "box_from": source.get("box_from", "file"),
                    "contacts": int(len(packing.pairs)),
                    "contacts_from": source.get("contacts",
                                                packing.provenance.get("contacts", "stored")),
                    "box_porosity": packing.box_porosity(), "key": packing.spec.key()},
        "material": {**packing.spec.material.model_dump(), "source": material_from},
        "grid": {"nx": int(maps.porosity.shape[1]), "ny": int(maps.porosity.shape[0]),
                 "rectangle_m": [float(maps.x_edges[1] - maps.x_edges[0]),
                                 float(maps.y_edges[1] - maps.y_edges[0])],
                 "rows": "row 0 at the bottom, column 0 at the left"},
        "x_edges_m": maps.x_edges.tolist(), "y_edges_m": maps.y_edges.tolist(),
        "porosity": _list(maps.porosity), "f": _list(maps.scalar_fabric),
        "fabric": _list(maps.fabric), "k_tilde": _list(maps.conductivity),
        "k_w_per_m_k": {name: _list(k * maps.conductivity[..., c])
                        for c, name in enumerate(("kxx", "kyy", "kxy"))},
        "contacts": maps.contacts.tolist(),
        "stress_pa": None if maps.stress is None else
        {name: _list(maps.stress[..., c]) for c, name in enumerate(("sxx", "syy", "sxy"))},
        "means": {"porosity": float(np.mean(maps.porosity)),
                  "f": _float(np.nanmean(maps.scalar_fabric)) if not np.all(
                      np.isnan(maps.scalar_fabric)) else None,
                  "kxx_w_per_m_k": float(k * np.mean(maps.conductivity[..., 0])),
                  "kyy_w_per_m_k": float(k * np.mean(maps.conductivity[..., 1]))},
        "rules": "validate's: disk areas clipped to each rectangle (nominal porosity, overlaps "
                 "not subtracted); each contact in the rectangle of its contact point; "
                 "disk-wall contacts left out (docs/method.md §6)",
        "warnings": warnings,
    }
    if maps.stress is None:
        out["stress_note"] = ("not computed: the material's Young's modulus is not known "
                              "(give --young-modulus or --material)")
    return out


def _float(v) -> float | None:
    v = float(v)
    return v if np.isfinite(v) else None


def _list(a: np.ndarray):
    """A nested list with NaN as None (JSON has no NaN)."""
    return _nan_to_none(np.asarray(a, dtype=float).tolist())


def _nan_to_none(x):
    if isinstance(x, list):
        return [_nan_to_none(v) for v in x]
    return None if x != x else x


def write_maps(out: Path, packing: Packing, maps: SubregionMaps) -> dict:
    """``subregions.npz``, ``subregions.csv`` and ``scene.toml`` in ``out`` (module
    docstring), each written under a temporary name and renamed; their paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    material = packing.spec.material
    k = material.conductivity
    arrays = {"porosity": maps.porosity, "fabric": maps.fabric, "f": maps.scalar_fabric,
              "k_tilde": maps.conductivity, "kxx": k * maps.conductivity[..., 0],
              "kyy": k * maps.conductivity[..., 1], "kxy": k * maps.conductivity[..., 2],
              "contacts": maps.contacts, "x_edges": maps.x_edges, "y_edges": maps.y_edges,
              "box": np.asarray(packing.walls, float)}
    if maps.stress is not None:
        arrays["stress"] = maps.stress
    npz = out / "subregions.npz"
    partial = out / f".subregions.{os.getpid()}.partial.npz"
    np.savez(partial, **arrays)  # type: ignore[arg-type]  # (numpy's stub: allow_pickle)
    os.replace(partial, npz)

    table = out / "subregions.csv"
    partial = out / f".subregions.{os.getpid()}.partial.csv"
    names = ["row", "column", "x0_m", "x1_m", "y0_m", "y1_m", "porosity", "f", "fxx", "fyy",
             "fxy", "k_tilde_xx", "k_tilde_yy", "k_tilde_xy", "kxx_w_per_m_k",
             "kyy_w_per_m_k", "kxy_w_per_m_k", "contacts"]
    if maps.stress is not None:
        names += ["sxx_pa", "syy_pa", "sxy_pa"]
    with open(partial, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(names)
        rows, columns = maps.porosity.shape
        for r in range(rows):
            for c in range(columns):
                values = [r, c, maps.x_edges[c], maps.x_edges[c + 1], maps.y_edges[r],
                          maps.y_edges[r + 1], maps.porosity[r, c], maps.scalar_fabric[r, c],
                          *maps.fabric[r, c], *maps.conductivity[r, c],
                          *(k * maps.conductivity[r, c]), maps.contacts[r, c]]
                if maps.stress is not None:
                    values += list(maps.stress[r, c])
                writer.writerow([v if isinstance(v, (int, np.integer)) else f"{v:.10g}"
                                 for v in values])
    os.replace(partial, table)

    scene = out / "scene.toml"
    partial = out / f".scene.{os.getpid()}.partial.toml"
    partial.write_text(_scene_toml(packing, maps, material), encoding="utf-8")
    os.replace(partial, scene)
    return {"npz": str(npz), "csv": str(table), "scene": str(scene)}


def _scene_toml(packing: Packing, maps: SubregionMaps, material: Material) -> str:
    w = packing.walls
    rows, columns = maps.porosity.shape
    return f"""# The FVM scene of this packing's box: one cell per rectangle of
# `grainheat homogenize` (domain from 0: x − {w[0]:.10g} m, y − {w[2]:.10g} m of the
# packing's frame), its η and fabric (subregions.npz) and its Eq. 17 K as the field
# provider; heated from below as the validation scene. A finer grid: homogenize --grid.
[domain]
lx = {w[1] - w[0]:.17g}
ly = {w[3] - w[2]:.17g}

[grid]
nx = {columns}
ny = {rows}

[material]
density = {material.density:.17g}
heat_capacity = {material.heat_capacity:.17g}
conductivity = {material.conductivity:.17g}

[microstructure]
kind = "file"
path = "subregions.npz"

[conductivity]
provider = "field"
path = "subregions.npz"

[boundary.bottom]
kind = "temperature"
value = 100.0

[initial]
temperature = 0.0

[time]
dt = 1.0
end = 5000.0
scheme = "euler"

[output]
times = [500.0, 1000.0, 2000.0, 5000.0]
"""
