"""Request and response bodies of ``POST /v1/conductivity``, JSON and binary.

JSON (``application/json``), columnar::

    {"porosity": [η, ...],                       # (0, 1)
     "fabric": [f, ...]                          # f = Fxx − Fyy; or instead the full tensor:
     "fabric_xx": [...], "fabric_yy": [...], "fabric_xy": [...],
     "conductivity": k or [k, ...],              # material k, W/(m·K), > 0
     "stress": [[σxx, σyy, σxy], ...],           # optional: Pa, compression positive, in the
                                                 # fabric's axes; or the three stress_* columns
     "coordination": [z, ...],                   # optional: contacts per disk, ≥ 0
     "outside": "clamp" | "reject" | "extrapolate"}      # optional, default clamp

answer ``{"kxx": [...], "kyy": [...], "kxy": [...], "inside": [bool, ...], "model_sha256": ...}``
with K in W/(m·K), and from a model with an uncertainty output ``"k_sd": [[σ(Kxx), σ(Kyy),
σ(Kxy)], ...]`` (W/(m·K)). A model whose inputs derive from the stress needs ``stress``
(else 422 naming it), one of the coordination z = 2 n_c / n_d needs ``coordination``; a
model without such a column checks what is sent and does not use it.

Binary (``application/x-grainheat-columns``; layout in ``contracts/wire.py``): the body is
the columns one after the other, each ``n`` little-endian float64 values; headers
``X-Grainheat-Items: n`` and ``X-Grainheat-Columns``: a comma-separated subset in that order of
``porosity, fabric`` or ``porosity, fabric_xx, fabric_yy, fabric_xy``, then optionally
``stress_xx, stress_yy, stress_xy``, then optionally ``coordination``, then ``conductivity``
(n values, or 1 for the whole batch); ``X-Grainheat-Outside`` optional. The answer has the
same content type, columns ``kxx, kyy, kxy`` (float64) then ``inside`` (n bytes, 0/1), then
``kxx_sd, kyy_sd, kxy_sd`` (float64) from a model with an uncertainty output, and echoes the
headers.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..contracts.wire import (
    COORDINATION,
    DEFAULT_MODE,
    FABRIC_TOLERANCE,
    K_MAX,
    K_MIN,
    MODES,
    REQUEST_LAYOUTS,
    STRESS,
    Outside,
    coordination_problem,
    stress_problem,
)
from .kernels import within

OUTSIDE_DOC = ("what to do with items outside the validity region: clamp (the default: project "
               "(η, f) onto the region and answer there), reject (422 naming the items) or "
               "extrapolate (answer at the point itself; 422 where the network leaves the "
               "physical range). Every answer is symmetric positive definite.")


class ConductivityRequest(BaseModel):
    """The JSON body: columns of equal length (strict: numbers only, finite)."""

    model_config = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False)
    porosity: list[float] = Field(description="η in (0, 1)")
    fabric: list[float] | None = Field(None, description="f = Fxx − Fyy in [−1, 1] (or the "
                                                         "three fabric_* columns)")
    fabric_xx: list[float] | None = Field(None, description="the fabric tensor F of contact "
                                                            "normals: positive semidefinite, "
                                                            "Fxx + Fyy = 1")
    fabric_yy: list[float] | None = None
    fabric_xy: list[float] | None = None
    conductivity: float | list[float] = Field(description=f"material k, W/(m·K), in "
                                                          f"[{K_MIN:g}, {K_MAX:g}]: one for "
                                                          "the batch or one per item")
    stress: list[tuple[float, float, float]] | None = Field(
        None, description="the Love–Weber stress (σxx, σyy, σxy) per item, Pa, compression "
                          "positive, in the fabric's axes; mean stress (σxx + σyy)/2 > 0. "
                          "Needed by a model whose inputs derive from it (GET /readyz: "
                          "request_fields), checked and not used by one of (η, f); or the "
                          "three stress_* columns")
    stress_xx: list[float] | None = Field(None, description="σxx per item, Pa (with "
                                                            "stress_yy, stress_xy)")
    stress_yy: list[float] | None = None
    stress_xy: list[float] | None = None
    coordination: list[float] | None = Field(
        None, description="the coordination z = 2 n_c / n_d of the item's region (contacts "
                          "per disk, ≥ 0), one per item. Needed by a model with a "
                          "coordination column (GET /readyz: request_fields), checked and "
                          "not used by one without")
    outside: Outside = Field("clamp", description=OUTSIDE_DOC)  # DEFAULT_MODE


class ConductivityResponse(BaseModel):
    """The JSON answer: K = k·K̃ per item, W/(m·K)."""

    kxx: list[float]
    kyy: list[float]
    kxy: list[float]
    inside: list[bool] = Field(description="the item's inputs lie in the validity region: "
                                           "(η, f) in its hull and, for a model of more "
                                           "columns, each other column in its box")
    model_sha256: str
    k_sd: list[tuple[float, float, float]] | None = Field(
        None, description="σ of (Kxx, Kyy, Kxy) per item, W/(m·K): only from a model with "
                          "an uncertainty output (the ensemble's spread and a residual term, "
                          "rotated with K)")


class InputError(ValueError):
    """Bad input: the message says what and where (a 4xx)."""

    def __init__(self, message: str, status: int = 422):
        super().__init__(message)
        self.status = status


@dataclass(frozen=True)
class Batch:
    porosity: np.ndarray  # [n]
    fabric: np.ndarray  # [n] (f) or [n, 3] (Fxx, Fyy, Fxy)
    conductivity: np.ndarray  # [n], or [1] for the whole batch
    outside: str
    stress: np.ndarray | None = None  # [n, 3] (σxx, σyy, σxy), Pa
    coordination: np.ndarray | None = None  # [n] z, contacts per disk


def _column(name: str, values, n: int | None, low: float = -np.inf, high: float = np.inf,
            what: str = "") -> np.ndarray:
    """``values`` as a flat float64 array of ``n`` finite values in (low, high)."""
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name}: must be a list of numbers") from None
    if arr.ndim != 1:
        raise InputError(f"{name}: must be a flat list of numbers")
    if n is not None and arr.size != n:
        raise InputError(f"{name}: {arr.size} values, but porosity has {n}")
    if not within(arr, low, high):  # one pass; the message is worked out only on failure
        bad = np.nonzero(~np.isfinite(arr))[0]
        if bad.size:
            raise InputError(f"{name}: not finite (NaN or ±inf) at items {bad[:20].tolist()}")
        bad = np.nonzero((arr <= low) | (arr >= high))[0]
        raise InputError(f"{name}: must be {what}; not at items {bad[:20].tolist()}")
    return arr


def validate(porosity, fabric, fabric_tensor, conductivity, outside, max_items: int,
             stress=None, coordination=None) -> Batch:
    """Check a batch and build it; every problem is an :class:`InputError`. ``stress``: rows
    [n][3] or the three columns (a tuple of them), or None; ``coordination``: [n] or None."""
    if outside not in MODES:
        raise InputError(f"outside: must be one of {list(MODES)}, got {outside!r}")
    eta = _column("porosity", porosity, None, 0.0, 1.0, "in (0, 1)")
    n = eta.size
    if n == 0:
        raise InputError("porosity: the batch is empty")
    if n > max_items:
        raise InputError(f"the batch has {n} items, above the limit of {max_items}", 413)
    if (fabric is None) == (fabric_tensor is None):
        raise InputError("give either fabric (f) or fabric_xx, fabric_yy, fabric_xy")
    if fabric is not None:
        fab = _column("fabric", fabric, n, *_CLOSED_F, _F_RANGE)
    else:
        fab = np.column_stack([_column(name, col, n) for name, col in
                               zip(("fabric_xx", "fabric_yy", "fabric_xy"), fabric_tensor)])
        _check_fabric_tensor(fab)
    one = np.ndim(conductivity) == 0
    k = _column("conductivity", [conductivity] if one else conductivity, None if one else n,
                *_CLOSED_K, _K_RANGE)
    return Batch(eta, fab, k, outside, None if stress is None else _stress(stress, n),
                 None if coordination is None else _coordination(coordination, n))


def _stress(stress, n: int) -> np.ndarray:
    """Stress rows [n, 3] from rows or from the tuple of its three columns; finite, p > 0."""
    if isinstance(stress, tuple):
        rows = np.column_stack([_column(name, col, n) for name, col in zip(STRESS, stress)])
    else:
        try:
            rows = np.asarray(stress, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError("stress: must be rows [σxx, σyy, σxy] of numbers") from None
        if rows.ndim != 2 or rows.shape[1] != 3:
            raise InputError(f"stress: must be one row [σxx, σyy, σxy] per item, got shape "
                             f"{list(rows.shape)}")
        if rows.shape[0] != n:
            raise InputError(f"stress: {rows.shape[0]} rows, but porosity has {n}")
    problem = stress_problem(rows)
    if problem:
        raise InputError(problem)
    return rows


def _coordination(values, n: int) -> np.ndarray:
    """z [n], finite and ≥ 0."""
    z = _column("coordination", values, n)  # the count and finiteness
    problem = coordination_problem(z)
    if problem:
        raise InputError(problem)
    return z


# closed ranges as the open ones :func:`_column` tests (Python floats: numba's dispatch on a
# numpy scalar is several µs slower, on every request)
_CLOSED_F = (float(np.nextafter(-1.0, -np.inf)), float(np.nextafter(1.0, np.inf)))
_CLOSED_K = (float(np.nextafter(K_MIN, 0.0)), float(np.nextafter(K_MAX, np.inf)))
_F_RANGE = "in [−1, 1] (f = Fxx − Fyy of a fabric of trace 1)"
_K_RANGE = f"in [{K_MIN:g}, {K_MAX:g}] W/(m·K)"


def _check_fabric_tensor(fab: np.ndarray) -> None:
    """F = (Fxx, Fyy, Fxy) rows must be fabrics of contact normals: trace 1 and positive
    semidefinite, to :data:`FABRIC_TOLERANCE` (a negative-definite or absurd tensor would
    otherwise be read through its deviator alone and answered as if it were one)."""
    trace = fab[:, 0] + fab[:, 1]
    det = fab[:, 0] * fab[:, 1] - fab[:, 2] * fab[:, 2]
    bad = np.nonzero(~(np.abs(trace - 1.0) <= FABRIC_TOLERANCE))[0]
    if bad.size:
        raise InputError(f"fabric_xx + fabric_yy: must be 1 (a fabric of contact normals, "
                         f"to {FABRIC_TOLERANCE:g}); not at items {bad[:20].tolist()}")
    bad = np.nonzero(~((fab[:, 0] >= -FABRIC_TOLERANCE) & (fab[:, 1] >= -FABRIC_TOLERANCE)
                       & (det >= -FABRIC_TOLERANCE)))[0]
    if bad.size:
        raise InputError(f"fabric: must be positive semidefinite (fabric_xx, fabric_yy ≥ 0, "
                         f"fabric_xx·fabric_yy ≥ fabric_xy²); not at items {bad[:20].tolist()}")


def most_commas(max_items: int) -> int:
    """The most commas a JSON body of ``max_items`` items can hold (at most six columns of
    n − 1 commas each, the stress's 3n − 1, and the commas between the keys): more and the
    batch is over the limit, which the route tells from the raw bytes as they arrive, before
    any parsing."""
    return 9 * max_items + 9


def parse_json(body: bytes | bytearray, max_items: int) -> Batch:
    """Parse and check a JSON body (the route has already held it to
    :func:`most_commas`)."""
    try:
        request = ConductivityRequest.model_validate_json(body)
    except ValidationError as err:
        raise InputError(*describe(err)) from None
    tensor_keys = ("fabric_xx", "fabric_yy", "fabric_xy")
    present = [key for key in tensor_keys if getattr(request, key) is not None]
    if present and len(present) != 3:
        raise InputError(f"the full fabric needs all of {list(tensor_keys)}, got {present}")
    tensor = [getattr(request, key) for key in tensor_keys] if present else None
    columns = [key for key in STRESS if getattr(request, key) is not None]
    if columns and (len(columns) != 3 or request.stress is not None):
        raise InputError(f"the stress is either 'stress' (rows) or all of {list(STRESS)}, got "
                         f"{(['stress'] if request.stress is not None else []) + columns}")
    stress = tuple(getattr(request, key) for key in STRESS) if columns else request.stress
    return validate(request.porosity, request.fabric, tensor, request.conductivity,
                    request.outside, max_items, stress, request.coordination)


def describe(err: ValidationError) -> tuple[str, int]:
    """(message naming the fields, status) for a pydantic error: 400 for malformed JSON."""
    errors = err.errors(include_url=False, include_input=False)
    if any(e["type"] == "json_invalid" for e in errors):
        return f"malformed JSON: {errors[0]['msg']}", 400
    if any(e["type"] == "model_type" for e in errors):
        return "the body must be a JSON object", 422
    parts = []
    for e in errors[:5]:
        where = ".".join(str(p) for p in e["loc"]) or "body"
        parts.append(f"{where}: {e['msg']}")
    more = f" (and {len(errors) - 5} more)" if len(errors) > 5 else ""
    return "; ".join(parts) + more, 422


def parse_binary(body: bytes, headers, max_items: int) -> Batch:
    try:
        n = int(headers.get("x-grainheat-items", ""))
    except ValueError:
        raise InputError("X-Grainheat-Items: missing or not an integer", 400) from None
    if n < 1:
        raise InputError("X-Grainheat-Items: the batch is empty")
    if n > max_items:
        raise InputError(f"the batch has {n} items, above the limit of {max_items}", 413)
    columns = [c.strip() for c in headers.get("x-grainheat-columns", "").split(",") if c.strip()]
    layouts = [list(layout) for layout in REQUEST_LAYOUTS]
    if columns not in layouts:
        raise InputError(f"X-Grainheat-Columns: must be {' or '.join(map(','.join, layouts))}, "
                         f"got {','.join(columns) or 'nothing'}", 400)
    sizes = len(columns) - 1
    values = len(body) // 8
    if len(body) % 8 or values not in (sizes * n + n, sizes * n + 1):
        raise InputError(f"the body has {len(body)} bytes; columns {columns} of {n} items need "
                         f"{8 * (sizes * n + n)} (or {8 * (sizes * n + 1)} with one "
                         "conductivity for the batch)", 400)
    data = np.frombuffer(body, dtype="<f8")
    cols = {name: data[i * n:(i + 1) * n] for i, name in enumerate(columns[:-1])}
    k = data[sizes * n:]
    k = k[0] if k.size == 1 else k  # one conductivity for the whole batch
    tensor = ([cols["fabric_xx"], cols["fabric_yy"], cols["fabric_xy"]]
              if "fabric_xx" in cols else None)
    stress = tuple(cols[name] for name in STRESS) if STRESS[0] in cols else None
    return validate(cols["porosity"], cols.get("fabric"), tensor, k,
                    headers.get("x-grainheat-outside", DEFAULT_MODE), max_items, stress,
                    cols.get(COORDINATION))
