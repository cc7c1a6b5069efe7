"""The training job: database → split → fit → ONNX + card → models table (+ figures)."""
from __future__ import annotations

import logging
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from grainheat.db.export import dataset, dataset_hash
from grainheat.db.store import Store
from grainheat.services.rve.protocol import CODE_VERSION

from ..contracts.card import ValidityRegion, load_card, probe_inputs, write_card
from .dataset import INPUTS, finite_rows, r_squared, rmse, split_by_rve
from .figures import plot_all
from .onnx_predictor import onnx_predictor

log = logging.getLogger("grainheat.train")


def run_training(store: Store, out: Path, seed: int = 0, epochs: int = 5000,
                 figures: Path | None = None, validation: float = 0.2,
                 inputs: tuple[str, ...] = INPUTS, homogenization: str = "hull",
                 members: int = 1, test: float = 0.0, name: str = "surrogate") -> dict:
    """Fit, export and register a surrogate. The method's model is the default: (η, f), the
    RVEs as stored (hull), one network, 80/20. A state-aware model names more ``inputs``
    (the stress descriptors), ``homogenization="window"`` (db.export), an ensemble of
    ``members`` (its σ, :mod:`.ensemble`) and a ``test`` share of RVEs no fit sees."""
    from .ensemble import coverage, evaluate, train_ensemble  # noqa: PLC0415 (the train extra: torch)
    from .export import PARITY_ATOL, PARITY_RTOL, SD_OUTPUT, export_onnx, input_name, parity_check  # noqa: PLC0415 (the train extra: torch)
    from .train import train  # noqa: PLC0415 (the train extra: torch)

    t0 = time.perf_counter()
    inputs = tuple(inputs)
    if inputs[:2] != INPUTS:
        raise ValueError(f"the inputs must start with (porosity, f), got {list(inputs)}")
    data = dataset(store, "rot90", descriptors=len(inputs) > 2,
                   homogenization=homogenization)
    data, dropped = finite_rows(data, inputs)
    if dropped:
        log.warning("left out %d RVE(s) whose inputs are not finite (no load in the window): "
                    "%s", len(dropped), ", ".join(k[:12] for k in dropped))
    if len(data["key"]) < 10:
        raise ValueError(f"the database holds {len(data['key']) // 2} RVEs; training needs at "
                         "least 5")
    split = split_by_rve(data, validation, seed, test=test, inputs=inputs)
    model: Any
    if members > 1:
        model, results = train_ensemble(split, members, seed, epochs)
        result = results[0]
        metrics = _metrics(lambda x: evaluate(model, x)[0], split)
        metrics["members"] = [r.metrics for r in results]
        metrics["best_epoch"] = result.metrics["best_epoch"]
    else:
        result = train(split, seed=seed, epochs=epochs)
        model, metrics = result.model, result.metrics
    seen = np.vstack([split.x_train, split.x_val])
    region = ValidityRegion.from_points(seen[:, :2])
    box_min, box_max = seen.min(axis=0), seen.max(axis=0)
    out = Path(out)
    model_path = export_onnx(model, out / f"{name}.onnx")
    parity = parity_check(model, model_path, box_min, box_max, seed)
    predict = onnx_predictor(model_path)  # one session for the probes and the figures
    probes = probe_inputs(region) if len(inputs) == 2 else _state_probes(seen)
    answers = predict(probes)
    hidden = result.settings["hidden"]
    d = len(inputs)
    card: dict[str, Any] = {
        "model": (f"{d}-{hidden}-2 tanh MLP, linear outputs, input scaling inside the graph"
                  if members == 1 else
                  f"ensemble of {members} {d}-{hidden}-2 tanh MLPs fused into one "
                  f"{d}-{hidden * members}-2 (their mean), with the σ of K̃ as a second output"),
        "inputs": {"name": input_name(d), "columns": list(inputs), "dtype": "float32"},
        "outputs": {"name": "conductivity", "columns": ["kxx_dimensionless",
                                                        "kyy_dimensionless"]},
        "input_ranges": {c: [float(box_min[i]), float(box_max[i])]
                         for i, c in enumerate(inputs)},
        "validity": {**region.to_json(), "box_min": box_min.tolist(),
                     "box_max": box_max.tolist(), "columns": list(inputs)},
        "homogenization": homogenization,
        # the stress inputs are elastic forces, s_n δ with s_n ∝ E (Eq. 7): ln p is learned at
        # this material's E; a packing of another E has another ln p at the same geometry
        "material": {"young_modulus": store.material_young_modulus(),
                     "conductivity": store.material_conductivity()},
        "left_out_rves": dropped,
        "dataset_sha256": dataset_hash(data),
        "database": str(store.path),
        "split": {"seed": seed, "validation_fraction": validation, "test_fraction": test,
                  "validation_rves": sorted(set(split.keys_val.tolist())),
                  "test_rves": sorted(set(split.keys_test.tolist())),
                  "training_rves": int(len(set(split.keys_train.tolist())))},
        "metrics": metrics,
        "parity": parity,
        # what the exported network answers at these points (float32 inputs); a loader that
        # gets other answers, or non-positive ones, refuses the model
        "probes": {"points": probes.tolist(), "outputs": answers.tolist(),
                   "tolerance": {"rtol": PARITY_RTOL, "atol": PARITY_ATOL}},
        "training": {**result.settings, "members": members,
                     "wall_time_s": time.perf_counter() - t0},
        "code_version": {"rve": CODE_VERSION, "training": "train-2"},
    }
    if members > 1:
        card["uncertainty"] = {
            "output": SD_OUTPUT,
            "method": "σ² = σ_ens² + (r·K̃)²: the members' spread and the relative RVE-to-RVE "
                      "scatter r calibrated on the validation RVEs (docs/method.md §4)",
            "residual_relative": model.residual.tolist(),
            "members": members,
            "coverage_test": coverage(model, split.x_test, split.y_test)
            if len(split.y_test) else None,
            "coverage_validation": coverage(model, split.x_val, split.y_val)}
    path = write_card(model_path, card)
    card = load_card(model_path)
    # the file is recorded relative to the database's folder, so the record travels with it
    relative = os.path.relpath(model_path.resolve(), store.path.parent.resolve())
    store.add_model(card["sha256"], relative,
                    card["dataset_sha256"], card)
    files: dict[str, Any] = {"model": str(model_path), "card": str(path)}
    if figures is not None:
        files["figures"] = plot_all(figures, result.history, split, predict,
                                    region, metrics)
    return {"metrics": metrics, "parity": parity, "files": files,
            "uncertainty": card.get("uncertainty"),
            "sha256": card["sha256"], "dataset_sha256": card["dataset_sha256"],
            "training_wall_time_s": result.wall_time_s, "wall_time_s": time.perf_counter() - t0}


def _metrics(predict, split) -> dict:
    """R² and RMSE of (K̃xx, K̃yy) on each split (Eq. 19)."""
    out = {}
    parts = [("train", split.x_train, split.y_train), ("validation", split.x_val, split.y_val)]
    if len(split.y_test):
        parts.append(("test", split.x_test, split.y_test))
    for name, x, y in parts:
        y_hat = predict(x)
        r2, err = r_squared(y, y_hat), rmse(y, y_hat)
        out[name] = {"r2_kxx": float(r2[0]), "r2_kyy": float(r2[1]),
                     "rmse_kxx": float(err[0]), "rmse_kyy": float(err[1]), "rows": int(len(y))}
    return out


def _state_probes(seen: np.ndarray, count: int = 24) -> np.ndarray:
    """Probe points of a model with more inputs than (η, f): ``count`` of its training rows,
    spread by porosity (deterministic), and their centroid; all inside the data."""
    order = np.argsort(seen[:, 0], kind="stable")
    picks = seen[order[np.linspace(0, len(order) - 1, min(count, len(order))).astype(int)]]
    return np.vstack([picks, seen.mean(axis=0)[None]])
