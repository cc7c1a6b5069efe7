"""Requests and tensors shared by the service's tests: a good JSON body, a hand-built binary
request, and fabric and conductivity tensors rotated by hand."""
import json
import math
import shutil
from pathlib import Path

import httpx
import numpy as np

from grainheat.services.contracts.wire import BINARY

GOOD = b'{"porosity": [0.13], "fabric": [0.0], "conductivity": 100}'


def rotation(theta: float) -> np.ndarray:
    return np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])


def fabric_rows(f0, theta) -> np.ndarray:
    """(Fxx, Fyy, Fxy) rows of F = R(θ) diag((1+f0)/2, (1−f0)/2) R(θ)ᵀ."""
    rows = []
    for f, t in zip(np.broadcast_to(f0, np.shape(theta)), theta):
        r = rotation(t)
        tensor = r @ np.diag([(1 + f) / 2, (1 - f) / 2]) @ r.T
        rows.append([tensor[0, 0], tensor[1, 1], tensor[0, 1]])
    return np.array(rows)


def rotate_principal(k12: np.ndarray, theta) -> np.ndarray:
    """(Kxx, Kyy, Kxy) rows of R(θ) diag(k1, k2) R(θ)ᵀ, by hand."""
    rows = []
    for (k1, k2), t in zip(k12, theta):
        r = rotation(t)
        k = r @ np.diag([k1, k2]) @ r.T
        rows.append([k[0, 0], k[1, 1], k[0, 1]])
    return np.array(rows)


def post_binary(url: str, columns: dict, k, outside: str | None = None) -> httpx.Response:
    """A hand-built binary request (schemas.py layout): the columns in order, then k."""
    n = len(next(iter(columns.values())))
    kk = np.atleast_1d(np.asarray(k, dtype="<f8"))
    body = b"".join(np.ascontiguousarray(c, dtype="<f8").tobytes() for c in columns.values())
    body += kk.tobytes()
    headers = {"content-type": BINARY, "x-grainheat-items": str(n),
               "x-grainheat-columns": ",".join([*columns, "conductivity"])}
    if outside:
        headers["x-grainheat-outside"] = outside
    return httpx.post(url + "/v1/conductivity", content=body, headers=headers, timeout=30)


# models that the load checks must refuse (issue 25) -------------------------------------------

def copy_model(folder: Path) -> Path:
    """The shipped model and its card, copied into ``folder``."""
    from grainheat.services.contracts.card import card_path
    from grainheat.services.inference.registry import default_model_path

    folder.mkdir(parents=True, exist_ok=True)
    model = folder / "surrogate.onnx"
    shutil.copy(default_model_path(), model)
    shutil.copy(card_path(default_model_path()), card_path(model))
    return model


def reseal(model: Path, change) -> None:
    """Apply ``change(card)`` and write the card with a digest that matches again."""
    from grainheat.services.contracts.card import card_digest, card_path

    card = json.loads(card_path(model).read_text())
    change(card)
    card["card_sha256"] = card_digest(card)
    card_path(model).write_text(json.dumps(card))


def save_with_honest_card(model: Path, proto) -> None:
    """Save the ONNX ``proto`` as ``model`` and remake its card: the probes are the new
    network's own answers and the sha256 its file's (only the load checks can refuse it)."""
    import onnx
    import onnxruntime as ort

    from grainheat.services.contracts.card import card_path, write_card

    onnx.save(proto, model)
    card = json.loads(card_path(model).read_text())
    points = np.asarray(card["probes"]["points"], dtype=np.float32)
    session = ort.InferenceSession(str(model), providers=["CPUExecutionProvider"])
    try:
        outputs = session.run(None, {card["inputs"]["name"]: points})[0]
        card["probes"]["outputs"] = outputs.astype(float).tolist()
    except Exception:  # a fixed batch: the loader must refuse it before it runs the probes
        pass
    write_card(model, {k: v for k, v in card.items() if k not in ("sha256", "card_sha256")})


def fixed_batch_model(folder: Path) -> Path:
    """The shipped network exported with a fixed batch of 1 (the card honest)."""
    import onnx

    model = copy_model(folder)
    proto = onnx.load(str(model))
    for value in (*proto.graph.input, *proto.graph.output):
        dim = value.type.tensor_type.shape.dim[0]
        dim.Clear()
        dim.dim_value = 1
    save_with_honest_card(model, proto)
    return model


def pocket_model(folder: Path) -> tuple[Path, np.ndarray]:
    """(model, a point inside its region where it answers K̃ < 0): the shipped network with
    two more tanh units that make a ridge K̃ −= 2·max K̃ + 1 along a band of η 2·10⁻⁵ wide,
    placed in the widest gap between every η the old load check sampled (its 41 × 41 grid,
    9 points per hull edge, the probes), so those samples, and the probes, see the shipped
    network to within 10⁻¹⁰. Its card is honest."""
    import onnx
    from onnx import numpy_helper

    from grainheat.services.contracts.card import ValidityRegion, card_path

    model = copy_model(folder)
    card = json.loads(card_path(model).read_text())
    region = ValidityRegion.from_card(card)
    hull = region.hull
    lo, hi = region.box_min, region.box_max
    edges = (hull[:, None] + np.linspace(0, 1, 9)[None, :, None]
             * (np.roll(hull, -1, axis=0) - hull)[:, None]).reshape(-1, 2)
    sampled = np.sort(np.concatenate([np.linspace(lo[0], hi[0], 41),
                                      np.linspace(hull[:, 0].min(), hull[:, 0].max(), 41),
                                      edges[:, 0], np.asarray(card["probes"]["points"])[:, 0]]))
    centre = hull.mean(axis=0)
    near = (sampled > centre[0] - 0.02) & (sampled < centre[0] + 0.02)
    gaps = np.diff(sampled[near])
    k = int(np.argmax(gaps))
    eta = 0.5 * (sampled[near][k] + sampled[near][k + 1])
    witness = np.array([eta, centre[1]])
    assert region.contains(witness[None])[0]

    proto = onnx.load(str(model))
    weights = {t.name: numpy_helper.to_array(t).astype(np.float64)
               for t in proto.graph.initializer}
    c, h = weights["x_centre"], weights["x_half_span"]
    w1, b1 = weights["hidden.weight"], weights["hidden.bias"]
    w2, b2 = weights["out.weight"], weights["out.bias"]
    half = 1e-5 / h[0]  # the band's half width, normalized
    steep = 3e3 / half  # tanh saturates within a thirtieth of the band
    centre_n = (eta - c[0]) / h[0]
    depth = 2.0 * float(np.abs(w2).sum(axis=1).max() + np.abs(b2).max()) + 1.0
    w1 = np.vstack([w1, [[steep, 0.0], [steep, 0.0]]])
    b1 = np.concatenate([b1, [-steep * (centre_n - half), -steep * (centre_n + half)]])
    w2 = np.hstack([w2, np.full((2, 1), -depth / 2), np.full((2, 1), depth / 2)])
    for name, value in (("hidden.weight", w1), ("hidden.bias", b1), ("out.weight", w2)):
        tensor = next(t for t in proto.graph.initializer if t.name == name)
        tensor.CopyFrom(numpy_helper.from_array(value.astype(np.float32), name))
    del proto.graph.value_info[:]  # the shapes of the hidden layer change
    save_with_honest_card(model, proto)
    return model, witness
