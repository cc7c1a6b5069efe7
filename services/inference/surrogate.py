"""The surrogate at inference time: an onnxruntime session checked against its card, and the
map from microstructure to K (docs/method.md §0, §4). Torch-free.

* Scalar fabric f: the network is evaluated at (η, f) and gives (K̃xx, K̃yy), K̃xy = 0.
* Full fabric tensor (Fxx, Fyy, Fxy): evaluated in the fabric's principal frame, at
  f = λ1 − λ2 ≥ 0, and the diagonal answer is rotated back, K̃ = R diag(K̃1, K̃2) Rᵀ, so a
  rotated microstructure gets the rotated tensor (with a non-zero K̃xy).
* Outside the validity region (the convex hull of the training (η, f)): ``extrapolate``
  (answer and flag), ``clamp`` (project onto the region, answer and flag) or ``reject``
  (:class:`OutsideValidityError` naming the items).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..training.card import ValidityRegion, load_card

MODES = ("extrapolate", "clamp", "reject")


class OutsideValidityError(ValueError):
    """Some items lie outside the model's validity region and the caller asked to reject."""

    def __init__(self, items: np.ndarray):
        self.items = items
        shown = items[:20].tolist()
        more = f" (and {items.size - 20} more)" if items.size > 20 else ""
        super().__init__(f"{items.size} items outside the validity region: {shown}{more}")


class Surrogate:
    """A loaded, verified model: ``Surrogate(path)`` refuses a file that fails its card."""

    def __init__(self, path: Path, threads: int = 1):
        import onnxruntime as ort

        self.path = Path(path)
        self.card = load_card(self.path)
        self.region = ValidityRegion.from_card(self.card)
        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        self.session = ort.InferenceSession(str(self.path), options,
                                            providers=["CPUExecutionProvider"])
        self.input = self.card.get("inputs", {}).get("name", "porosity_fabric")

    @property
    def sha256(self) -> str:
        return self.card["sha256"]

    def dimensionless(self, porosity: np.ndarray, f: np.ndarray) -> np.ndarray:
        """(K̃xx, K̃yy) at (η, f), [m, 2]: the network as trained."""
        x = np.column_stack([porosity, f]).astype(np.float32)
        if x.shape[0] == 0:
            return np.zeros((0, 2))
        return self.session.run(None, {self.input: x})[0].astype(np.float64)

    def conductivity(self, porosity, fabric, k, mode: str = "extrapolate"):
        """K = k·K̃ as (Kxx, Kyy, Kxy), W/(m·K), [m, 3], and the inside flags [m].

        ``fabric`` is f [m] or (Fxx, Fyy, Fxy) [m, 3]; ``k`` the material conductivity,
        W/(m·K), [m] or scalar.
        """
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        porosity = np.asarray(porosity, dtype=float).ravel()
        fabric = np.asarray(fabric, dtype=float)
        k = np.broadcast_to(np.asarray(k, dtype=float), porosity.shape)
        full = fabric.ndim == 2
        if full:
            f, angle = principal_frame(fabric)
        else:
            f, angle = fabric.ravel(), np.zeros_like(porosity)
        points = np.column_stack([porosity, f])
        inside = self.region.contains(points)
        if mode == "reject" and not np.all(inside):
            raise OutsideValidityError(np.nonzero(~inside)[0])
        if mode == "clamp":
            points = self.region.project(points)
        kt = self.dimensionless(points[:, 0], points[:, 1])
        c, s = np.cos(angle), np.sin(angle)
        k1, k2 = kt[:, 0], kt[:, 1]
        kxx = c * c * k1 + s * s * k2
        kyy = s * s * k1 + c * c * k2
        kxy = c * s * (k1 - k2)
        return k[:, None] * np.column_stack([kxx, kyy, kxy]), inside


def principal_frame(fabric: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """f = λ1 − λ2 ≥ 0 and the angle θ of the major axis for (Fxx, Fyy, Fxy) rows."""
    fxx, fyy, fxy = fabric[:, 0], fabric[:, 1], fabric[:, 2]
    half = 0.5 * (fxx - fyy)
    radius = np.hypot(half, fxy)
    return 2.0 * radius, 0.5 * np.arctan2(fxy, half)


def default_model_path() -> Path:
    """The shipped model (db/data/surrogate.onnx)."""
    from grainheat.db.store import default_db_path

    return default_db_path().parent / "surrogate.onnx"
