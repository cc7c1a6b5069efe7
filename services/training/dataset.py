"""The training set: (η, f, …) → (K̃xx, K̃yy) from the database, split by RVE
(docs/method.md §4).

The inputs are (η, f) by default, or any columns of the dataset (``db.export.dataset`` with
its descriptors: the stress anisotropy, the log mean stress). The split is drawn over RVE keys
(seeded), so each RVE and its 90°-rotated twin fall on the same side: a validation split
(80/20 by default) that early stopping watches, and optionally a **test** split taken first,
which no part of the fit ever sees, to judge the model on RVEs it never met.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

INPUTS = ("porosity", "f")  # the method's (η, f)


@dataclass(frozen=True)
class Split:
    """Inputs x [m, len(inputs)], targets y = (K̃xx, K̃yy) [m, 2], and the RVE keys [m], for
    the train, validation and (possibly empty) test rows."""

    x_train: np.ndarray
    y_train: np.ndarray
    x_val: np.ndarray
    y_val: np.ndarray
    keys_train: np.ndarray
    keys_val: np.ndarray
    x_test: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    y_test: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    keys_test: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=str))
    inputs: tuple[str, ...] = INPUTS


def inputs_targets(data: dict, inputs: tuple[str, ...] = INPUTS) -> tuple[np.ndarray,
                                                                          np.ndarray]:
    """The ``inputs`` columns and (K̃xx, K̃yy) of a dataset (``db.export.dataset``)."""
    missing = [c for c in inputs if c not in data]
    if missing:
        raise ValueError(f"the dataset has no column {missing} (inputs {list(inputs)}; "
                         "the stress descriptors need dataset(..., descriptors=True))")
    return (np.column_stack([data[c] for c in inputs]),
            np.column_stack([data["kxx"], data["kyy"]]))


def finite_rows(data: dict, inputs: tuple[str, ...] = INPUTS) -> tuple[dict, list[str]]:
    """The dataset without the RVEs (both twins) whose inputs or targets are not finite — a
    window without load has no ln p —, and the keys left out (the caller says so)."""
    x, y = inputs_targets(data, inputs)
    bad_rows = ~(np.all(np.isfinite(x), axis=1) & np.all(np.isfinite(y), axis=1))
    bad = sorted(set(np.asarray(data["key"])[bad_rows].tolist()))
    if not bad:
        return data, []
    keep = ~np.isin(data["key"], bad)
    return {c: np.asarray(v)[keep] for c, v in data.items()}, bad


def split_by_rve(data: dict, validation: float = 0.2, seed: int = 0, test: float = 0.0,
                 inputs: tuple[str, ...] = INPUTS) -> Split:
    """Random split of the RVE keys (the test keys first, then the validation share of the
    rest); every row follows its key."""
    if not 0.0 < validation < 1.0:
        raise ValueError(f"validation fraction must be in (0, 1), got {validation}")
    if not 0.0 <= test < 1.0 - validation:
        raise ValueError(f"test fraction must be in [0, {1 - validation:g}), got {test}")
    keys = np.unique(data["key"])
    if keys.size < 2:
        raise ValueError(f"need at least 2 RVEs to split, got {keys.size}")
    rng = np.random.default_rng(seed)
    shuffled = rng.permutation(keys)
    n_test = int(round(test * keys.size))
    n_val = max(1, int(round(validation * keys.size)))
    test_keys = set(shuffled[:n_test].tolist())
    val_keys = set(shuffled[n_test:n_test + n_val].tolist()) if n_test else \
        set(shuffled[:n_val].tolist())
    is_test = np.array([k in test_keys for k in data["key"]], dtype=bool)
    is_val = np.array([k in val_keys for k in data["key"]], dtype=bool)
    train = ~is_val & ~is_test
    x, y = inputs_targets(data, inputs)
    keys_all = np.asarray(data["key"])
    return Split(x[train], y[train], x[is_val], y[is_val], keys_all[train], keys_all[is_val],
                 x[is_test], y[is_test], keys_all[is_test], tuple(inputs))


def r_squared(y: np.ndarray, y_hat: np.ndarray) -> np.ndarray:
    """Coefficient of determination per output (Eq. 19): 1 − Σ(y − ŷ)² / Σ(y − ȳ)²."""
    y, y_hat = np.asarray(y, float), np.asarray(y_hat, float)
    return 1.0 - np.sum((y - y_hat) ** 2, axis=0) / np.sum((y - y.mean(axis=0)) ** 2, axis=0)


def rmse(y: np.ndarray, y_hat: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean((np.asarray(y) - np.asarray(y_hat)) ** 2, axis=0))
