"""ONNX export of the surrogate with a parity check against torch (fails loudly).

The graph takes raw (η, f) as float32 [batch, 2] ("porosity_fabric") and returns
(K̃xx, K̃yy) float32 [batch, 2] ("conductivity"); the batch axis is dynamic.
"""
from __future__ import annotations

import contextlib
import sys
from pathlib import Path

import numpy as np
import torch

from .model import SurrogateNet
from .train import predict

INPUT, OUTPUT = "porosity_fabric", "conductivity"
# float32 end to end: both runtimes round the same 2–16–2 graph; 1e-5 relative bounds the
# differences of reordered float32 sums (observed ~1e-7)
PARITY_RTOL, PARITY_ATOL = 1e-5, 1e-6


class ParityError(RuntimeError):
    """onnxruntime and torch disagree beyond the stated tolerance."""


def export_onnx(model: SurrogateNet, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    model.eval()
    example = torch.zeros((4, 2), dtype=torch.float32)
    batch = torch.export.Dim("batch", min=1)
    with contextlib.redirect_stdout(sys.stderr):  # the exporter prints; stdout is for --json
        program = torch.onnx.export(model, (example,), input_names=[INPUT],
                                    output_names=[OUTPUT], dynamic_shapes=({0: batch},),
                                    dynamo=True)
    if program is None:
        raise RuntimeError("torch.onnx.export returned no program")
    program.save(str(path))
    return path


def parity_check(model: SurrogateNet, path: Path, box_min, box_max, seed: int = 0,
                 samples: int = 2000) -> dict:
    """Compare onnxruntime and torch on random (η, f) inside the box and far outside it."""
    import onnxruntime as ort  # noqa: PLC0415 (the serve extra)

    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(box_min, float), np.asarray(box_max, float)
    span = hi - lo
    inside = rng.uniform(lo, hi, (samples, 2))
    outside = rng.uniform(lo - 2 * span, hi + 2 * span, (samples, 2))
    x = np.vstack([inside, outside]).astype(np.float32)
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    onnx_out = session.run([OUTPUT], {INPUT: x})[0].astype(np.float64)
    torch_out = predict(model, x)
    err = np.abs(onnx_out - torch_out)
    worst = float(np.max(err / (PARITY_ATOL + PARITY_RTOL * np.abs(torch_out))))
    if worst > 1.0 or not np.all(np.isfinite(onnx_out)):
        raise ParityError(f"onnxruntime and torch differ by up to {err.max():.3g} "
                          f"(tolerance {PARITY_RTOL} relative + {PARITY_ATOL} absolute)")
    return {"samples": int(x.shape[0]), "max_abs_diff": float(err.max()),
            "tolerance": {"rtol": PARITY_RTOL, "atol": PARITY_ATOL}}
