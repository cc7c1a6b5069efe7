"""The surrogate against simple baselines: validation R² and RMSE per output, and the time
to evaluate 10⁵ points (ANN through onnxruntime, one thread; baselines numpy/scipy).

Same split as the shipped model's card (seed, by RVE).

    python benchmarks/suite.py surrogate-baselines --write
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from grainheat.db.export import dataset
from grainheat.db.store import Store, default_db_path
from grainheat.services.contracts.card import load_card
from grainheat.services.training.baselines import DelaunayLinear, Quadratic
from grainheat.services.training.dataset import r_squared, rmse, split_by_rve
from grainheat.services.training.onnx_predictor import onnx_predictor


def timed(predict, x: np.ndarray, repeats: int = 5) -> float:
    """The fastest of ``repeats`` calls, s."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        predict(x)
        best = min(best, time.perf_counter() - t0)
    return best


def measure(points: int = 100_000, repeats: int = 5, db: Path | None = None,
            model: Path | None = None) -> str:
    db = db or default_db_path()
    model = model or default_db_path().parent / "surrogate.onnx"
    card = load_card(model)
    with Store(db) as store:
        split = split_by_rve(dataset(store, "rot90"), card["split"]["validation_fraction"],
                             card["split"]["seed"])
    models = {"ANN 2-16-2 (onnxruntime)": onnx_predictor(model),
              DelaunayLinear.name: DelaunayLinear(split.x_train, split.y_train),
              Quadratic.name: Quadratic(split.x_train, split.y_train)}
    rng = np.random.default_rng(0)
    lo, hi = split.x_train.min(axis=0), split.x_train.max(axis=0)
    x = rng.uniform(lo, hi, (points, 2))
    per = "10⁵" if points == 100_000 else f"{points:g}"
    lines = [f"Validation split of the shipped model's card ({len(split.y_val) // 2} RVEs + "
             f"twins); evaluation of {per} random (η, f) in the data's box, best of {repeats}.",
             "", f"| model | R² K̃xx | R² K̃yy | RMSE K̃xx | RMSE K̃yy | time per {per} points "
             "(ms) |", "|---|---|---|---|---|---|"]
    for name, predict in models.items():
        y_hat = predict(split.x_val)
        r2, err = r_squared(split.y_val, y_hat), rmse(split.y_val, y_hat)
        lines.append(f"| {name} | {r2[0]:.4f} | {r2[1]:.4f} | {err[0]:.2e} | {err[1]:.2e} | "
                     f"{timed(predict, x, repeats) * 1e3:.1f} |")
    return "\n".join(lines)


if __name__ == "__main__":
    from suite import script_main

    script_main("surrogate-baselines")
