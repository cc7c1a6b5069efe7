"""The network inside an ONNX file, read without the ``onnx`` package, and a proof at load that
it is positive over its validity region (issue 25).

:func:`read_chain` decodes the file's protobuf (only the fields a feed-forward graph needs) and
accepts one form: a chain from the input to the output in which every node takes the value of
the node before and constants, each node an affine map (``Sub``, ``Add``, ``Mul``, ``Div``,
``Neg``, ``Gemm``, ``MatMul``, ``Identity``) or a monotone activation (``Tanh``, ``Sigmoid``,
``Relu``). The exported surrogate is ``Sub → Div → Gemm → Tanh → Gemm``. Consecutive affine
nodes are folded into one map, so the chain is ``x ↦ A_L σ(… σ(A_1 x + b_1) …) + b_L``. A
graph with a second output (the σ of an ensemble, issue 21) is read along its first output
only: nodes that feed only the second are not part of the chain.

:func:`prove_positive` bounds each output from below over cells that cover the region (the
(η, f) hull, times the box of any other input column): interval arithmetic (an affine map
sends a box to a box of centre ``A c + b`` and radius ``|A| r``, exactly per unit; a
monotone activation sends an interval to the interval of its ends), cells split in half along
every axis (in four for (η, f)) where the bound is inconclusive. Every output must stay above a
margin that covers float32 evaluation (onnxruntime runs in float32), else the model is
refused with the cell's centre as a witness: where the network is ≤ 0 there, or where the
bound stays inconclusive within the budget (a network too steep to prove).
"""
from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ACTIVATIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "Tanh": np.tanh, "Sigmoid": lambda v: 0.5 * (1.0 + np.tanh(0.5 * v)),
    "Relu": lambda v: np.maximum(v, 0.0)}
AFFINE = ("Sub", "Add", "Mul", "Div", "Neg", "Gemm", "MatMul", "Identity")
FLOAT, DOUBLE = 1, 11  # TensorProto.DataType
MAX_FILE_BYTES = 64 * 1024 * 1024


class NetworkError(ValueError):
    """The file is not a network of the form this module can read and bound."""


