"""The surrogate at inference time: an onnxruntime session checked against its card, and the
map from microstructure to K (docs/method.md §0, §4). Torch-free.

* Scalar fabric f: the network is evaluated at (η, f) and gives (K̃xx, K̃yy), K̃xy = 0.
* Full fabric tensor (Fxx, Fyy, Fxy): evaluated in the fabric's principal frame, at
  f = λ1 − λ2 ≥ 0, and the diagonal answer is rotated back, K̃ = R diag(K̃1, K̃2) Rᵀ, so a
  rotated microstructure gets the rotated tensor (with a non-zero K̃xy).
* A model whose card names more input columns than (η, f) (issue 21: the stress
  anisotropy s and the log mean stress ln p, :data:`..contracts.card.COLUMNS`) needs the
  stress (σxx, σyy, σxy) per item, in Pa, in the fabric's axes: s = (σ'xx − σ'yy)/(σ'xx +
  σ'yy) of the stress rotated into the fabric's principal frame (the rotation of K; for an
  exactly isotropic fabric tensor, whose frame is any, the stress's own principal frame)
  and p = (σxx + σyy)/2 > 0. Without it :class:`MissingInputError`. A model with the
  ``coordination`` column needs z = 2 n_c / n_d per item (contacts per disk, finite, ≥ 0),
  taken as it is (a count: no frame); without it :class:`MissingInputError` too.
* A model with an uncertainty output (card ``uncertainty.output``) also gives σ of
  (K̃xx, K̃yy); :meth:`Surrogate.evaluate` returns σ of (Kxx, Kyy, Kxy) = k·σ rotated with K,
  Var Kxx = c⁴σ1² + s⁴σ2², Var Kyy = s⁴σ1² + c⁴σ2², Var Kxy = c²s²(σ1² + σ2²) (the two taken
  as independent).
* Outside the validity region (the convex hull of the training (η, f), times the box of
  any other column): ``clamp`` (the default: project (η, f) onto the hull and clip the other
  columns to the box, answer and flag), ``reject``
  (:class:`OutsideValidityError` naming the items) or ``extrapolate`` (answer at the point
  itself and flag, refused with :class:`NonPhysicalError` where the network leaves the
  physical range).

No policy returns a tensor that is not symmetric positive definite: the principal values
K̃1, K̃2 must be > 0. A model is refused at load (:class:`ModelFileError`, the holder keeps
the old one; no other exception leaves the constructor, whatever the files hold) unless its
card is intact and typed (:func:`..contracts.card.check_card`: known columns only), its
input is the card's and a free batch of rows of its d columns, its validity region is a
proper polygon, it reproduces the card's probe answers (and, with the uncertainty output, a
finite σ ≥ 0 there and over the check grid), and :func:`.network.prove_positive` shows
every output above a float32 margin over the whole region, the (η, f) hull times the box of
the other columns (a bound per cell, so a narrow negative pocket between sample points is
found). So ``clamp`` and ``extrapolate`` inside can only give positive answers; if
the network answers K̃ ≤ 0 there all the same, :class:`UnprovenAnswerError` withholds it.
"""
from __future__ import annotations

import logging
from pathlib import Path
from typing import NamedTuple

import numpy as np
import onnxruntime as ort

from ..contracts.card import (
    COLUMNS,
    COORDINATION_COLUMN,
    STRESS_COLUMNS,
    ModelFileError,
    ValidityRegion,
    card_path,
    check_card,
    load_card,
)
from ..contracts.wire import DEFAULT_MODE, MODES, coordination_problem, stress_problem
from .kernels import pack_inputs, pack_state, scale_diagonal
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


class MissingInputError(ValueError):
    """The model needs an input the request does not give (the stress or the coordination,
    issue 21); ``field`` names it (``stress`` or ``coordination``)."""

    def __init__(self, message: str, field: str = "stress"):
        super().__init__(message)
        self.field = field


