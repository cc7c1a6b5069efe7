"""The inference API's wire format, shared by the service and its clients (numpy only, so a
client imports no numba and no onnxruntime).

Binary body (``application/x-grainheat-columns``): the request's columns one after the other,
each ``n`` little-endian float64 values, in one of :data:`REQUEST_LAYOUTS` (the last column,
``conductivity``, has n values or 1 for the whole batch); headers ``X-Grainheat-Items: n``,
``X-Grainheat-Columns`` (comma-separated) and optionally ``X-Grainheat-Outside``. The answer
has the same media type: columns ``kxx, kyy, kxy`` (float64, W/(m·K)) then ``inside``
(n bytes, 0/1).
"""
from __future__ import annotations

from typing import Literal

import numpy as np

BINARY = "application/x-grainheat-columns"
MODES = ("clamp", "reject", "extrapolate")  # what to do outside the validity region
DEFAULT_MODE = "clamp"
Outside = Literal["clamp", "reject", "extrapolate"]
REQUEST_LAYOUTS = (("porosity", "fabric", "conductivity"),
                   ("porosity", "fabric_xx", "fabric_yy", "fabric_xy", "conductivity"))
ANSWER_COLUMNS = ("kxx", "kyy", "kxy", "inside")
# what the service accepts (issue 25): the material k in [K_MIN, K_MAX] W/(m·K), the range of
# a scene's conductivity (so K = k·K̃ can neither underflow to 0 nor overflow), and fabrics of
# contact normals, F = ⟨n ⊗ n⟩: positive semidefinite, of trace 1 (to FABRIC_TOLERANCE), so
# f = Fxx − Fyy ∈ [−1, 1]
K_MIN, K_MAX = 1e-6, 1e4
FABRIC_TOLERANCE = 1e-6


def encode_binary(tensor: np.ndarray, inside: np.ndarray) -> bytes:
    """The binary answer of K [n, 3] (Kxx, Kyy, Kxy), W/(m·K), and ``inside`` [n]."""
    t = np.ascontiguousarray(tensor.T, dtype="<f8")
    return t.tobytes() + np.asarray(inside, dtype=np.uint8).tobytes()


def decode_binary(body: bytes, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(K [n, 3], inside [n]) from a binary answer."""
    values = np.frombuffer(body[: 24 * n], dtype="<f8").reshape(3, n).T
    inside = np.frombuffer(body[24 * n: 25 * n], dtype=np.uint8).astype(bool)
    return values, inside
