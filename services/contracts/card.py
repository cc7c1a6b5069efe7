"""The model card and the validity region, torch-free (inference imports this, never torch).

A card is JSON beside the .onnx file: the file's sha256, the dataset hash, the split, the
metrics, the input ranges and the validity region (bounding box and convex hull of the
training (η, f) points), the code version, the training settings, and probes: (η, f) points
with the answers the exported network gave there, which a loader must reproduce.

The pair is sealed twice: the card holds the .onnx file's sha256, and the card's own digest
(``card_sha256``, over its canonical JSON) is in the card and in the database's ``models``
row, so an edited card is refused and a registered model is checked against the registry.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import pydantic_core
from pydantic import BaseModel, ConfigDict, Field, ValidationError

CARD_VERSION = 2
MAX_CARD_BYTES = 16 * 1024 * 1024  # a card is a few kB; its probes and hull a few hundred
HEX64 = "^[0-9a-f]{64}$"
REQUIRED = ("sha256", "card_sha256", "validity", "metrics", "dataset_sha256", "probes",
            "inputs")


class ModelFileError(ValueError):
    """A model file or its card is missing, corrupt, or they do not match."""


def sha256_file(path: Path) -> str:
    """sha256 of a file's bytes, read in chunks (hashlib.file_digest)."""
    with Path(path).open("rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


@dataclass(frozen=True)
class ValidityRegion:
    """The (η, f) region covered by the training data: a box and a convex hull (CCW)."""

    box_min: np.ndarray  # [2]
    box_max: np.ndarray  # [2]
    hull: np.ndarray  # [k, 2], counter-clockwise

    @classmethod
    def from_points(cls, points: np.ndarray) -> ValidityRegion:
        from scipy.spatial import ConvexHull  # noqa: PLC0415 (start-up of serve: ~0.2 s; only training builds a hull)

        points = np.asarray(points, dtype=float)
        hull = points[ConvexHull(points).vertices]
        return cls(points.min(axis=0), points.max(axis=0), hull)

    @classmethod
    def from_card(cls, card: dict) -> ValidityRegion:
        """The card's region; :class:`ModelFileError` unless its hull is a proper polygon:
        at least 3 finite (η, f) vertices, counter-clockwise, of positive area."""
        try:
            v = card["validity"]
            region = cls(np.array(v["box_min"]), np.array(v["box_max"]),
                         np.asarray(v["hull"], dtype=np.float64))
        except (KeyError, TypeError, ValueError):
            raise ModelFileError("the card's validity region is malformed") from None
        hull = region.hull
        if hull.ndim != 2 or hull.shape[0] < 3 or hull.shape[1] != 2 \
                or not np.all(np.isfinite(hull)):
            raise ModelFileError("the card's validity region needs ≥ 3 finite (η, f) vertices")
        x, y = hull[:, 0], hull[:, 1]
        area = 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))  # shoelace
        if not area > 0:
            raise ModelFileError(f"the card's validity hull is empty or not counter-clockwise "
                                 f"(signed area {area:.3g})")
        return region

    def to_json(self) -> dict:
        return {"box_min": self.box_min.tolist(), "box_max": self.box_max.tolist(),
                "hull": self.hull.tolist(), "inputs": ["porosity", "f"]}

    @cached_property
    def _half_planes(self) -> tuple[np.ndarray, np.ndarray]:
        """Unit inward normals n [k, 2] and offsets c [k]: inside ⟺ n·p ≥ c for every edge."""
        edge = np.roll(self.hull, -1, axis=0) - self.hull
        normal = np.column_stack([-edge[:, 1], edge[:, 0]])
        normal /= np.linalg.norm(normal, axis=1)[:, None]
        return normal, np.sum(normal * self.hull, axis=1)

    def half_planes(self, tolerance: float = 1e-12) -> tuple[np.ndarray, np.ndarray]:
        """(n [k, 2], c − tolerance [k]) of :meth:`contains`, for callers that inline it."""
        normal, offset = self._half_planes
        return normal, offset - tolerance

    def contains(self, points: np.ndarray, tolerance: float = 1e-12) -> np.ndarray:
        """Bool [m]: inside the hull (edges included, within ``tolerance``)."""
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        normal, offset = self._half_planes
        return np.all(p @ normal.T >= offset - tolerance, axis=1)

    def project(self, points: np.ndarray) -> np.ndarray:
        """Nearest point of the hull for every point outside it (inside points unchanged)."""
        p = np.asarray(points, dtype=float).reshape(-1, 2).copy()
        outside = ~self.contains(p)
        if not np.any(outside):
            return p
        a = self.hull
        edge = (np.roll(a, -1, axis=0) - a)[None]
        rows = np.nonzero(outside)[0]
        for start in range(0, rows.size, 1 << 15):  # [block, edges, 2] temporaries, not [m, …]
            block = rows[start:start + (1 << 15)]
            q = p[block][:, None, :]
            t = np.clip(np.sum((q - a[None]) * edge, axis=2) / np.sum(edge * edge, axis=2),
                        0, 1)
            nearest = a[None] + t[..., None] * edge
            d = np.sum((nearest - q) ** 2, axis=2)
            p[block] = nearest[np.arange(block.size), np.argmin(d, axis=1)]
        return p


