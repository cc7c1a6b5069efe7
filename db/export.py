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

import numpy as np

from .store import Store

COLUMNS = ("porosity", "f", "fxx", "fyy", "fxy", "kxx", "kyy", "kxy")


def dataset(store: Store, augment: str | None = "rot90") -> dict:
    """Columns as arrays plus ``key`` (RVE key) and ``rotation`` (0 or 90), one row each."""
    if augment not in (None, "none", "rot90"):
        raise ValueError(f"augment must be 'rot90' or 'none', got {augment!r}")
    rows = store.results()
    base = {c: np.array([r[c] for r in rows], dtype=float) for c in COLUMNS}
    keys = np.array([r["key"] for r in rows])
    out = {c: base[c] for c in COLUMNS}
    out["key"], out["rotation"] = keys, np.zeros(len(rows), dtype=np.int64)
    if augment == "rot90":
        twin = {"porosity": base["porosity"], "f": -base["f"], "fxx": base["fyy"],
                "fyy": base["fxx"], "fxy": -base["fxy"], "kxx": base["kyy"], "kyy": base["kxx"],
                "kxy": -base["kxy"]}
        out = {c: np.concatenate([out[c], twin[c]]) for c in COLUMNS}
        out["key"] = np.concatenate([keys, keys])
        out["rotation"] = np.concatenate([np.zeros(len(rows), np.int64),
                                          np.full(len(rows), 90, np.int64)])
    return out


def dataset_hash(data: dict) -> str:
    """sha256 over the rows in a canonical order (what a model card records)."""
    order = np.lexsort((data["rotation"], data["key"]))
    payload = {c: np.asarray(data[c])[order].tolist() for c in (*COLUMNS, "key", "rotation")}
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def export(store: Store, path: Path, fmt: str, augment: str | None = "rot90") -> dict:
    data = dataset(store, augment)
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
            "dataset_sha256": dataset_hash(data)}


def plot_maps(store: Store, out: Path) -> list[str]:
    """Scatter maps of K̃xx, K̃yy, K̃xy over the f–η plane (the source's Fig. 7)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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
