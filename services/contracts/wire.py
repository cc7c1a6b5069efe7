"""The inference API's wire format, shared by the service and its clients (numpy only, so a
client imports no numba and no onnxruntime).

Binary body (``application/x-grainheat-columns``): the request's columns one after the other,
each ``n`` little-endian float64 values, in one of :data:`REQUEST_LAYOUTS` (the last column,
``conductivity``, has n values or 1 for the whole batch; the stress columns, Pa, are optional
and needed by a model whose inputs derive from the stress, and so is ``coordination``, z =
2 n_c / n_d ≥ 0, after them, needed by a model of the coordination); headers
``X-Grainheat-Items: n``, ``X-Grainheat-Columns`` (comma-separated) and optionally
``X-Grainheat-Outside``. The answer has the same media type: columns ``kxx, kyy, kxy``
(float64, W/(m·K)) then ``inside`` (n bytes, 0/1), then, from a model with an uncertainty
output only, ``kxx_sd, kyy_sd, kxy_sd`` (float64, W/(m·K), from byte 25·n: an answer without
them is read the same);
``X-Grainheat-Columns`` of the answer names them (:data:`ANSWER_COLUMNS` or
:data:`ANSWER_COLUMNS_SD`).
"""
from __future__ import annotations

from typing import Literal

import numpy as np

BINARY = "application/x-grainheat-columns"
MODES = ("clamp", "reject", "extrapolate")  # what to do outside the validity region
DEFAULT_MODE = "clamp"
Outside = Literal["clamp", "reject", "extrapolate"]
STRESS = ("stress_xx", "stress_yy", "stress_xy")  # σ, Pa, compression positive
COORDINATION = "coordination"  # z = 2 n_c / n_d, contacts per disk, ≥ 0
# porosity, the fabric (f or its tensor), optionally the stress, optionally the coordination,
# then k: the four layouts without the coordination, then the same four with it
REQUEST_LAYOUTS = tuple(
    ("porosity", *fabric, *stress, *coordination, "conductivity")
    for coordination in ((), (COORDINATION,)) for stress in ((), STRESS)
    for fabric in (("fabric",), ("fabric_xx", "fabric_yy", "fabric_xy")))
ANSWER_COLUMNS = ("kxx", "kyy", "kxy", "inside")
SD_COLUMNS = ("kxx_sd", "kyy_sd", "kxy_sd")  # σ of Kxx, Kyy, Kxy, W/(m·K)
ANSWER_COLUMNS_SD = (*ANSWER_COLUMNS, *SD_COLUMNS)
# what the service accepts (issue 25): the material k in [K_MIN, K_MAX] W/(m·K), the range of
# a scene's conductivity (so K = k·K̃ can neither underflow to 0 nor overflow), and fabrics of
# contact normals, F = ⟨n ⊗ n⟩: positive semidefinite, of trace 1 (to FABRIC_TOLERANCE), so
# f = Fxx − Fyy ∈ [−1, 1]
K_MIN, K_MAX = 1e-6, 1e4
FABRIC_TOLERANCE = 1e-6


def stress_problem(stress: np.ndarray) -> str | None:
    """What is wrong with stress rows (σxx, σyy, σxy) [n, 3], Pa, or None: every value finite
    and the mean stress p = (σxx + σyy)/2 > 0 (ln p is an input), naming the items."""
    bad = np.nonzero(~np.all(np.isfinite(stress), axis=1))[0]
    if bad.size:
        return f"stress: not finite (NaN or ±inf) at items {bad[:20].tolist()}"
    bad = np.nonzero(~(stress[:, 0] + stress[:, 1] > 0))[0]
    if bad.size:
        return (f"stress: the mean stress p = (σxx + σyy)/2 must be > 0 Pa (compression "
                f"positive); not at items {bad[:20].tolist()}")
    return None


def coordination_problem(z: np.ndarray) -> str | None:
    """What is wrong with coordinations z [n] (contacts per disk), or None: every value
    finite and ≥ 0, naming the items."""
    bad = np.nonzero(~np.isfinite(z))[0]
    if bad.size:
        return f"coordination: not finite (NaN or ±inf) at items {bad[:20].tolist()}"
    bad = np.nonzero(~(z >= 0))[0]
    if bad.size:
        return (f"coordination: must be ≥ 0 (contacts per disk, z = 2 n_c / n_d); not at "
                f"items {bad[:20].tolist()}")
    return None


def encode_binary(tensor: np.ndarray, inside: np.ndarray, sd: np.ndarray | None = None) -> bytes:
    """The binary answer of K [n, 3] (Kxx, Kyy, Kxy), W/(m·K), and ``inside`` [n]; then the
    σ of K [n, 3], W/(m·K), where the model gives it."""
    t = np.ascontiguousarray(tensor.T, dtype="<f8")
    body = t.tobytes() + np.asarray(inside, dtype=np.uint8).tobytes()
    if sd is not None:
        body += np.ascontiguousarray(sd.T, dtype="<f8").tobytes()
    return body


def decode_binary(body: bytes, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(K [n, 3], inside [n]) from a binary answer (:func:`decode_binary_sd` for its σ)."""
    values = np.frombuffer(body[: 24 * n], dtype="<f8").reshape(3, n).T
    inside = np.frombuffer(body[24 * n: 25 * n], dtype=np.uint8).astype(bool)
    return values, inside


def decode_binary_sd(body: bytes, n: int) -> np.ndarray | None:
    """σ of K [n, 3] (W/(m·K)) from a binary answer that has it (49·n bytes), else None."""
    if len(body) < 49 * n:
        return None
    return np.frombuffer(body[25 * n: 49 * n], dtype="<f8").reshape(3, n).T