def probe_inputs(region: ValidityRegion, interior: int = 12) -> np.ndarray:
    """(η, f) points a loader evaluates [m, 2]: the hull's vertices and ``interior`` points
    on the segments from the centroid to them (deterministic)."""
    hull = region.hull
    centre = hull.mean(axis=0)
    picks = hull[np.linspace(0, len(hull) - 1, min(interior, len(hull))).astype(int)]
    return np.vstack([hull, 0.5 * (picks + centre), centre[None]])


def card_digest(card: dict) -> str:
    """sha256 of the card's canonical JSON without its own ``card_sha256`` field."""
    body = {k: v for k, v in card.items() if k != "card_sha256"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def write_card(model_path: Path, card: dict) -> Path:
    """Write ``<model>.card.json`` with the model file's sha256 and the card's digest."""
    model_path = Path(model_path)
    card = {**card, "card_version": CARD_VERSION, "file": model_path.name,
            "sha256": sha256_file(model_path)}
    card["card_sha256"] = card_digest(card)
    path = card_path(model_path)
    path.write_text(json.dumps(card, indent=1))
    return path


def card_path(model_path: Path) -> Path:
    model_path = Path(model_path)
    return model_path.with_name(model_path.stem + ".card.json")


def load_card(model_path: Path) -> dict:
    """Read and check a model's card: refuses a missing, corrupt or mismatched file.

    Only the seal is checked here (the digest and the model file's sha256): what serving needs
    from the card is :func:`check_card`'s. Every refusal is a :class:`ModelFileError`, whatever
    the file holds (a card nested 10⁵ deep, a digest that is a number, …)."""
    model_path = Path(model_path)
    if not model_path.is_file():
        raise ModelFileError(f"{model_path}: no model file")
    path = card_path(model_path)
    try:
        if path.stat().st_size > MAX_CARD_BYTES:
            raise ModelFileError(f"{path}: {path.stat().st_size} bytes, over the "
                                 f"{MAX_CARD_BYTES} a card may have")
        text = path.read_bytes()
    except FileNotFoundError:
        raise ModelFileError(f"{model_path}: no card {path.name} beside it") from None
    except OSError as err:
        raise ModelFileError(f"{path}: cannot be read ({err.strerror})") from None
    try:  # pydantic-core's parser: nesting beyond its recursion limit is an error, not a crash
        card = pydantic_core.from_json(text)
    except ValueError as err:
        what = "nested too deeply" if "recursion limit" in str(err) else "not valid JSON"
        raise ModelFileError(f"{path}: {what} ({err})") from None
    if not isinstance(card, dict):
        raise ModelFileError(f"{path}: not a model card (a JSON object)")
    for field in REQUIRED:
        if field not in card:
            raise ModelFileError(f"{path}: the card has no '{field}' (card version "
                                 f"{card.get('card_version', 1)}; remake it with grainheat train)")
    for field in ("sha256", "card_sha256"):
        if not isinstance(card[field], str):
            raise ModelFileError(f"{path}: the card's {field} is not a string (got "
                                 f"{type(card[field]).__name__})")
    try:
        digest = card_digest(card)
    except (ValueError, TypeError, RecursionError) as err:  # NaN, ±inf, …: not canonical JSON
        raise ModelFileError(f"{path}: the card cannot be digested ({err})") from None
    if digest != card["card_sha256"]:
        raise ModelFileError(f"{path}: the card was changed after it was written (its digest "
                             "does not match card_sha256)")
    actual = sha256_file(model_path)
    if actual != card["sha256"]:
        raise ModelFileError(f"{model_path}: sha256 {actual[:12]}… does not match its card's "
                             f"{card['sha256'][:12]}…; the file is corrupt or not this card's")
    return card


# ------------------------------------------------------------------ what serving reads
_Point = tuple[float, float]


class _Part(BaseModel):
    model_config = ConfigDict(strict=True, extra="allow", allow_inf_nan=False)


class _Inputs(_Part):
    name: str = Field(min_length=1, max_length=256)


class _Validity(_Part):
    box_min: _Point
    box_max: _Point
    hull: list[_Point] = Field(max_length=10_000)


class _Tolerance(_Part):
    rtol: float = Field(ge=0, le=1e-2)
    atol: float = Field(ge=0, le=1e-2)


class _Probes(_Part):
    points: list[_Point] = Field(max_length=10_000)
    outputs: list[_Point] = Field(max_length=10_000)
    tolerance: _Tolerance


class ServingCard(_Part):
    """The fields of a card that serving reads, typed (finite numbers, (η, f) pairs)."""

    sha256: str = Field(pattern=HEX64)
    card_sha256: str = Field(pattern=HEX64)
    inputs: _Inputs
    validity: _Validity
    probes: _Probes


def check_card(card: dict, where: str = "card") -> ServingCard:
    """The card's serving fields, typed; :class:`ModelFileError` naming the first bad fields
    (``validity.box_min: Tuple should have at least 2 items …``)."""
    try:  # JSON mode: strict types as written in the file (arrays for pairs)
        typed = ServingCard.model_validate_json(json.dumps(card))
    except ValidationError as err:
        parts = []
        for e in err.errors(include_url=False, include_input=False)[:3]:
            field = ".".join(str(p) for p in e["loc"]) or "(card)"
            parts.append(f"{field}: {e['msg']}")
        raise ModelFileError(f"{where}: the card's " + "; ".join(parts)) from None
    v = typed.validity
    if not all(lo < hi for lo, hi in zip(v.box_min, v.box_max)):
        raise ModelFileError(f"{where}: the card's validity.box_min must be below box_max "
                             f"(got {list(v.box_min)} and {list(v.box_max)})")
    return typed
