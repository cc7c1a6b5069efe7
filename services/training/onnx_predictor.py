"""Evaluate an exported model with onnxruntime (no torch): for figures and baselines."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def onnx_predictor(path: Path):
    import onnxruntime as ort  # noqa: PLC0415 (the serve extra)

    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])

    name = session.get_inputs()[0].name

    def predict(x: np.ndarray) -> np.ndarray:
        """K̃ (the first output) at x [m, d]."""
        return session.run(None, {name: np.asarray(x, np.float32)})[0].astype(float)

    return predict
