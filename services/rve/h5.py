"""HDF5 layout of the bulky arrays (DESIGN.md: SQLite keeps the rows, HDF5 the arrays).

One RVE is one group::

    /                      attrs: key, spec (JSON), summary (JSON)
    position   [n, 2] m    radius [n] m    walls [4] m (x_lo, x_hi, y_lo, y_hi)
    internal   [n] bool    hull [k, 2] m
    contacts/  pairs [m, 2], considered [m] bool, widths [m] m (a_p / 1 m),
               lengths [m] m (l_p), normals [m, 2]

Every dataset has a ``units`` attribute (:data:`UNITS`; ``"1"`` for a count, an index, a flag
or a ratio). Datasets are gzip-compressed. A group is written under a temporary name and
renamed at the end, so a crash never leaves a half-written group under the real name.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import h5py
import numpy as np

COMPRESSION = {"compression": "gzip", "compression_opts": 4, "shuffle": True}
# the ``units`` attribute of each dataset (SI; "1": dimensionless, an index or a flag)
UNITS = {"position": "m", "radius": "m", "walls": "m", "internal": "1", "hull": "m",
         "contacts/pairs": "1", "contacts/considered": "1", "contacts/widths": "m",
         "contacts/lengths": "m", "contacts/normals": "1"}


def write_rve(parent: h5py.Group, name: str, result) -> h5py.Group:
    """Write ``result`` (a :class:`services.rve.protocol.RveResult`) as ``parent[name]``."""
    tmp = f".{name}.partial"
    if tmp in parent:
        del parent[tmp]
    g = parent.create_group(tmp)
    g.attrs["key"] = result.spec.key()
    g.attrs["spec"] = result.spec.model_dump_json()
    g.attrs["summary"] = json.dumps(result.summary(), default=float)
    h = result.homogenized
    for field, data in (("position", result.position), ("radius", result.radius),
                        ("walls", result.walls), ("internal", h.internal), ("hull", h.hull)):
        g.create_dataset(field, data=np.asarray(data), **_opts(data)).attrs["units"] = \
            UNITS[field]
    contacts = g.create_group("contacts")
    for field, data in result.contact_geometry().items():
        contacts.create_dataset(field, data=np.asarray(data), **_opts(data)).attrs["units"] = \
            UNITS[f"contacts/{field}"]
    if name in parent:
        del parent[name]
    parent.move(tmp, name)
    return parent[name]


def _opts(data) -> dict:
    return COMPRESSION if np.asarray(data).size > 16 else {}


def save_rve(path: Path, result, name: str = "rve") -> Path:
    """Write one RVE into the HDF5 file ``path`` (created or appended)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(path, "a") as f:
        write_rve(f, name, result)
    return path


def write_rve_file(path: Path, result, name: str = "rve") -> Path:
    """Write one RVE as a whole file, atomically (temporary name, then rename)."""
    path = Path(path)
    partial = path.with_name(path.name + ".partial")
    with h5py.File(partial, "w") as f:
        write_rve(f, name, result)
    os.replace(partial, path)
    return path


def read_rve_arrays(path: Path, name: str = "rve") -> dict:
    """The arrays and attributes of one stored RVE, as plain numpy/dicts."""
    with h5py.File(path, "r") as f:
        g = f[name]
        out = {k: g[k][()] for k in ("position", "radius", "walls", "internal", "hull")}
        out["contacts"] = {k: v[()] for k, v in g["contacts"].items()}
        out["spec"] = json.loads(g.attrs["spec"])
        out["summary"] = json.loads(g.attrs["summary"])
        out["key"] = str(g.attrs["key"])
    return out
