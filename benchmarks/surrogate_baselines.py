"""The surrogate against simple baselines: validation R² and RMSE per output, and the time
to evaluate 10⁵ points (ANN through onnxruntime, one thread; baselines numpy/scipy).

Same split as the shipped model's card (seed, by RVE).

    python benchmarks/surrogate_baselines.py --write
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from _tables import replace_section

from grainheat.db.export import dataset
from grainheat.db.store import Store, default_db_path
from grainheat.services.contracts.card import load_card
from grainheat.services.training.baselines import DelaunayLinear, Quadratic
from grainheat.services.training.dataset import r_squared, rmse, split_by_rve
from grainheat.services.training.inference_free import onnx_predictor

ROOT = Path(__file__).resolve().parents[1]


def timed(predict, x, repeats=5) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        predict(x)
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--db", type=Path, default=default_db_path())
    parser.add_argument("--model", type=Path, default=default_db_path().parent / "surrogate.onnx")
    parser.add_argument("--write", action="store_true")
    args = parser.parse_args()
    card = load_card(args.model)
    with Store(args.db) as store:
        split = split_by_rve(dataset(store, "rot90"), card["split"]["validation_fraction"],
                             card["split"]["seed"])
    models = {"ANN 2-16-2 (onnxruntime)": onnx_predictor(args.model),
              DelaunayLinear.name: DelaunayLinear(split.x_train, split.y_train),
              Quadratic.name: Quadratic(split.x_train, split.y_train)}
    rng = np.random.default_rng(0)
    lo, hi = split.x_train.min(axis=0), split.x_train.max(axis=0)
    points = rng.uniform(lo, hi, (100_000, 2))
    rows = []
    for name, predict in models.items():
        y_hat = predict(split.x_val)
        r2, err = r_squared(split.y_val, y_hat), rmse(split.y_val, y_hat)
        rows.append({"model": name, "r2_kxx": float(r2[0]), "r2_kyy": float(r2[1]),
                     "rmse_kxx": float(err[0]), "rmse_kyy": float(err[1]),
                     "seconds_per_1e5": timed(predict, points)})
    print(json.dumps(rows, indent=1))
    if args.write:
        lines = [f"Validation split of the shipped model's card ({len(split.y_val) // 2} RVEs + "
                 "twins); evaluation of 10⁵ random (η, f) in the data's box, best of 5.", "",
                 "| model | R² K̃xx | R² K̃yy | RMSE K̃xx | RMSE K̃yy | time per 10⁵ points (ms) |",
                 "|---|---|---|---|---|---|"]
        lines += [f"| {r['model']} | {r['r2_kxx']:.4f} | {r['r2_kyy']:.4f} | {r['rmse_kxx']:.2e} | "
                  f"{r['rmse_kyy']:.2e} | {r['seconds_per_1e5'] * 1e3:.1f} |" for r in rows]
        replace_section(ROOT / "BENCHMARKS.md", "surrogate-baselines", "\n".join(lines))


if __name__ == "__main__":
    main()
