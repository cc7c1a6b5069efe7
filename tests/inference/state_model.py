"""A small surrogate of (η, f, s, ln p) — or of any known columns, e.g. (η, f, s, ln p, z)
with the coordination z — with an uncertainty output, built without torch by the
``onnx`` helper API as the training side exports one (issue 21), its honest card, and the same
network in numpy (the independent reference the tests compare with).

The graph: ``x → Sub(centre) → Div(half span) → MatMul W1 → Add b1 → Tanh → MatMul W2 →
Add b2 → conductivity`` (M members of d–16–2 fused as d–(16·M)–2: hidden weights
concatenated, output weights divided by M), and from the Tanh a second branch: each member's
own output ``MatMul(H, W2_m) + b2_m``, its spread about the mean (the first output) and a
residual term, ``conductivity_sd = sqrt(mean_m (y_m − ȳ)² + r²)``.
"""
from __future__ import annotations

import json
import math
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

COLUMNS = ["porosity", "f", "stress_anisotropy", "log_mean_stress"]
WITH_Z = [*COLUMNS, "coordination"]  # the lead's shipped model's columns (d = 5)
S_BOX = (-0.5, 0.5)  # stress anisotropy s
LNP_BOX = (math.log(1e4), math.log(1e6))  # ln p, p in Pa
Z_BOX = (3.0, 4.5)  # coordination z = 2 n_c / n_d, contacts per disk
BOXES = {"stress_anisotropy": S_BOX, "log_mean_stress": LNP_BOX, "coordination": Z_BOX}
# the probes' levels of each column beyond (η, f), inside its box
LEVELS = {"stress_anisotropy": np.linspace(-0.3, 0.3, 3),
          "log_mean_stress": np.linspace(LNP_BOX[0] + 1.0, LNP_BOX[1] - 1.5, 2),
          "coordination": np.linspace(3.3, 4.2, 2)}
INPUT, OUTPUT, SD = "state", "conductivity", "conductivity_sd"
HIDDEN = 16


@dataclass(frozen=True)
class Weights:
    centre: np.ndarray  # [d]
    half: np.ndarray  # [d]
    w1: np.ndarray  # [d, 16·M]
    b1: np.ndarray  # [16·M]
    members: list  # M × (w2 [16·M, 2] zero outside the member's block, b2 [2])
    residual: np.ndarray  # [2]

    @property
    def w2(self) -> np.ndarray:
        return sum(w for w, _ in self.members) / len(self.members)

    @property
    def b2(self) -> np.ndarray:
        return sum(b for _, b in self.members) / len(self.members)


