"""The training dataset from the database, with docs/method.md §4's frame-invariance augmentation.

Rotating an RVE by 90° swaps K̃xx ↔ K̃yy and Fxx ↔ Fyy, flips the signs of K̃xy, Fxy and f,
and leaves η unchanged: each RVE gives itself (rotation 0) and its twin (rotation 90).
Rows keep the RVE key, so a train/validation split can keep a twin with its RVE.
"""
from __future__ import annotations

import csv
import hashlib
import json
from pathlib import Path

import h5py
import numpy as np

from grainheat.services.rve.hull import polygon_area
from grainheat.services.rve.stress import stress_descriptors
from grainheat.services.rve.subregions import homogenize_subregions

from .store import Store

COLUMNS = ("porosity", "f", "fxx", "fyy", "fxy", "kxx", "kyy", "kxy")
# the stress state of each RVE (services.rve.stress), from its arrays file, when asked for;
# under the 90° rotation s changes sign and the mean stress stays
DESCRIPTORS = ("stress_anisotropy", "log_mean_stress")
WINDOW_ONLY = ("coordination",)  # measured by the window rule only (z = 2 n_c / n_d)
# how an RVE's η, F, K̃ (and stress) are measured: "hull", the method's rule as the RVE job
# stored it (docs/method.md §3: considered contacts over the hull of their centres); "window",
# the sub-regions' rule (services.rve.subregions) on the RVE's interior window, its walls' box
# less one largest diameter on every side, recomputed from the arrays file (docs/method.md §4:
# the same estimator for the database and for the squares of a packing)
HOMOGENIZATIONS = ("hull", "window")


class CorruptData(RuntimeError):
    """Result rows whose arrays file is missing or does not match the row (exit code 1)."""


def verified_rows(store: Store, on_corrupt: str = "fail",
                  skipped: list | None = None) -> list[dict]:
    """The result rows whose arrays file passes :meth:`Store.verify_row`. ``on_corrupt``:
    "fail" raises :class:`CorruptData` naming every bad row; "skip" leaves them out and
    appends ``{"key", "problem"}`` to ``skipped``."""
    if on_corrupt not in ("fail", "skip"):
        raise ValueError(f"on_corrupt must be 'fail' or 'skip', got {on_corrupt!r}")
    rows, bad = [], []
    for row in store.results():
        problem = store.verify_row(row)
        if problem is None:
            rows.append(row)
        else:
            bad.append({"key": row["key"], "problem": problem})
    if bad and on_corrupt == "fail":
        raise CorruptData(f"{store.path}: {len(bad)} of {len(rows) + len(bad)} result rows "
                          "cannot be trusted: " + "; ".join(b["problem"] for b in bad[:5])
                          + ("; …" if len(bad) > 5 else "") + " (`grainheat db check` lists "
                          "them all; --on-corrupt skip leaves them out)")
    if skipped is not None:
        skipped.extend(bad)
    return rows


def dataset(store: Store, augment: str | None = "rot90", on_corrupt: str = "fail",
            skipped: list | None = None, descriptors: bool = False,
            homogenization: str = "hull") -> dict:
    """Columns as arrays plus ``key`` (RVE key) and ``rotation`` (0 or 90), one row each,
    from the rows whose arrays file is intact (:func:`verified_rows`); with ``descriptors``
    also the :data:`DESCRIPTORS` columns, computed from each RVE's arrays; ``homogenization``
    one of :data:`HOMOGENIZATIONS` (``window`` implies the descriptors)."""
    if augment not in (None, "none", "rot90"):
        raise ValueError(f"augment must be 'rot90' or 'none', got {augment!r}")
    if homogenization not in HOMOGENIZATIONS:
        raise ValueError(f"homogenization must be one of {HOMOGENIZATIONS}, got "
                         f"{homogenization!r}")
    rows = verified_rows(store, on_corrupt, skipped)
    columns: tuple[str, ...] = COLUMNS
    if homogenization == "window":
        young = store.material_young_modulus()
        measured = [window_measures(store.arrays_path(r), young) for r in rows]
        base = {c: np.array([m[c] for m in measured], dtype=float)
                for c in COLUMNS + DESCRIPTORS + WINDOW_ONLY}
        descriptors = True
    else:
        base = {c: np.array([r[c] for r in rows], dtype=float) for c in COLUMNS}
        if descriptors:
            young = store.material_young_modulus()
            measured = [_stress_of(store.arrays_path(r), young) for r in rows]
            base.update({c: np.array([m[c] for m in measured], dtype=float)
                         for c in DESCRIPTORS})
    if descriptors:
        columns = COLUMNS + DESCRIPTORS + (WINDOW_ONLY if homogenization == "window" else ())
    keys = np.array([r["key"] for r in rows])
    out = {c: base[c] for c in columns}
    out["key"], out["rotation"] = keys, np.zeros(len(rows), dtype=np.int64)
    if augment == "rot90":
        twin = {"porosity": base["porosity"], "f": -base["f"], "fxx": base["fyy"],
                "fyy": base["fxx"], "fxy": -base["fxy"], "kxx": base["kyy"], "kyy": base["kxx"],
                "kxy": -base["kxy"]}
        if descriptors:
            twin.update(stress_anisotropy=-base["stress_anisotropy"],
                        log_mean_stress=base["log_mean_stress"])
            if "coordination" in base:  # a count: the rotation leaves it
                twin["coordination"] = base["coordination"]
        out = {c: np.concatenate([out[c], twin[c]]) for c in columns}
        out["key"] = np.concatenate([keys, keys])
        out["rotation"] = np.concatenate([np.zeros(len(rows), np.int64),
                                          np.full(len(rows), 90, np.int64)])
    return out


