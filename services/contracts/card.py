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

CARD_VERSION = 2  # a card of an (η, f) model
STATE_CARD_VERSION = 3  # a card whose inputs go beyond (η, f) (issue 21)
# the input columns a card may name, in the order a card lists them: η and f first (the hull is
# theirs), then any of the stress columns (what the service derives them from: its docs) and
# the coordination z = 2 n_c / n_d (contacts per disk, ≥ 0, rotation-invariant; given as is)
COLUMNS = ("porosity", "f", "stress_anisotropy", "log_mean_stress", "coordination")
PLANE = ("porosity", "f")  # the columns of the hull; a card without "columns" has only these
STRESS_COLUMNS = ("stress_anisotropy", "log_mean_stress")
COORDINATION_COLUMN = "coordination"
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
    """The region covered by the training data: the convex hull (CCW) of its (η, f) points and
    a box per input column. A model of (η, f) only has a box of 2; one of d columns (η, f
    first) a box of d, and a point is inside when its (η, f) is in the hull and each other
    column within the box (:meth:`contains_inputs`)."""

    box_min: np.ndarray  # [d]
    box_max: np.ndarray  # [d]
    hull: np.ndarray  # [k, 2], counter-clockwise, of (η, f)

    @classmethod
    def from_points(cls, points: np.ndarray) -> ValidityRegion:
        """The region of training inputs ``points`` [m, d] (η, f first): the hull of their
        (η, f), the box of every column."""
        from scipy.spatial import ConvexHull  # noqa: PLC0415 (start-up of serve: ~0.2 s; only training builds a hull)

        points = np.asarray(points, dtype=float)
        plane = points[:, :2]
        hull = plane[ConvexHull(plane).vertices]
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

    def to_json(self, columns=PLANE) -> dict:
        return {"box_min": self.box_min.tolist(), "box_max": self.box_max.tolist(),
                "hull": self.hull.tolist(), "inputs": list(columns)}

    @property
    def dimensions(self) -> int:
        """d, the number of input columns the box covers."""
        return int(np.size(self.box_min))

    def contains_inputs(self, x: np.ndarray, tolerance: float = 1e-12) -> np.ndarray:
        """Bool [m] for network inputs x [m, d]: (η, f) in the hull (:meth:`contains`) and
        every other column in [box_min, box_max] (edges included)."""
        x = np.asarray(x, dtype=float).reshape(-1, self.dimensions)
        inside = self.contains(x[:, :2], tolerance)
        if x.shape[1] > 2:
            lo, hi = self.box_min[2:], self.box_max[2:]
            inside &= np.all((x[:, 2:] >= lo) & (x[:, 2:] <= hi), axis=1)
        return inside

    def clamped(self, x: np.ndarray) -> np.ndarray:
        """Network inputs x [m, d] moved into the region: (η, f) projected onto the hull
        (:meth:`project`), every other column clipped to the box; inside points unchanged."""
        x = np.asarray(x, dtype=float).reshape(-1, self.dimensions)
        out = np.empty_like(x)
        out[:, :2] = self.project(x[:, :2])
        if x.shape[1] > 2:
            out[:, 2:] = np.clip(x[:, 2:], self.box_min[2:], self.box_max[2:])
        return out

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
    """Points a loader evaluates [m, d]: (η, f) at the hull's vertices and ``interior``
    points on the segments from the centroid to them (deterministic); for a region of more
    columns, each of those at the quarter, middle and three quarters of every other
    column's box (3^(d−2) rows per (η, f) point)."""
    hull = region.hull
    centre = hull.mean(axis=0)
    picks = hull[np.linspace(0, len(hull) - 1, min(interior, len(hull))).astype(int)]
    plane = np.vstack([hull, 0.5 * (picks + centre), centre[None]])
    d = region.dimensions
    if d <= 2:
        return plane
    low, high = np.asarray(region.box_min[2:], float), np.asarray(region.box_max[2:], float)
    levels = np.array(np.meshgrid(*[[0.25, 0.5, 0.75]] * (d - 2), indexing="ij"))
    other = low + levels.reshape(d - 2, -1).T * (high - low)
    return np.hstack([np.repeat(plane, other.shape[0], axis=0),
                      np.tile(other, (plane.shape[0], 1))])