class Evaluation(NamedTuple):
    """What :meth:`Surrogate.evaluate` answers for n items (a named tuple: made on every
    request, cheaper than a dataclass)."""

    tensor: np.ndarray  # [n, 3] (Kxx, Kyy, Kxy), W/(m·K)
    inside: np.ndarray  # [n] bool: every input column in the validity region
    sd: np.ndarray | None  # [n, 3] σ of (Kxx, Kyy, Kxy), W/(m·K); None without the output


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
        self.columns = tuple(typed.inputs.columns)
        self._needs_stress = any(c in STRESS_COLUMNS for c in self.columns)
        self._needs_coordination = COORDINATION_COLUMN in self.columns
        self.uncertainty = typed.uncertainty.output if typed.uncertainty is not None else None
        self._check_signature()
        self._output = self.session.get_outputs()[0].name
        self._outputs = [self._output] + ([self.uncertainty] if self.uncertainty else [])
        self._check_probes()
        self.proof = self._prove_positive_over_region()
        self._normal, self._offset = self.region.half_planes()
        self._low = np.ascontiguousarray(self.region.box_min, dtype=np.float64)
        self._high = np.ascontiguousarray(self.region.box_max, dtype=np.float64)
        self._codes = np.array([COLUMNS.index(c) for c in self.columns], dtype=np.int64)
        points = np.asarray(self.card["probes"]["points"], dtype=np.float64)
        self.evaluate(points[:, 0], points[:, 1], 1.0, "extrapolate",  # compile the kernels
                      stress_at(points, self.columns) if self.needs_stress else None,
                      coordination_at(points, self.columns))

    @property
    def sha256(self) -> str:
        return self.card["sha256"]

    @property
    def card_sha256(self) -> str:
        return self.card["card_sha256"]

    @property
    def needs_stress(self) -> bool:
        """Whether the model's inputs derive from the stress (a request must give it)."""
        return self._needs_stress

    @property
    def needs_coordination(self) -> bool:
        """Whether the model has the coordination column (a request must give it)."""
        return self._needs_coordination

    @property
    def request_fields(self) -> list[str]:
        """The request fields this model needs (``fabric``: f or the fabric_* columns)."""
        return ["porosity", "fabric", *(["stress"] if self.needs_stress else []),
                *(["coordination"] if self.needs_coordination else []), "conductivity"]

    def dimensionless(self, porosity: np.ndarray, f: np.ndarray) -> np.ndarray:
        """(K̃xx, K̃yy) at (η, f), [m, 2]: the network as trained (a model of (η, f))."""
        x = np.empty((np.size(porosity), 2), np.float32)
        x[:, 0], x[:, 1] = porosity, f
        return self._run(x)

    def _run(self, x: np.ndarray) -> np.ndarray:
        """(K̃xx, K̃yy) [m, 2] at network inputs x [m, d] (float32)."""
        return self._run_all(x)[0]

    def _run_all(self, x: np.ndarray) -> list[np.ndarray]:
        """[K̃ [m, 2]] and, with the uncertainty output, σ [m, 2], float64."""
        if x.shape[0] == 0:
            return [np.zeros((0, 2)) for _ in range(1 + bool(self.uncertainty))]
        return [v.astype(np.float64) for v in
                self.session.run(self._outputs, {self.input: x})]

    def conductivity(self, porosity, fabric, k, mode: str = DEFAULT_MODE, stress=None,
                     coordination=None):
        """K = k·K̃ as (Kxx, Kyy, Kxy), W/(m·K), [m, 3], and the inside flags [m]
        (:meth:`evaluate`, without σ)."""
        answer = self.evaluate(porosity, fabric, k, mode, stress, coordination)
        return answer.tensor, answer.inside

    def evaluate(self, porosity, fabric, k, mode: str = DEFAULT_MODE,
                 stress=None, coordination=None) -> Evaluation:
        """K = k·K̃, the inside flags and (with the uncertainty output) σ of K.

        ``fabric`` is f [m] or (Fxx, Fyy, Fxy) [m, 3]; ``k`` the material conductivity,
        W/(m·K), [m] or scalar; ``stress`` (σxx, σyy, σxy) [m, 3], Pa, in the fabric's axes
        (needed by a model of the stress, ignored by one of (η, f)); ``coordination`` z [m],
        contacts per disk, ≥ 0 (needed by a model of it, ignored by another). Raises
        :class:`MissingInputError`, :class:`OutsideValidityError` (``reject``) or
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
        if self._needs_stress:
            stress = self._stress(stress, n)
        if self._needs_coordination:
            coordination = self._coordination(coordination, n)
        if n == 0:
            empty = np.zeros((0, 3))
            return Evaluation(empty, np.zeros(0, dtype=bool),
                              empty if self.uncertainty else None)
        x = np.empty((n, len(self.columns)), np.float32)
        inside = np.empty(n, dtype=np.bool_)
        if len(self.columns) == 2:
            outside = pack_inputs(porosity, f, self._normal, self._offset, x, inside)
        else:
            if not self._needs_stress:  # the columns beyond (η, f) are frame-free
                cos2, sin2, stress = _ONE, _ZERO, _NO_STRESS
            elif full:
                # an exactly isotropic fabric has no frame of its own: the stress's then
                iso = f == 0.0
                if np.any(iso):
                    angle = np.where(iso, 0.5 * np.arctan2(stress[:, 2], 0.5 * (
                        stress[:, 0] - stress[:, 1])), angle)
                cos2, sin2 = np.cos(2.0 * angle), np.sin(2.0 * angle)
            else:  # f in the axes: they are the frame
                cos2, sin2 = _ONE, _ZERO
            outside = pack_state(porosity, f, cos2, sin2, stress,
                                 coordination if self._needs_coordination else _ZERO,
                                 self._codes, self._normal, self._offset, self._low,
                                 self._high, x, inside)
        if outside and mode == "reject":
            raise OutsideValidityError(np.nonzero(~inside)[0])
        if outside and mode == "clamp":
            point = x.astype(np.float64)
            point[:, 0], point[:, 1] = porosity, f
            x = self.region.clamped(point).astype(np.float32)
        results = self.session.run(self._outputs, {self.input: x})  # float32 [n, 2] each
        kt = results[0]
        out = np.empty((3, n))  # column after column: the binary answer's layout, no copy
        sd = None
        if full:
            c, s = np.cos(angle), np.sin(angle)
            k1, k2 = kt[:, 0].astype(np.float64), kt[:, 1].astype(np.float64)
            out[0] = c * c * k1 + s * s * k2
            out[1] = s * s * k1 + c * c * k2
            out[2] = c * s * (k1 - k2)
            out *= k if k.size > 1 else k[0]
            lowest = float(kt.min()) if np.all(np.isfinite(kt)) else -np.inf
        else:
            c = s = None
            lowest = scale_diagonal(kt, k, out)
        if self.uncertainty:
            sd = _rotated_sd(results[1], c, s, k)
            if not (np.all(results[1] >= 0) and np.all(np.isfinite(sd))):
                lowest = -np.inf  # a σ < 0 or NaN: as wrong as a K̃ ≤ 0
        if not lowest > 0:
            good = np.all(kt > 0, axis=1)
            if self.uncertainty:  # a σ < 0, NaN or ±inf is as wrong as a K̃ ≤ 0
                good &= np.all(np.isfinite(results[1]) & (results[1] >= 0), axis=1)
            bad = np.nonzero(~good)[0]
            if mode == "extrapolate" and not np.any(inside[bad]):
                raise NonPhysicalError(bad)
            self.faults += 1
            raise UnprovenAnswerError(bad, self.sha256)
        return Evaluation(out.T, inside, None if sd is None else sd.T)

    def _stress(self, stress, n: int) -> np.ndarray:
        """The request's stress as float64 [n, 3], checked; :class:`MissingInputError`
        without one, ValueError naming the problem."""
        if stress is None:
            raise MissingInputError(f"this model needs 'stress' per item (its inputs: "
                                    f"{', '.join(self.columns)})")
        stress = np.ascontiguousarray(stress, dtype=np.float64)
        if stress.shape != (n, 3):
            raise ValueError(f"stress: {n} items need [{n}, 3] (σxx, σyy, σxy), got "
                             f"{list(stress.shape)}")
        problem = stress_problem(stress)
        if problem:
            raise ValueError(problem)
        return stress

    def _coordination(self, coordination, n: int) -> np.ndarray:
        """The request's coordination as float64 [n], checked; :class:`MissingInputError`
        without one, ValueError naming the problem."""
        if coordination is None:
            raise MissingInputError(f"this model needs 'coordination' per item (its inputs: "
                                    f"{', '.join(self.columns)})", "coordination")
        z = np.ascontiguousarray(coordination, dtype=np.float64)
        if z.shape != (n,):
            raise ValueError(f"coordination: {n} items need [{n}] values (contacts per disk), "
                             f"got {list(z.shape)}")
        problem = coordination_problem(z)
        if problem:
            raise ValueError(problem)
        return z

    # ------------------------------------------------------------------ load checks
    def _check_probes(self) -> None:
        probes = self.card["probes"]  # typed by check_card: rows of d, finite tolerances
        d = len(self.columns)
        points = np.asarray(probes["points"], dtype=np.float64).reshape(-1, d)
        expected = np.asarray(probes["outputs"], dtype=np.float64).reshape(-1, 2)
        rtol, atol = float(probes["tolerance"]["rtol"]), float(probes["tolerance"]["atol"])
        if expected.shape[0] != points.shape[0] or points.shape[0] < 3:
            raise ModelFileError(f"{self.path}: the card's probes need ≥ 3 points of its "
                                 f"{d} input columns and as many (K̃xx, K̃yy) answers")
        try:
            answers = self._run_all(points.astype(np.float32))
        except Exception as err:
            raise ModelFileError(f"{self.path}: evaluating the probes failed ({err})") from None
        got = answers[0]
        if self.uncertainty:
            self._check_sd(answers[1], "at its probes")
        if got.shape != expected.shape or not np.all(np.isfinite(got)):
            raise ModelFileError(f"{self.path}: the model's answers at the probes are not "
                                 f"finite (K̃, 2 columns); got shape {got.shape}")
        if not np.allclose(got, expected, rtol=rtol, atol=atol):
            worst = float(np.max(np.abs(got - expected)))
            raise ModelFileError(f"{self.path}: the model disagrees with its card's probes "
                                 f"(by up to {worst:.3g}): the file is not the card's model")
        if not got.min() > 0:
            raise ModelFileError(f"{self.path}: the model answers K̃ ≤ 0 at its own probes")

    def _check_sd(self, sd: np.ndarray, where: str) -> None:
        if sd.shape[1:] != (2,) or not (np.all(np.isfinite(sd)) and np.all(sd >= 0)):
            raise ModelFileError(f"{self.path}: the model's uncertainty output "
                                 f"{self.uncertainty!r} is not a finite σ ≥ 0 of (K̃xx, K̃yy) "
                                 f"{where}")

    def _check_signature(self) -> None:
        """One float input [batch, d] named as the card says (d: the card's columns), one
        output [batch, 2] (K̃), and a second [batch, 2] named as the card's
        ``uncertainty.output`` where the card has one; the batch dimension must be free (a
        fixed one fails on every other batch size)."""
        inputs, outputs = self.session.get_inputs(), self.session.get_outputs()
        names = [i.name for i in inputs]
        if self.input not in names:
            raise ModelFileError(f"{self.path}: the card's input name {self.input!r} is not "
                                 f"the model's ({names})")
        wanted = 2 if self.uncertainty else 1
        if len(inputs) != 1 or len(outputs) != wanted:
            raise ModelFileError(f"{self.path}: the model has inputs {names} and outputs "
                                 f"{[o.name for o in outputs]}; one input and {wanted} "
                                 f"output{'s (K̃ and its σ)' if wanted == 2 else ''} expected "
                                 "(by its card)")
        if self.uncertainty and outputs[1].name != self.uncertainty:
            raise ModelFileError(f"{self.path}: the model's second output is "
                                 f"{outputs[1].name!r}, not the card's uncertainty.output "
                                 f"{self.uncertainty!r}")
        d = len(self.columns)
        for what, arg, width in (("input", inputs[0], d),
                                 *(("output", o, 2) for o in outputs)):
            shape = list(arg.shape or [])
            features = shape[1] if len(shape) == 2 else None
            if arg.type != "tensor(float)" or len(shape) != 2 or (
                    isinstance(features, int) and features != width):
                raise ModelFileError(f"{self.path}: the model's {what} {arg.name!r} is "
                                     f"{arg.type} {shape}; a float tensor [batch, {width}] "
                                     "expected")
            if isinstance(shape[0], int):
                raise ModelFileError(f"{self.path}: the model's {what} {arg.name!r} has a "
                                     f"fixed batch size of {shape[0]}; it must be a free "
                                     "dimension (export with a dynamic batch)")

    def _prove_positive_over_region(self) -> Proof:
        """The network read from the file (:mod:`.network`), checked against onnxruntime on
        a grid over the region, and proven positive over the whole region: a lower bound per
        cell, not point samples."""
        d = len(self.columns)
        try:
            chain = read_chain(self.path, self.input, d)
        except NetworkError as err:
            raise ModelFileError(f"{self.path}: the load check cannot bound this network: "
                                 f"{err}") from None
        if chain.inputs != d or chain.outputs != 2:
            raise ModelFileError(f"{self.path}: the network maps {chain.inputs} inputs to "
                                 f"{chain.outputs} outputs; ({', '.join(self.columns)}) → "
                                 "(K̃xx, K̃yy) expected")
        hull = self.region.hull
        lo, hi = hull.min(axis=0), hull.max(axis=0)
        grid = np.stack(np.meshgrid(np.linspace(lo[0], hi[0], 41),
                                    np.linspace(lo[1], hi[1], 41)), -1).reshape(-1, 2)
        edges = (hull[:, None] + np.linspace(0, 1, 9)[None, :, None]
                 * (np.roll(hull, -1, axis=0) - hull)[:, None]).reshape(-1, 2)
        points = np.vstack([grid[self.region.contains(grid)], edges])
        low, high = self.region.box_min[2:], self.region.box_max[2:]
        if d > 2:  # each (η, f) point at the box's corners and centre of the other columns
            levels = np.array(np.meshgrid(*[[0.0, 0.5, 1.0]] * (d - 2), indexing="ij"))
            other = low + levels.reshape(d - 2, -1).T * (high - low)
            points = np.hstack([np.repeat(points, other.shape[0], axis=0),
                                np.tile(other, (points.shape[0], 1))])
        points = points.astype(np.float32)
        answers = self._run_all(points)
        ours, theirs = chain(points.astype(np.float64)), answers[0]
        if self.uncertainty:
            self._check_sd(answers[1], "over its validity region")
        worst = float(np.max(np.abs(ours - theirs)))
        if not worst <= 1e-4 * float(chain.scale().max()):
            raise ModelFileError(f"{self.path}: the network as read from the file differs "
                                 f"from onnxruntime's by {worst:.3g}; refused (the load check "
                                 "bounds what it reads)")
        normal, offset = self.region.half_planes(0.0)
        names = tuple({"porosity": "η"}.get(c, c) for c in self.columns)
        try:
            return prove_positive(chain, normal, offset, np.concatenate([lo, low]),
                                  np.concatenate([hi, high]), names=names)
        except NetworkError as err:
            raise ModelFileError(f"{self.path}: refused: {err}") from None


_ONE, _ZERO = np.ones(1), np.zeros(1)  # cos 2θ, sin 2θ of the axes frame
_NO_STRESS = np.ones((1, 3))  # pack_state's stress argument of a model without a stress column


def _rotated_sd(sigma: np.ndarray, c, s, k: np.ndarray) -> np.ndarray:
    """σ of (Kxx, Kyy, Kxy) [3, n], W/(m·K), from σ of (K̃1, K̃2) [n, 2] in the frame of
    angle θ (c = cos θ, s = sin θ; None: the axes), the two independent: Var Kxx = c⁴σ1² +
    s⁴σ2², Var Kyy = s⁴σ1² + c⁴σ2², Var Kxy = c²s²(σ1² + σ2²), times k²."""
    v1, v2 = sigma[:, 0].astype(np.float64) ** 2, sigma[:, 1].astype(np.float64) ** 2
    out = np.empty((3, sigma.shape[0]))
    if c is None:
        out[0], out[1], out[2] = v1, v2, 0.0
    else:
        c2, s2 = c * c, s * s
        out[0] = c2 * c2 * v1 + s2 * s2 * v2
        out[1] = s2 * s2 * v1 + c2 * c2 * v2
        out[2] = c2 * s2 * (v1 + v2)
    np.sqrt(out, out=out)
    out *= k if k.size > 1 else k[0]
    return out


def stress_at(points: np.ndarray, columns) -> np.ndarray:
    """A stress (σxx, σyy, σxy) [m, 3], Pa, in the axes, whose columns are those of network
    inputs ``points`` [m, d] with f in the axes (σxy = 0, σxx = p(1 + s), σyy = p(1 − s);
    p = 1 Pa and s = 0 where the model has no such column)."""
    columns = list(columns)
    m = points.shape[0]
    s = points[:, columns.index("stress_anisotropy")] if "stress_anisotropy" in columns \
        else np.zeros(m)
    p = np.exp(points[:, columns.index("log_mean_stress")]) if "log_mean_stress" in columns \
        else np.ones(m)
    return np.column_stack([p * (1 + s), p * (1 - s), np.zeros(m)])


def coordination_at(points: np.ndarray, columns) -> np.ndarray | None:
    """The coordination column [m] of network inputs ``points`` [m, d], or None where the
    model has none."""
    columns = list(columns)
    if COORDINATION_COLUMN not in columns:
        return None
    return np.ascontiguousarray(points[:, columns.index(COORDINATION_COLUMN)], dtype=float)


def principal_frame(fabric: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """f = λ1 − λ2 ≥ 0 and the angle θ of the major axis for (Fxx, Fyy, Fxy) rows."""
    fxx, fyy, fxy = fabric[:, 0], fabric[:, 1], fabric[:, 2]
    half = 0.5 * (fxx - fyy)
    radius = np.hypot(half, fxy)
    return 2.0 * radius, 0.5 * np.arctan2(fxy, half)
