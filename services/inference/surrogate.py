"""The surrogate at inference time: an onnxruntime session checked against its card, and the
map from microstructure to K (docs/method.md §0, §4). Torch-free.

* Scalar fabric f: the network is evaluated at (η, f) and gives (K̃xx, K̃yy), K̃xy = 0.
* Full fabric tensor (Fxx, Fyy, Fxy): evaluated in the fabric's principal frame, at
  f = λ1 − λ2 ≥ 0, and the diagonal answer is rotated back, K̃ = R diag(K̃1, K̃2) Rᵀ, so a
  rotated microstructure gets the rotated tensor (with a non-zero K̃xy).
* Outside the validity region (the convex hull of the training (η, f)): ``clamp`` (the
  default: project onto the region, answer and flag), ``reject``
  (:class:`OutsideValidityError` naming the items) or ``extrapolate`` (answer at the point
  itself and flag, refused with :class:`NonPhysicalError` where the network leaves the
  physical range).

No policy returns a tensor that is not symmetric positive definite: the principal values
K̃1, K̃2 must be > 0. A model is refused at load (:class:`ModelFileError`, the holder keeps
the old one; no other exception leaves the constructor, whatever the files hold) unless its
card is intact and typed (:func:`..contracts.card.check_card`), its input is the card's and
a free batch of (η, f) pairs, its validity region is a proper polygon, it reproduces the
card's probe answers, and :func:`.network.prove_positive` shows every output above a float32
margin over the whole region (a bound per cell, so a narrow negative pocket between sample
points is found). So ``clamp`` and ``extrapolate`` inside can only give positive answers; if
the network answers K̃ ≤ 0 there all the same, :class:`UnprovenAnswerError` withholds it.
"""
from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import onnxruntime as ort

from ..contracts.card import ModelFileError, ValidityRegion, card_path, check_card, load_card
from ..contracts.wire import DEFAULT_MODE, MODES
from .kernels import pack_inputs, scale_diagonal
from .network import NetworkError, Proof, prove_positive, read_chain

log = logging.getLogger(__name__)


class OutsideValidityError(ValueError):
    """Some items lie outside the model's validity region and the caller asked to reject."""

    def __init__(self, items: np.ndarray):
        self.items = items
        super().__init__(f"{items.size} items outside the validity region: {_shown(items)}")


class NonPhysicalError(ValueError):
    """The network answers a non-positive principal conductivity at some items (only when
    extrapolating far from its data)."""

    def __init__(self, items: np.ndarray):
        self.items = items
        super().__init__(f"the network leaves the physical range (a principal K̃ ≤ 0) at "
                         f"{items.size} items outside its validity region: {_shown(items)}; "
                         "ask for outside=clamp or reject")


class UnprovenAnswerError(RuntimeError):
    """The network answered K̃ ≤ 0 (or NaN) at items inside its region, or clamped onto it,
    where the load-time proof says it cannot: the answer is withheld (the service answers
    503 naming the items, counts them and reports the model degraded on /readyz)."""

    def __init__(self, items: np.ndarray, sha256: str):
        self.items = items
        super().__init__(f"the served model ({sha256[:12]}…) answered a principal K̃ ≤ 0 at "
                         f"{items.size} items inside its validity region (or clamped onto it), "
                         f"which its load-time proof excludes: {_shown(items)}; the answer is "
                         "withheld and the operator alerted")


def _shown(items: np.ndarray) -> str:
    more = f" (and {items.size - 20} more)" if items.size > 20 else ""
    return f"{items[:20].tolist()}{more}"