def card_digest(card: dict) -> str:
    """sha256 of the card's canonical JSON without its own ``card_sha256`` field."""
    body = {k: v for k, v in card.items() if k != "card_sha256"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def card_columns(card: dict) -> list:
    """The network's input columns as the card names them (``inputs.columns``; a card
    without them: η, f)."""
    inputs = card.get("inputs")
    columns = inputs.get("columns") if isinstance(inputs, dict) else None
    return list(PLANE) if columns is None else columns


def write_card(model_path: Path, card: dict) -> Path:
    """Write ``<model>.card.json`` with the model file's sha256 and the card's digest; its
    version is :data:`CARD_VERSION` for an (η, f) model, :data:`STATE_CARD_VERSION` for one
    with more input columns."""
    model_path = Path(model_path)
    version = CARD_VERSION if card_columns(card) == list(PLANE) else STATE_CARD_VERSION
    card = {**card, "card_version": version, "file": model_path.name,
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


_Row = list[float]  # one value per input column (checked against the columns' count)


class _Inputs(_Part):
    name: str = Field(min_length=1, max_length=256)
    columns: list[str] = Field(list(PLANE), min_length=2, max_length=len(COLUMNS))


class _Validity(_Part):
    box_min: _Row = Field(min_length=2, max_length=len(COLUMNS))
    box_max: _Row = Field(min_length=2, max_length=len(COLUMNS))
    hull: list[_Point] = Field(max_length=10_000)


class _Tolerance(_Part):
    rtol: float = Field(ge=0, le=1e-2)
    atol: float = Field(ge=0, le=1e-2)


class _Probes(_Part):
    points: list[_Row] = Field(max_length=10_000)
    outputs: list[_Point] = Field(max_length=10_000)
    tolerance: _Tolerance


class _Uncertainty(_Part):
    output: str = Field(min_length=1, max_length=256)


class ServingCard(_Part):
    """The fields of a card that serving reads, typed (finite numbers, one value per input
    column in the box and the probes, (η, f) pairs in the hull)."""

    sha256: str = Field(pattern=HEX64)
    card_sha256: str = Field(pattern=HEX64)
    inputs: _Inputs
    validity: _Validity
    probes: _Probes
    uncertainty: _Uncertainty | None = None


def check_card(card: dict, where: str = "card") -> ServingCard:
    """The card's serving fields, typed; :class:`ModelFileError` naming the first bad fields
    (``validity.box_min: List should have at least 2 items …``), an input column it does not
    know (:data:`COLUMNS`), or a box or probe of another length than the columns."""
    try:  # JSON mode: strict types as written in the file (arrays for pairs)
        typed = ServingCard.model_validate_json(json.dumps(card))
    except ValidationError as err:
        parts = []
        for e in err.errors(include_url=False, include_input=False)[:3]:
            field = ".".join(str(p) for p in e["loc"]) or "(card)"
            parts.append(f"{field}: {e['msg']}")
        raise ModelFileError(f"{where}: the card's " + "; ".join(parts)) from None
    columns = typed.inputs.columns
    unknown = [c for c in columns if c not in COLUMNS]
    if unknown:
        raise ModelFileError(f"{where}: the card's inputs.columns names {unknown}, which the "
                             f"service does not know (it knows {list(COLUMNS)})")
    if columns[:2] != list(PLANE) or len(set(columns)) != len(columns):
        raise ModelFileError(f"{where}: the card's inputs.columns must start with "
                             f"{list(PLANE)} (the hull's) and name each column once, got "
                             f"{columns}")
    d = len(columns)
    v = typed.validity
    for name, row in (("validity.box_min", v.box_min), ("validity.box_max", v.box_max)):
        if len(row) != d:
            raise ModelFileError(f"{where}: the card's {name} has {len(row)} values for the "
                                 f"{d} input columns {columns}")
    lengths = {len(p) for p in typed.probes.points}
    if lengths - {d}:
        raise ModelFileError(f"{where}: the card's probes.points have {sorted(lengths)} "
                             f"values each, not one per input column ({d}: {columns})")
    if not all(lo < hi for lo, hi in zip(v.box_min, v.box_max)):
        raise ModelFileError(f"{where}: the card's validity.box_min must be below box_max "
                             f"(got {list(v.box_min)} and {list(v.box_max)})")
    return typed