def numpy_network(weights: Weights, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(K̃ [m, 2], σ [m, 2]) at raw inputs x [m, d], in float64: the reference."""
    h = np.tanh(((np.asarray(x, float) - weights.centre) / weights.half) @ weights.w1
                + weights.b1)
    each = np.stack([h @ w + b for w, b in weights.members])  # [M, m, 2]
    mean = h @ weights.w2 + weights.b2
    var = np.mean((each - mean[None]) ** 2, axis=0) + weights.residual ** 2
    return mean, np.sqrt(var)


def box(hull: np.ndarray, columns=COLUMNS) -> tuple[np.ndarray, np.ndarray]:
    """(box_min, box_max) [d] of ``columns``: the hull's (η, f) range, then each column's."""
    other = [BOXES[c] for c in columns[2:]]
    return (np.concatenate([hull.min(axis=0), [b[0] for b in other]]),
            np.concatenate([hull.max(axis=0), [b[1] for b in other]]))


def make_weights(hull: np.ndarray, members: int = 3, seed: int = 0,
                 negative_corner: bool = False, columns=COLUMNS,
                 negative_column: str = "log_mean_stress") -> Weights:
    """Random weights of the network of ``columns`` whose K̃ stays in [0.2, 0.8] over the
    whole box (the output weights' sum is below the bias); ``negative_corner``: one more
    unit, steep in ``negative_column`` (ln p), drives K̃xx below 0 where that column is in
    the top tenth of its box (and nowhere near the probes)."""
    rng = np.random.default_rng(seed)
    lo, hi = box(hull, columns)
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    width = HIDDEN * members
    w1 = rng.normal(0, 1.0, (len(columns), width))
    b1 = rng.normal(0, 0.3, width)
    parts = []
    for m in range(members):
        w2 = np.zeros((width, 2))
        w2[m * HIDDEN:(m + 1) * HIDDEN] = rng.normal(0, 1.0, (HIDDEN, 2))
        w2 *= 0.25 / np.abs(w2).sum(axis=0)  # |Σ w2 tanh| ≤ 0.25 per output
        parts.append((w2, np.array([0.55, 0.45]) + rng.normal(0, 0.02, 2)))
    if negative_corner:
        w1[:, 0] = 0.0  # tanh(12(u − 0.85)), u the column scaled to [−1, 1] (ln p)
        w1[list(columns).index(negative_column), 0], b1[0] = 12.0, -12.0 * 0.85
        for w2, _ in parts:
            w2[0] = 0.0
            w2[0, 0] = -0.9  # −0.9·tanh: K̃xx ≤ 0.55 + 0.25 − 0.85 < 0 at u = 1
    return Weights(centre, half, w1, b1, parts, np.array([0.01, 0.015]))


def onnx_model(weights: Weights):
    """The ONNX graph of :func:`numpy_network` (float32; opset 17)."""
    from onnx import TensorProto, helper, numpy_helper

    def const(name, value):
        return numpy_helper.from_array(np.asarray(value, dtype=np.float32), name)

    consts = [const("centre", weights.centre), const("half", weights.half),
              const("w1", weights.w1), const("b1", weights.b1), const("w2", weights.w2),
              const("b2", weights.b2), const("residual2", weights.residual ** 2),
              const("inverse_m", [1.0 / len(weights.members)])]
    nodes = [helper.make_node("Sub", [INPUT, "centre"], ["centred"]),
             helper.make_node("Div", ["centred", "half"], ["scaled"]),
             helper.make_node("MatMul", ["scaled", "w1"], ["pre"]),
             helper.make_node("Add", ["pre", "b1"], ["pre_b"]),
             helper.make_node("Tanh", ["pre_b"], ["hidden"]),
             helper.make_node("MatMul", ["hidden", "w2"], ["out_w"]),
             helper.make_node("Add", ["out_w", "b2"], [OUTPUT])]
    squares = []
    for m, (w2, b2) in enumerate(weights.members):
        consts += [const(f"w2_{m}", w2), const(f"b2_{m}", b2)]
        nodes += [helper.make_node("MatMul", ["hidden", f"w2_{m}"], [f"y_w_{m}"]),
                  helper.make_node("Add", [f"y_w_{m}", f"b2_{m}"], [f"y_{m}"]),
                  helper.make_node("Sub", [f"y_{m}", OUTPUT], [f"d_{m}"]),
                  helper.make_node("Mul", [f"d_{m}", f"d_{m}"], [f"sq_{m}"])]
        squares.append(f"sq_{m}")
    nodes += [helper.make_node("Sum", squares, ["sum_sq"]),
              helper.make_node("Mul", ["sum_sq", "inverse_m"], ["spread"]),
              helper.make_node("Add", ["spread", "residual2"], ["variance"]),
              helper.make_node("Sqrt", ["variance"], [SD])]
    graph = helper.make_graph(
        nodes, "state_surrogate",
        [helper.make_tensor_value_info(INPUT, TensorProto.FLOAT, ["n", weights.centre.size])],
        [helper.make_tensor_value_info(OUTPUT, TensorProto.FLOAT, ["n", 2]),
         helper.make_tensor_value_info(SD, TensorProto.FLOAT, ["n", 2])], consts)
    return helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])


def shipped_hull() -> np.ndarray:
    from grainheat.services.contracts.card import card_path
    from grainheat.services.inference.registry import default_model_path

    return np.asarray(json.loads(card_path(default_model_path()).read_text())
                      ["validity"]["hull"], dtype=float)


def probe_points(hull: np.ndarray, columns=COLUMNS) -> np.ndarray:
    """[m, d]: the hull's vertices and centre, each at a few values of the other columns in
    their box's middle (:data:`LEVELS`: (s, ln p) for (η, f, s, ln p))."""
    import itertools

    centre = hull.mean(axis=0)
    plane = np.vstack([0.5 * (hull + centre), centre[None]])
    other = np.array(list(itertools.product(*[LEVELS[c] for c in columns[2:]])))
    return np.hstack([np.repeat(plane, len(other), axis=0), np.tile(other, (len(plane), 1))])


def write_state_model(folder: Path, weights: Weights | None = None, columns=None,
                      uncertainty: bool = True, seed: int = 0,
                      inputs=COLUMNS) -> tuple[Path, Weights]:
    """(model file, its weights): the ONNX of ``weights`` (default :func:`make_weights` of
    ``inputs``, the network's columns) and an honest card (probes are onnxruntime's answers;
    sealed by ``write_card``); ``columns``: what the card names instead of ``inputs``."""
    import onnx
    import onnxruntime as ort

    from grainheat.services.contracts.card import write_card

    folder.mkdir(parents=True, exist_ok=True)
    hull = shipped_hull()
    inputs = list(inputs)
    weights = weights or make_weights(hull, seed=seed, columns=inputs)
    model = folder / "state.onnx"
    proto = onnx_model(weights)
    if not uncertainty:  # the first output only
        del proto.graph.output[1]
    onnx.save(proto, model)
    points = probe_points(hull, inputs)
    session = ort.InferenceSession(str(model), providers=["CPUExecutionProvider"])
    outputs = session.run([OUTPUT], {INPUT: points.astype(np.float32)})[0]
    box_min, box_max = box(hull, inputs)
    card = {"model": f"{len(inputs)}-48-2 tanh ensemble of 3 (a test's)",
            "inputs": {"name": INPUT, "columns": list(columns or inputs), "dtype": "float32"},
            "outputs": {"name": OUTPUT, "columns": ["kxx_dimensionless", "kyy_dimensionless"]},
            "validity": {"box_min": box_min.tolist(), "box_max": box_max.tolist(),
                         "hull": hull.tolist()},
            "metrics": {}, "dataset_sha256": "0" * 64,
            "probes": {"points": points.tolist(), "outputs": outputs.astype(float).tolist(),
                       "tolerance": {"rtol": 1e-5, "atol": 1e-6}}}
    if uncertainty:
        card["uncertainty"] = {"output": SD, "method": "ensemble spread and a residual term"}
    write_card(model, card)
    return model, weights


def copy_state_model(model: Path, folder: Path) -> Path:
    from grainheat.services.contracts.card import card_path

    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy(model, folder / model.name)
    shutil.copy(card_path(model), card_path(folder / model.name))
    return folder / model.name
