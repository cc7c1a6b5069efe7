"""ONNX export of the surrogate with a parity check against torch (fails loudly).

The graph takes the raw inputs as float32 [batch, d] ("porosity_fabric" for the method's
(η, f); "inputs" for more columns, named in the card) and returns (K̃xx, K̃yy) float32
[batch, 2] ("conductivity"); an ensemble (:mod:`.ensemble`) also returns its σ of K̃
[batch, 2] ("conductivity_sd"). The batch axis is dynamic.
"""
from __future__ import annotations

import contextlib
import sys
from pathlib import Path

import numpy as np
import torch

from .ensemble import EnsembleNet, evaluate
from .model import SurrogateNet
from .train import predict

INPUT, OUTPUT, SD_OUTPUT = "porosity_fabric", "conductivity", "conductivity_sd"
STATE_INPUT = "inputs"  # the input's name when the columns are more than (η, f)
# float32 end to end: both runtimes round the same 2–16–2 graph; 1e-5 relative bounds the
# differences of reordered float32 sums (observed ~1e-7)
PARITY_RTOL, PARITY_ATOL = 1e-5, 1e-6


class ParityError(RuntimeError):
    """onnxruntime and torch disagree beyond the stated tolerance."""


def input_name(columns: int) -> str:
    return INPUT if columns == 2 else STATE_INPUT


def export_onnx(model: SurrogateNet | EnsembleNet, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    model.eval()
    d = model.hidden.in_features
    example = torch.zeros((4, d), dtype=torch.float32)
    batch = torch.export.Dim("batch", min=1)
    outputs = [OUTPUT, SD_OUTPUT] if isinstance(model, EnsembleNet) else [OUTPUT]
    with contextlib.redirect_stdout(sys.stderr):  # the exporter prints; stdout is for --json
        program = torch.onnx.export(model, (example,), input_names=[input_name(d)],
                                    output_names=outputs, dynamic_shapes=({0: batch},),
                                    dynamo=True)
    if program is None:
        raise RuntimeError("torch.onnx.export returned no program")
    program.save(str(path))
    return path


def parity_check(model: SurrogateNet | EnsembleNet, path: Path, box_min, box_max,
                 seed: int = 0, samples: int = 2000) -> dict:
    """Compare onnxruntime and torch on random inputs inside the box and far outside it
    (every output: the ensemble's σ too)."""
    import onnxruntime as ort  # noqa: PLC0415 (the serve extra)

    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(box_min, float), np.asarray(box_max, float)
    span = hi - lo
    inside = rng.uniform(lo, hi, (samples, lo.size))
    outside = rng.uniform(lo - 2 * span, hi + 2 * span, (samples, lo.size))
    x = np.vstack([inside, outside]).astype(np.float32)
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    if isinstance(model, EnsembleNet):
        onnx_out = np.hstack(session.run([OUTPUT, SD_OUTPUT], {input_name(lo.size): x}))
        torch_out = np.hstack(evaluate(model, x))
    else:
        onnx_out = session.run([OUTPUT], {input_name(lo.size): x})[0]
        torch_out = predict(model, x)
    onnx_out = onnx_out.astype(np.float64)
    err = np.abs(onnx_out - torch_out)
    worst = float(np.max(err / (PARITY_ATOL + PARITY_RTOL * np.abs(torch_out))))
    if worst > 1.0 or not np.all(np.isfinite(onnx_out)):
        raise ParityError(f"onnxruntime and torch differ by up to {err.max():.3g} "
                          f"(tolerance {PARITY_RTOL} relative + {PARITY_ATOL} absolute)")
    return {"samples": int(x.shape[0]), "max_abs_diff": float(err.max()),
            "tolerance": {"rtol": PARITY_RTOL, "atol": PARITY_ATOL}}
