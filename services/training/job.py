"""The training job: database → split → fit → ONNX + card → models table (+ figures)."""
from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from grainheat.db.export import dataset, dataset_hash
from grainheat.db.store import Store
from grainheat.services.rve.protocol import CODE_VERSION

from ..contracts.card import ValidityRegion, load_card, probe_inputs, write_card
from .dataset import split_by_rve
from .figures import plot_all
from .onnx_predictor import onnx_predictor

MODEL_NAME = "surrogate.onnx"


def run_training(store: Store, out: Path, seed: int = 0, epochs: int = 5000,
                 figures: Path | None = None, validation: float = 0.2) -> dict:
    from .export import PARITY_ATOL, PARITY_RTOL, export_onnx, parity_check  # noqa: PLC0415 (the train extra: torch)
    from .train import train  # noqa: PLC0415 (the train extra: torch)

    t0 = time.perf_counter()
    data = dataset(store, "rot90")
    if len(data["key"]) < 10:
        raise ValueError(f"the database holds {len(data['key']) // 2} RVEs; training needs at "
                         "least 5")
    split = split_by_rve(data, validation, seed)
    result = train(split, seed=seed, epochs=epochs)
    region = ValidityRegion.from_points(np.vstack([split.x_train, split.x_val]))
    out = Path(out)
    model_path = export_onnx(result.model, out / MODEL_NAME)
    parity = parity_check(result.model, model_path, region.box_min, region.box_max, seed)
    predict = onnx_predictor(model_path)  # one session for the probes and the figures
    probes = probe_inputs(region)
    answers = predict(probes)

    card: dict[str, Any] = {
        "model": "2-16-2 tanh MLP, linear outputs, input scaling inside the graph",
        "inputs": {"name": "porosity_fabric", "columns": ["porosity", "f"], "dtype": "float32"},
        "outputs": {"name": "conductivity", "columns": ["kxx_dimensionless",
                                                        "kyy_dimensionless"]},
        "input_ranges": {"porosity": [float(region.box_min[0]), float(region.box_max[0])],
                         "f": [float(region.box_min[1]), float(region.box_max[1])]},
        "validity": region.to_json(),
        "dataset_sha256": dataset_hash(data),
        "database": str(store.path),
        "split": {"seed": seed, "validation_fraction": validation,
                  "validation_rves": sorted(set(split.keys_val.tolist())),
                  "training_rves": int(len(set(split.keys_train.tolist())))},
        "metrics": result.metrics,
        "parity": parity,
        # what the exported network answers at these points (float32 inputs); a loader that
        # gets other answers, or non-positive ones, refuses the model
        "probes": {"points": probes.tolist(), "outputs": answers.tolist(),
                   "tolerance": {"rtol": PARITY_RTOL, "atol": PARITY_ATOL}},
        "training": {**result.settings, "wall_time_s": result.wall_time_s},
        "code_version": {"rve": CODE_VERSION, "training": "train-1"},
    }
    path = write_card(model_path, card)
    card = load_card(model_path)
    # the file is recorded relative to the database's folder, so the record travels with it
    relative = os.path.relpath(model_path.resolve(), store.path.parent.resolve())
    store.add_model(card["sha256"], relative,
                    card["dataset_sha256"], card)
    files: dict[str, Any] = {"model": str(model_path), "card": str(path)}
    if figures is not None:
        files["figures"] = plot_all(figures, result.history, split, predict,
                                    region, result.metrics)
    return {"metrics": result.metrics, "parity": parity, "files": files,
            "sha256": card["sha256"], "dataset_sha256": card["dataset_sha256"],
            "training_wall_time_s": result.wall_time_s, "wall_time_s": time.perf_counter() - t0}