def _stress_of(path: Path, young_modulus: float) -> dict:
    """The stress descriptors of one RVE from its arrays file (its considered contacts over
    its hull, as Eq. 17 counts them)."""
    with h5py.File(path, "r") as f:
        g = f["rve"]
        x, radius, hull = g["position"][()], g["radius"][()], g["hull"][()]
        pairs = g["contacts/pairs"][()][g["contacts/considered"][()]]
    return stress_descriptors(x, radius, pairs, polygon_area(hull), young_modulus)


def window_measures(path: Path, young_modulus: float) -> dict:
    """η, F, f, K̃ and the stress descriptors of one RVE by the sub-regions' rule on its
    interior window (:data:`HOMOGENIZATIONS`): every disk–disk contact whose contact point
    lies in the window, disk areas clipped to it, over the window's area. The margin, one
    largest diameter (2 r_max of the RVE's size distribution), leaves out the layer that the
    walls order; η, F and K̃ of that layer are not the bulk's."""
    with h5py.File(path, "r") as f:
        g = f["rve"]
        x, radius, walls = g["position"][()], g["radius"][()], g["walls"][()]
        pairs = g["contacts/pairs"][()]
        spec = json.loads(g.attrs["spec"])
    margin = 2.0 * float(spec["sizes"]["r_max"])
    x0, x1, y0, y1 = (float(w) for w in walls)
    maps = homogenize_subregions(x, radius, pairs, (x0 + margin, x1 - margin, y0 + margin,
                                                    y1 - margin), 1, 1,
                                 young_modulus=young_modulus)
    assert maps.stress is not None and maps.stress_anisotropy is not None  # E was given
    fabric, k, sigma = maps.fabric[0, 0], maps.conductivity[0, 0], maps.stress[0, 0]
    mean = 0.5 * float(sigma[0] + sigma[1])
    return {"coordination": float(maps.coordination[0, 0]),
            "porosity": float(maps.porosity[0, 0]), "f": float(fabric[0] - fabric[1]),
            "fxx": float(fabric[0]), "fyy": float(fabric[1]), "fxy": float(fabric[2]),
            "kxx": float(k[0]), "kyy": float(k[1]), "kxy": float(k[2]),
            "stress_anisotropy": float(maps.stress_anisotropy[0, 0]),
            "log_mean_stress": float(np.log(mean)) if mean > 0 else float("nan")}


def dataset_hash(data: dict) -> str:
    """sha256 over the rows in a canonical order (what a model card records): the columns,
    and the descriptors where the dataset has them."""
    order = np.lexsort((data["rotation"], data["key"]))
    columns = (*COLUMNS, *(c for c in DESCRIPTORS if c in data))
    payload = {c: np.asarray(data[c])[order].tolist() for c in (*columns, "key", "rotation")}
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def export(store: Store, path: Path, fmt: str, augment: str | None = "rot90",
           on_corrupt: str = "fail") -> dict:
    """Write the dataset as csv or npz; rows with a bad arrays file fail the export, or are
    left out and listed under ``skipped`` (``on_corrupt="skip"``)."""
    skipped: list = []
    data = dataset(store, augment, on_corrupt, skipped)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "npz":
        np.savez_compressed(path, **data)
    elif fmt == "csv":
        with path.open("w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(("key", "rotation", *COLUMNS))
            for i in range(len(data["key"])):  # repr: the shortest text that reads back exact
                writer.writerow([data["key"][i], int(data["rotation"][i]),
                                 *(repr(float(data[c][i])) for c in COLUMNS)])
    else:
        raise ValueError(f"format must be csv or npz, got {fmt!r}")
    return {"path": str(path), "rows": int(len(data["key"])), "rves": len(set(data["key"])),
            "dataset_sha256": dataset_hash(data), "skipped": skipped}


def plot_maps(store: Store, out: Path) -> list[str]:
    """Scatter maps of K̃xx, K̃yy, K̃xy over the f–η plane (the source's Fig. 7)."""
    import matplotlib  # noqa: PLC0415 (the plots extra)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415 (the plots extra)

    data = dataset(store, "rot90")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4))
    for ax, c, label in zip(axes, ("kxx", "kyy", "kxy"), ("K̃xx", "K̃yy", "K̃xy")):
        sc = ax.scatter(data["f"], data["porosity"], c=data[c], s=22, cmap="viridis",
                        edgecolors="none")
        fig.colorbar(sc, ax=ax, label=label)
        ax.set_xlabel("f = Fxx − Fyy")
        ax.set_ylabel("porosity η")
        ax.set_title(f"{label} ({len(data['key']) // 2} RVEs + 90° twins)")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path = out / "database_maps.png"
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return [str(path)]