# ------------------------------------------------------------------ protobuf, minimal
def _varint(data: bytes, i: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        if i >= len(data) or shift > 63:
            raise NetworkError("truncated or malformed protobuf (varint)")
        byte = data[i]
        i += 1
        value |= (byte & 0x7F) << shift
        if not byte & 0x80:
            return value, i
        shift += 7


def _fields(data: bytes) -> list[tuple[int, int, Any]]:
    """(field number, wire type, value) of one message: ints for varints, bytes else."""
    out: list[tuple[int, int, Any]] = []
    i = 0
    while i < len(data):
        key, i = _varint(data, i)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, i = _varint(data, i)
            out.append((number, wire, value))
        elif wire == 1:
            out.append((number, wire, data[i:i + 8]))
            i += 8
        elif wire == 2:
            size, i = _varint(data, i)
            if i + size > len(data):
                raise NetworkError("truncated or malformed protobuf (length)")
            out.append((number, wire, data[i:i + size]))
            i += size
        elif wire == 5:
            out.append((number, wire, data[i:i + 4]))
            i += 4
        else:
            raise NetworkError(f"malformed protobuf (wire type {wire})")
        if i > len(data):
            raise NetworkError("truncated protobuf")
    return out


def _strings(fields, number: int) -> list[str]:
    return [v.decode("utf-8", "replace") for n, w, v in fields if n == number and w == 2]


def _one(fields, number: int, default=None):
    found = [v for n, _, v in fields if n == number]
    return found[-1] if found else default


@dataclass(frozen=True)
class NonFloat:
    """A tensor that is not float (read, not decoded): no part of an affine chain."""

    name: str
    dtype: int


def _float(value) -> np.ndarray:
    """A constant the chain uses: refuses a :class:`NonFloat`."""
    if isinstance(value, NonFloat):
        raise NetworkError(f"tensor {value.name!r} is of data type {value.dtype}, not float")
    return np.asarray(value, dtype=np.float64)


def _tensor(data: bytes) -> tuple[str, np.ndarray | NonFloat]:
    f = _fields(data)
    dims: list[int] = []
    for n, w, v in f:
        if n == 1:
            if w == 0:
                dims.append(int(v))
            else:  # packed
                j = 0
                while j < len(v):
                    d, j = _varint(v, j)
                    dims.append(d)
    dtype = _one(f, 2, 0)
    name = (_one(f, 8, b"") or b"").decode("utf-8", "replace")
    if _one(f, 14, 0) == 1:
        raise NetworkError(f"tensor {name!r} keeps its data in an external file")
    raw = _one(f, 9)
    size = int(np.prod(dims)) if dims else 1
    if dtype == FLOAT:
        if raw is not None:
            values = np.frombuffer(raw, "<f4")
        else:
            packed = b"".join(v for n, w, v in f if n == 4 and w == 2)
            loose = b"".join(v for n, w, v in f if n == 4 and w == 5)
            values = np.frombuffer(packed + loose, "<f4")
    elif dtype == DOUBLE:
        if raw is not None:
            values = np.frombuffer(raw, "<f8")
        else:
            packed = b"".join(v for n, w, v in f if n == 10 and w == 2)
            loose = b"".join(v for n, w, v in f if n == 10 and w == 1)
            values = np.frombuffer(packed + loose, "<f8")
    else:  # an integer shape or index (the σ branch's Reshape): refused only if the chain
        # itself uses it (:func:`_float`)
        return name, NonFloat(name, int(dtype))
    if values.size != size:
        raise NetworkError(f"tensor {name!r} holds {values.size} values for shape {dims}")
    return name, values.astype(np.float64).reshape(dims)


@dataclass(frozen=True)
class _Node:
    op: str
    inputs: list[str]
    outputs: list[str]
    attributes: dict


def _attribute(data: bytes) -> tuple[str, object]:
    f = _fields(data)
    name = (_one(f, 1, b"") or b"").decode("utf-8", "replace")
    kind = _one(f, 20, 0)  # AttributeProto.AttributeType: FLOAT 1, INT 2, TENSOR 4
    if kind == 1 or (kind == 0 and _one(f, 2) is not None):
        raw = _one(f, 2)
        return name, struct.unpack("<f", raw)[0] if isinstance(raw, bytes) else 0.0
    if kind == 2 or (kind == 0 and _one(f, 3) is not None):
        value = int(_one(f, 3, 0))
        return name, value - (1 << 64) if value >= 1 << 63 else value
    if kind == 4 or (kind == 0 and _one(f, 5) is not None):
        raw = _one(f, 5)
        return name, _tensor(raw)[1] if isinstance(raw, bytes) else None
    return name, None


def _graph(path: Path) -> tuple[list[_Node], dict[str, np.ndarray | NonFloat], list[str],
                               list[str]]:
    data = Path(path).read_bytes()
    if len(data) > MAX_FILE_BYTES:
        raise NetworkError(f"the file has {len(data)} bytes; a surrogate has far fewer")
    graph = _one(_fields(data), 7)
    if not isinstance(graph, bytes):
        raise NetworkError("no graph in the file")
    g = _fields(graph)
    nodes, constants = [], {}
    for n, w, v in g:
        if n == 5 and w == 2:
            name, value = _tensor(v)
            constants[name] = value
        elif n == 1 and w == 2:
            nf = _fields(v)
            domain = (_one(nf, 7, b"") or b"").decode("utf-8", "replace")
            op = (_one(nf, 4, b"") or b"").decode("utf-8", "replace")
            if domain not in ("", "ai.onnx"):
                raise NetworkError(f"node {op!r} of domain {domain!r}")
            attributes = dict(_attribute(a) for num, wt, a in nf if num == 5 and wt == 2)
            nodes.append(_Node(op, _strings(nf, 1), _strings(nf, 2), attributes))
    inputs = [(_one(_fields(v), 1, b"") or b"").decode("utf-8", "replace")
              for n, w, v in g if n == 11 and w == 2]
    outputs = [(_one(_fields(v), 1, b"") or b"").decode("utf-8", "replace")
               for n, w, v in g if n == 12 and w == 2]
    return nodes, constants, [i for i in inputs if i not in constants], outputs


# ------------------------------------------------------------------ the chain
@dataclass(frozen=True)
class Chain:
    """``x ↦ A_L σ(… σ(A_1 x + b_1) …) + b_L``: ``layers`` alternates (A [out, in], b [out])
    and activation names, starting and ending with an affine map."""

    layers: tuple

    @property
    def inputs(self) -> int:
        return self.layers[0][0].shape[1]

    @property
    def outputs(self) -> int:
        return self.layers[-1][0].shape[0]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """The network in float64 at points x [m, inputs]."""
        v = np.asarray(x, dtype=np.float64)
        for layer in self.layers:
            if isinstance(layer, str):
                v = ACTIVATIONS[layer](v)
            else:
                v = v @ layer[0].T + layer[1]
        return v

    def lower_bound(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """A lower bound of each output over each box [lo, hi] [m, inputs] → [m, outputs]."""
        c, r = 0.5 * (lo + hi), 0.5 * (hi - lo)
        for layer in self.layers:
            if isinstance(layer, str):
                f = ACTIVATIONS[layer]
                a, b = f(c - r), f(c + r)
                c, r = 0.5 * (a + b), 0.5 * (b - a)
            else:
                c, r = c @ layer[0].T + layer[1], r @ np.abs(layer[0]).T
        return c - r

    def scale(self) -> np.ndarray:
        """A bound of the last map's terms per output, Σ|A_L| + |b_L| [outputs]: the size
        that float32 rounding is relative to."""
        a, b = self.layers[-1]
        return np.abs(a).sum(axis=1) + np.abs(b)


def read_chain(path: Path, input_name: str, features: int = 2) -> Chain:
    """The network of an ONNX file from its input (``features`` columns) to its first output,
    as a :class:`Chain`; :class:`NetworkError` if it is not a chain of the form in this
    module's docstring. A graph may have a second output (the ensemble's σ, issue 21): only
    the nodes the first output depends on are read, so nodes that feed only the second are
    ignored (those that feed both are part of the chain)."""
    nodes, constants, inputs, outputs = _graph(path)
    for node in nodes:  # Constant nodes are constants
        if node.op == "Constant" and len(node.outputs) == 1:
            value = node.attributes.get("value")
            if not isinstance(value, (np.ndarray, NonFloat)):
                raise NetworkError("a Constant node without a tensor value")
            constants[node.outputs[0]] = value
    nodes = [n for n in nodes if n.op != "Constant"]
    if inputs != [input_name] or len(outputs) not in (1, 2):
        raise NetworkError(f"the graph's inputs are {inputs} and outputs {outputs}; one input "
                           f"{input_name!r} and one output (or two: K̃ and its σ) expected")
    nodes = _ancestors(nodes, outputs[0])
    current, width = input_name, features
    a, b = np.eye(width), np.zeros(width)  # the affine map folded so far
    layers: list = []
    for node in nodes:
        dynamic = [i for i in node.inputs if i not in constants and i != ""]
        if dynamic != [current] or len(node.outputs) != 1:
            raise NetworkError(f"node {node.op} ({node.inputs} → {node.outputs}) does not "
                               "continue a single chain from the input")
        if node.op in ACTIVATIONS:
            layers += [(a, b), node.op]
            a, b = np.eye(width), np.zeros(width)
        elif node.op in AFFINE:
            a, b, width = _affine(node, constants, current, a, b, width)
        else:
            raise NetworkError(f"node {node.op} is not an affine map or a monotone activation")
        current = node.outputs[0]
    if current != outputs[0]:
        raise NetworkError(f"the chain ends at {current!r}, not at the output {outputs[0]!r}")
    layers.append((a, b))
    return Chain(tuple(layers))


def _ancestors(nodes: list[_Node], output: str) -> list[_Node]:
    """The nodes ``output`` depends on, in the graph's order (ONNX keeps nodes sorted
    topologically); a value made by two nodes is refused."""
    made: dict[str, int] = {}
    for i, node in enumerate(nodes):
        for name in node.outputs:
            if name in made:
                raise NetworkError(f"the value {name!r} is made by two nodes")
            made[name] = i
    wanted, keep = [output], set()
    while wanted:
        found = made.get(wanted.pop())
        if found is not None and found not in keep:
            keep.add(found)
            wanted.extend(nodes[found].inputs)
    return [node for i, node in enumerate(nodes) if i in keep]


def _affine(node: _Node, constants: dict, current: str, a: np.ndarray, b: np.ndarray,
            width: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Compose ``node`` (one dynamic input ``current`` of ``width`` features) after
    ``v ↦ a v + b``."""
    op = node.op
    if op == "Identity":
        return a, b, width
    if op == "Neg":
        return -a, -b, width
    if op in ("Sub", "Add", "Mul", "Div"):
        if len(node.inputs) != 2:
            raise NetworkError(f"{op} needs two inputs")
        first = node.inputs[0] == current
        other = node.inputs[1] if first else node.inputs[0]
        c = _vector(_float(constants[other]), width, op)
        if op == "Add":
            return a, b + c, width
        if op == "Sub":
            return (a, b - c, width) if first else (-a, c - b, width)
        if not first and op == "Div":
            raise NetworkError("Div of a constant by the value is not affine")
        m = c if op == "Mul" else 1.0 / c
        return a * m[:, None], b * m, width
    if op == "MatMul":
        if node.inputs[0] != current:
            raise NetworkError("MatMul must take the value first")
        w = _float(constants[node.inputs[1]])
        if w.ndim != 2 or w.shape[0] != width:
            raise NetworkError(f"MatMul weight of shape {w.shape} for {width} features")
        return w.T @ a, w.T @ b, w.shape[1]
    # Gemm: alpha·A'·B' + beta·C
    at = node.attributes
    if node.inputs[0] != current or at.get("transA", 0):
        raise NetworkError("Gemm must take the value first, untransposed")
    w = _float(constants[node.inputs[1]])
    if w.ndim != 2:
        raise NetworkError("Gemm weight is not a matrix")
    w = w if at.get("transB", 0) else w.T  # [out, in]
    if w.shape[1] != width:
        raise NetworkError(f"Gemm weight of shape {w.shape} for {width} features")
    alpha, beta = float(at.get("alpha", 1.0)), float(at.get("beta", 1.0))
    bias = (_vector(_float(constants[node.inputs[2]]), w.shape[0], "Gemm")
            if len(node.inputs) > 2 and node.inputs[2] else np.zeros(w.shape[0]))
    return alpha * w @ a, alpha * w @ b + beta * bias, w.shape[0]


def _vector(value: np.ndarray, width: int, op: str) -> np.ndarray:
    v = np.asarray(value, dtype=np.float64)
    if v.size == 1:
        return np.full(width, float(v.ravel()[0]))
    if v.size == width and (v.ndim == 1 or (v.ndim == 2 and v.shape[0] == 1)):
        return v.ravel()
    raise NetworkError(f"{op} constant of shape {v.shape} does not broadcast over {width} "
                       "features")


# ------------------------------------------------------------------ the proof
@dataclass(frozen=True)
class Proof:
    """What :func:`prove_positive` showed: every output ≥ ``bound`` > ``margin`` over the
    region widened by ``widen``, from ``cells`` cells."""

    bound: float
    margin: float
    cells: int
    widen: float


WITNESS_CELLS = 4096  # cells whose corners are tried for a witness before Unproven


def prove_positive(chain: Chain, normal: np.ndarray, offset: np.ndarray, box_min, box_max,
                   widen: float = 1e-6, start: int = 32, max_depth: int = 22,
                   budget: int = 2_000_000, start_other: int = 4,
                   names: tuple[str, ...] = ("η", "f")) -> Proof:
    """Show that every output of ``chain`` exceeds a float32 margin over the region
    ``{x : normal·(x₀, x₁) ≥ offset − widen, box_min − widen ≤ x ≤ box_max + widen}``: the
    convex polygon of the first two inputs (η, f) times the box of the others (none for a
    network of (η, f)), by interval bounds over cells split where inconclusive; raises
    :class:`NegativeWitness` or :class:`Unproven`.

    The cells start as a grid of ``start`` per (η, f) axis and ``start_other`` per other axis
    over the widened box; a cell that cannot reach the polygon (its best corner per edge is
    outside) is dropped, one whose bound is above the margin is done, and the others are cut
    in half along every axis (2^d children): for d = 2 in four, as the proof always did.
    Every point of the region lies in a cell that was bounded, so the bound is a proof, not a
    sample. Where the budget runs out, the corners of the :data:`WITNESS_CELLS` cells of the
    lowest bounds are evaluated: a point there at or below the margin is the witness."""
    scale = chain.scale()
    margin = float(1e-5 * scale.max())  # float32 rounding and onnxruntime's tanh, with room
    lo0 = np.asarray(box_min, dtype=np.float64) - widen
    hi0 = np.asarray(box_max, dtype=np.float64) + widen
    d = lo0.size
    counts = [start, start] + [start_other] * (d - 2)
    edges = [np.linspace(lo0[j], hi0[j], counts[j] + 1) for j in range(d)]
    index = [g.ravel() for g in np.meshgrid(*[np.arange(c) for c in counts], indexing="ij")]
    lo = np.column_stack([edges[j][index[j]] for j in range(d)])
    hi = np.column_stack([edges[j][index[j] + 1] for j in range(d)])
    # [2^d, d], the first axis fastest: for d = 2 the children in the order they always had
    corners = np.array(np.meshgrid(*[[0, 1]] * d, indexing="ij")).reshape(d, -1).T[:, ::-1]
    corners = corners.astype(bool)
    cells, least = 0, np.inf
    for depth in range(max_depth + 1):
        # keep the cells that reach the widened polygon (a conservative test: the best
        # corner of the cell for each half-plane)
        best = np.where(normal[None, :, 0] > 0, hi[:, None, 0], lo[:, None, 0]) * normal[:, 0] \
            + np.where(normal[None, :, 1] > 0, hi[:, None, 1], lo[:, None, 1]) * normal[:, 1]
        reach = np.all(best >= offset - widen, axis=1)
        lo, hi = lo[reach], hi[reach]
        cells += lo.shape[0]
        if lo.shape[0] == 0:
            break
        bound = chain.lower_bound(lo, hi).min(axis=1)
        ok = bound > margin
        if np.any(ok):
            least = min(least, float(bound[ok].min()))
        lo, hi = lo[~ok], hi[~ok]
        if lo.shape[0] == 0:
            break
        centre = 0.5 * (lo + hi)
        inside = np.all(centre[:, :2] @ normal.T >= offset - widen, axis=1)
        value = chain(centre).min(axis=1)
        bad = inside & (value <= margin)
        if np.any(bad):
            i = int(np.argmin(np.where(bad, value, np.inf)))
            raise NegativeWitness(centre[i], chain(centre[i:i + 1])[0], margin, names)
        if depth == max_depth or cells + corners.shape[0] * lo.shape[0] > budget:
            # before giving up: the corners of the worst cells (in d > 4 the 2^d children
            # use up the budget before the centres come near a narrow pocket)
            worst = np.argsort(bound[~ok])[:WITNESS_CELLS]
            probe = np.concatenate([np.where(c, hi[worst], lo[worst]) for c in corners])
            probe = probe[np.all(probe[:, :2] @ normal.T >= offset - widen, axis=1)]
            if probe.shape[0]:
                value = chain(probe).min(axis=1)
                j = int(np.argmin(value))
                if value[j] <= margin:
                    raise NegativeWitness(probe[j], chain(probe[j:j + 1])[0], margin, names)
            i = int(np.argmin(bound[~ok]))
            raise Unproven(centre[i], float(bound[~ok][i]), cells, names)
        mid = 0.5 * (lo + hi)
        # child c of a cell: [lo, mid] along the axes where c is 0, [mid, hi] where it is 1
        lo = np.concatenate([np.where(c, mid, lo) for c in corners])
        hi = np.concatenate([np.where(c, hi, mid) for c in corners])
    return Proof(least, margin, cells, widen)


def _at(point: np.ndarray, names: tuple[str, ...]) -> str:
    labels = names if len(names) == point.size else tuple(f"x{j}" for j in range(point.size))
    return (f"({', '.join(labels)}) = ({', '.join(f'{v:.6g}' for v in point)})")


class NegativeWitness(NetworkError):
    """The network is ≤ the margin at a point of its region."""

    def __init__(self, point: np.ndarray, value: np.ndarray, margin: float,
                 names: tuple[str, ...] = ("η", "f")):
        self.point, self.value = point, value
        super().__init__(f"the network answers K̃ = ({value[0]:.4g}, {value[1]:.4g}) at "
                         f"{_at(point, names)} inside its validity region "
                         f"(it must exceed {margin:.2g} everywhere there)")


class Unproven(NetworkError):
    """The bound stays inconclusive: the network is too steep to prove positive."""

    def __init__(self, point: np.ndarray, bound: float, cells: int,
                 names: tuple[str, ...] = ("η", "f")):
        self.point = point
        super().__init__(f"its positivity over the validity region cannot be proven: after "
                         f"{cells} cells the lower bound near {_at(point, names)} is still "
                         f"{bound:.3g} (a network this steep is refused)")
