"""The training set: (η, f) → (K̃xx, K̃yy) from the database, split by RVE (docs/method.md §4).

The 80/20 split is drawn over RVE keys (seeded), so each RVE and its 90°-rotated twin fall on
the same side and the validation measures RVEs the network never saw.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Split:
    """Inputs x = (η, f) [m, 2], targets y = (K̃xx, K̃yy) [m, 2], and the RVE keys [m]."""

    x_train: np.ndarray
    y_train: np.ndarray
    x_val: np.ndarray
    y_val: np.ndarray
    keys_train: np.ndarray
    keys_val: np.ndarray


def inputs_targets(data: dict) -> tuple[np.ndarray, np.ndarray]:
    """(η, f) and (K̃xx, K̃yy) columns of a dataset (``db.export.dataset``)."""
    return (np.column_stack([data["porosity"], data["f"]]),
            np.column_stack([data["kxx"], data["kyy"]]))


def split_by_rve(data: dict, validation: float = 0.2, seed: int = 0) -> Split:
    """Random split of the RVE keys; every row follows its key."""
    if not 0.0 < validation < 1.0:
        raise ValueError(f"validation fraction must be in (0, 1), got {validation}")
    keys = np.unique(data["key"])
    if keys.size < 2:
        raise ValueError(f"need at least 2 RVEs to split, got {keys.size}")
    rng = np.random.default_rng(seed)
    n_val = max(1, int(round(validation * keys.size)))
    val_keys = set(rng.permutation(keys)[:n_val].tolist())
    is_val = np.array([k in val_keys for k in data["key"]])
    x, y = inputs_targets(data)
    return Split(x[~is_val], y[~is_val], x[is_val], y[is_val], data["key"][~is_val],
                 data["key"][is_val])


def r_squared(y: np.ndarray, y_hat: np.ndarray) -> np.ndarray:
    """Coefficient of determination per output (Eq. 19): 1 − Σ(y − ŷ)² / Σ(y − ȳ)²."""
    y, y_hat = np.asarray(y, float), np.asarray(y_hat, float)
    return 1.0 - np.sum((y - y_hat) ** 2, axis=0) / np.sum((y - y.mean(axis=0)) ** 2, axis=0)


def rmse(y: np.ndarray, y_hat: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean((np.asarray(y) - np.asarray(y_hat)) ** 2, axis=0))