class Surrogate:
    """A loaded, verified model: ``Surrogate(path)`` refuses a file that fails its card."""

    def __init__(self, path: Path, threads: int = 1):
        self.path = Path(path)
        self.faults = 0  # answers withheld because the network left the physical range inside
        try:
            self._load(threads)
        except ModelFileError:
            raise
        except Exception as err:  # whatever a file can provoke is a refusal, never a crash
            log.error("%s: unexpected error while loading; refused", self.path, exc_info=True)
            raise ModelFileError(f"{self.path}: cannot be loaded ({type(err).__name__}: "
                                 f"{err})") from None

    def _load(self, threads: int) -> None:
        self.card = load_card(self.path)
        typed = check_card(self.card, str(card_path(self.path)))
        self.region = ValidityRegion.from_card(self.card)
        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        try:
            self.session = ort.InferenceSession(str(self.path), options,
                                                providers=["CPUExecutionProvider"])
        except Exception as err:  # onnxruntime raises its own types for a bad graph
            raise ModelFileError(f"{self.path}: onnxruntime cannot load it ({err})") from None
        self.input = typed.inputs.name
        self._check_signature()
        self._check_probes()
        self.proof = self._prove_positive_over_region()
        self._normal, self._offset = self.region.half_planes()
        points = np.asarray(self.card["probes"]["points"], dtype=np.float64)
        self.conductivity(points[:, 0], points[:, 1], 1.0, "extrapolate")  # compile the kernels

    @property
    def sha256(self) -> str:
        return self.card["sha256"]

    @property
    def card_sha256(self) -> str:
        return self.card["card_sha256"]

    def dimensionless(self, porosity: np.ndarray, f: np.ndarray) -> np.ndarray:
        """(K̃xx, K̃yy) at (η, f), [m, 2]: the network as trained."""
        x = np.empty((np.size(porosity), 2), np.float32)
        x[:, 0], x[:, 1] = porosity, f
        return self._run(x)

    def _run(self, x: np.ndarray) -> np.ndarray:
        if x.shape[0] == 0:
            return np.zeros((0, 2))
        return self.session.run(None, {self.input: x})[0].astype(np.float64)

    def conductivity(self, porosity, fabric, k, mode: str = DEFAULT_MODE):
        """K = k·K̃ as (Kxx, Kyy, Kxy), W/(m·K), [m, 3], and the inside flags [m].

        ``fabric`` is f [m] or (Fxx, Fyy, Fxy) [m, 3]; ``k`` the material conductivity,
        W/(m·K), [m] or scalar. Raises :class:`OutsideValidityError` (``reject``) or
        :class:`NonPhysicalError` (``extrapolate`` into K̃ ≤ 0).
        """
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        porosity = np.ascontiguousarray(porosity, dtype=np.float64).ravel()
        fabric = np.asarray(fabric, dtype=np.float64)
        k = np.ascontiguousarray(k, dtype=np.float64).reshape(-1)
        n = porosity.size
        full = fabric.ndim == 2
        if full:
            f, angle = principal_frame(fabric)
        else:
            f = np.ascontiguousarray(fabric).ravel()
        if f.size != n or k.size not in (1, n):  # the kernels index without bounds checks
            raise ValueError(f"{n} porosities need as many fabrics and 1 or {n} "
                             f"conductivities, got {f.size} and {k.size}")
        if n == 0:
            return np.zeros((0, 3)), np.zeros(0, dtype=bool)
        x = np.empty((n, 2), np.float32)
        inside = np.empty(n, dtype=np.bool_)
        outside = pack_inputs(porosity, f, self._normal, self._offset, x, inside)
        if outside and mode == "reject":
            raise OutsideValidityError(np.nonzero(~inside)[0])
        if outside and mode == "clamp":
            x = self.region.project(np.column_stack([porosity, f])).astype(np.float32)
        kt = self.session.run(None, {self.input: x})[0]  # float32 [n, 2]
        out = np.empty((3, n))  # column after column: the binary answer's layout, no copy
        if full:
            c, s = np.cos(angle), np.sin(angle)
            k1, k2 = kt[:, 0].astype(np.float64), kt[:, 1].astype(np.float64)
            out[0] = c * c * k1 + s * s * k2
            out[1] = s * s * k1 + c * c * k2
            out[2] = c * s * (k1 - k2)
            out *= k if k.size > 1 else k[0]
            lowest = float(kt.min()) if np.all(np.isfinite(kt)) else -np.inf
        else:
            lowest = scale_diagonal(kt, k, out)
        if not lowest > 0:
            bad = np.nonzero(~np.all(kt > 0, axis=1))[0]
            if mode == "extrapolate" and not np.any(inside[bad]):
                raise NonPhysicalError(bad)
            self.faults += 1
            raise UnprovenAnswerError(bad, self.sha256)
        return out.T, inside

    # ------------------------------------------------------------------ load checks
    def _check_probes(self) -> None:
        probes = self.card["probes"]  # typed by check_card: (η, f) pairs, finite tolerances
        points = np.asarray(probes["points"], dtype=np.float64).reshape(-1, 2)
        expected = np.asarray(probes["outputs"], dtype=np.float64).reshape(-1, 2)
        rtol, atol = float(probes["tolerance"]["rtol"]), float(probes["tolerance"]["atol"])
        if points.ndim != 2 or points.shape[1] != 2 or expected.shape != points.shape \
                or points.shape[0] < 3:
            raise ModelFileError(f"{self.path}: the card's probes need ≥ 3 (η, f) points and "
                                 "as many (K̃xx, K̃yy) answers")
        try:
            got = self._run(points.astype(np.float32))
        except Exception as err:
            raise ModelFileError(f"{self.path}: evaluating the probes failed ({err})") from None
        if got.shape != expected.shape or not np.all(np.isfinite(got)):
            raise ModelFileError(f"{self.path}: the model's answers at the probes are not "
                                 f"finite (K̃, 2 columns); got shape {got.shape}")
        if not np.allclose(got, expected, rtol=rtol, atol=atol):
            worst = float(np.max(np.abs(got - expected)))
            raise ModelFileError(f"{self.path}: the model disagrees with its card's probes "
                                 f"(by up to {worst:.3g}): the file is not the card's model")
        if not got.min() > 0:
            raise ModelFileError(f"{self.path}: the model answers K̃ ≤ 0 at its own probes")

    def _check_signature(self) -> None:
        """One float input [batch, 2] named as the card says, one output [batch, 2]; the
        batch dimension must be free (a fixed one fails on every other batch size)."""
        inputs, outputs = self.session.get_inputs(), self.session.get_outputs()
        names = [i.name for i in inputs]
        if self.input not in names:
            raise ModelFileError(f"{self.path}: the card's input name {self.input!r} is not "
                                 f"the model's ({names})")
        if len(inputs) != 1 or len(outputs) < 1:
            raise ModelFileError(f"{self.path}: the model has inputs {names} and "
                                 f"{len(outputs)} outputs; one input and one output expected")
        for what, arg in (("input", inputs[0]), ("output", outputs[0])):
            shape = list(arg.shape or [])
            features = shape[1] if len(shape) == 2 else None
            if arg.type != "tensor(float)" or len(shape) != 2 or (
                    isinstance(features, int) and features != 2):
                raise ModelFileError(f"{self.path}: the model's {what} {arg.name!r} is "
                                     f"{arg.type} {shape}; a float tensor [batch, 2] expected")
            if isinstance(shape[0], int):
                raise ModelFileError(f"{self.path}: the model's {what} {arg.name!r} has a "
                                     f"fixed batch size of {shape[0]}; it must be a free "
                                     "dimension (export with a dynamic batch)")

    def _prove_positive_over_region(self) -> Proof:
        """The network read from the file (:mod:`.network`), checked against onnxruntime on
        a grid over the region, and proven positive over the whole region: a lower bound per
        cell, not point samples."""
        try:
            chain = read_chain(self.path, self.input)
        except NetworkError as err:
            raise ModelFileError(f"{self.path}: the load check cannot bound this network: "
                                 f"{err}") from None
        if chain.inputs != 2 or chain.outputs != 2:
            raise ModelFileError(f"{self.path}: the network maps {chain.inputs} inputs to "
                                 f"{chain.outputs} outputs; (η, f) → (K̃xx, K̃yy) expected")
        hull = self.region.hull
        lo, hi = hull.min(axis=0), hull.max(axis=0)
        grid = np.stack(np.meshgrid(np.linspace(lo[0], hi[0], 41),
                                    np.linspace(lo[1], hi[1], 41)), -1).reshape(-1, 2)
        edges = (hull[:, None] + np.linspace(0, 1, 9)[None, :, None]
                 * (np.roll(hull, -1, axis=0) - hull)[:, None]).reshape(-1, 2)
        points = np.vstack([grid[self.region.contains(grid)], edges]).astype(np.float32)
        ours, theirs = chain(points.astype(np.float64)), self._run(points)
        worst = float(np.max(np.abs(ours - theirs)))
        if not worst <= 1e-4 * float(chain.scale().max()):
            raise ModelFileError(f"{self.path}: the network as read from the file differs "
                                 f"from onnxruntime's by {worst:.3g}; refused (the load check "
                                 "bounds what it reads)")
        normal, offset = self.region.half_planes(0.0)
        try:
            return prove_positive(chain, normal, offset, lo, hi)
        except NetworkError as err:
            raise ModelFileError(f"{self.path}: refused: {err}") from None


def principal_frame(fabric: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """f = λ1 − λ2 ≥ 0 and the angle θ of the major axis for (Fxx, Fyy, Fxy) rows."""
    fxx, fyy, fxy = fabric[:, 0], fabric[:, 1], fabric[:, 2]
    half = 0.5 * (fxx - fyy)
    radius = np.hypot(half, fxy)
    return 2.0 * radius, 0.5 * np.arctan2(fxy, half)
