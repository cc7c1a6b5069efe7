"""The surrogate at inference time (torch-free): card check, validity modes, the principal
frame and its equivariance, and the in-process ONNX provider of the FVM."""
import math
import shutil

import numpy as np
import pytest

from grainheat.clients.fvm.coupling import Microstructure, OnnxProvider
from grainheat.services.contracts.card import ModelFileError
from grainheat.services.inference.registry import default_model_path
from grainheat.services.inference.surrogate import (
    NonPhysicalError,
    OutsideValidityError,
    Surrogate,
    principal_frame,
)

MODEL = default_model_path()


def test_the_shipped_model_and_card_are_present():
    """A missing shipped file is a failure, not a reason to skip the tests that need it."""
    assert MODEL.is_file() and MODEL.with_name("surrogate.card.json").is_file()


@pytest.fixture(scope="module")
def surrogate():
    return Surrogate(MODEL)


def test_scalar_fabric_is_the_network_itself(surrogate):
    eta, f = np.array([0.12, 0.15]), np.array([0.02, -0.03])
    k, inside = surrogate.conductivity(eta, f, 100.0)
    assert np.all(inside)
    assert k[:, :2] == pytest.approx(100.0 * surrogate.dimensionless(eta, f), rel=1e-12)
    assert np.all(k[:, 2] == 0)


@pytest.mark.parametrize("theta", [0.0, 0.4, math.pi / 2, -1.2])
def test_rotated_fabric_gives_the_rotated_tensor(surrogate, theta):
    """Equivariance: F' = R F Rᵀ ⇒ K' = R K Rᵀ (the principal-frame evaluation)."""
    f0 = 0.05
    fabric = np.array([[(1 + f0) / 2, (1 - f0) / 2, 0.0]])
    rot = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    tensor = rot @ np.diag(fabric[0, :2]) @ rot.T
    rotated = np.array([[tensor[0, 0], tensor[1, 1], tensor[0, 1]]])
    k0, _ = surrogate.conductivity([0.13], fabric, 100.0)
    k1, _ = surrogate.conductivity([0.13], rotated, 100.0)
    expected = rot @ np.array([[k0[0, 0], k0[0, 2]], [k0[0, 2], k0[0, 1]]]) @ rot.T
    assert k1[0] == pytest.approx([expected[0, 0], expected[1, 1], expected[0, 1]], abs=1e-9)
    f, angle = principal_frame(rotated)
    assert f[0] == pytest.approx(f0)


def test_outside_modes(surrogate):
    eta, f = np.array([0.14, 0.30]), np.array([0.0, 0.0])  # the second is far outside
    near = np.array([0.14, 0.19])  # just outside: the network is still positive there
    k, inside = surrogate.conductivity(near, f, 100.0, mode="extrapolate")
    assert inside.tolist() == [True, False] and np.all(k[:, :2] > 0)
    with pytest.raises(NonPhysicalError, match=r"physical range .* 1 items .*\[1\]"):
        surrogate.conductivity(eta, f, 100.0, mode="extrapolate")  # K̃ < 0 at η = 0.30
    from grainheat.services.training.onnx_predictor import onnx_predictor

    # the reason: the network itself answers K̃xx < 0 there (docs/inference.md quotes it)
    assert onnx_predictor(surrogate.path)(np.array([[0.30, 0.0]]))[0, 0] < 0
    default, _ = surrogate.conductivity(eta, f, 100.0)
    assert np.all(default[:, :2] > 0)
    clamped, inside = surrogate.conductivity(eta, f, 100.0, mode="clamp")
    assert np.array_equal(clamped, default)  # clamp is the default
    edge = surrogate.region.project(np.array([[0.30, 0.0]]))
    assert clamped[1, :2] == pytest.approx(100 * surrogate.dimensionless(edge[:, 0], edge[:, 1])[0])
    with pytest.raises(OutsideValidityError, match=r"1 items outside .*\[1\]"):
        surrogate.conductivity(eta, f, 100.0, mode="reject")


def test_corrupt_model_is_refused(tmp_path):
    copy = tmp_path / "surrogate.onnx"
    shutil.copy(MODEL, copy)
    shutil.copy(MODEL.with_name("surrogate.card.json"), tmp_path / "surrogate.card.json")
    data = bytearray(copy.read_bytes())
    data[len(data) // 2] ^= 0xFF
    copy.write_bytes(bytes(data))
    with pytest.raises(ModelFileError, match="does not match its card"):
        Surrogate(copy)


def test_onnx_provider_feeds_the_fvm_coupling():
    provider = OnnxProvider(MODEL)
    micro = Microstructure.build(4, [0.12, 0.14, 0.16, 0.25], [0.0, 0.02, -0.02, 0.0], 100.0)
    k = provider.conductivity(np.arange(4), micro.porosity, micro.fabric, micro.conductivity)
    assert k.shape == (4, 3) and np.all(k[:, 2] == 0)
    assert k[0, 0] > k[1, 0] > k[2, 0]  # denser beds conduct better
    assert provider.cells_outside == 1


def test_serve_picks_the_newest_model_recorded_in_the_database(tmp_path):
    from grainheat.db.store import default_db_path
    from grainheat.services.inference.registry import choose_model

    for name in ("grainheat.sqlite", "surrogate.onnx", "surrogate.card.json"):
        shutil.copy(default_db_path().parent / name, tmp_path / name)
    chosen = choose_model(None, tmp_path / "grainheat.sqlite")
    assert chosen == tmp_path / "surrogate.onnx"  # relative to the database, not the cwd
    assert Surrogate(chosen).sha256 == Surrogate(MODEL).sha256


def test_the_hot_path_kernels_equal_their_numpy_references(surrogate):
    """pack_inputs is ValidityRegion.contains and a float32 copy; scale_diagonal is k·K̃
    with its minimum (NaN counted as −∞), on points inside, outside and on the hull."""
    from grainheat.services.inference.kernels import pack_inputs, scale_diagonal

    rng = np.random.default_rng(4)
    points = np.vstack([rng.uniform([0.05, -0.3], [0.25, 0.3], (500, 2)),
                        surrogate.region.hull])
    x = np.empty(points.shape, np.float32)
    inside = np.empty(points.shape[0], dtype=np.bool_)
    normal, offset = surrogate.region.half_planes()
    outside = pack_inputs(points[:, 0].copy(), points[:, 1].copy(), normal, offset, x, inside)
    reference = surrogate.region.contains(points)
    assert np.array_equal(inside, reference) and outside == np.count_nonzero(~reference)
    assert 0 < outside < points.shape[0] and reference[-len(surrogate.region.hull):].all()
    assert np.array_equal(x, points.astype(np.float32))
    kt = rng.uniform(0.1, 0.5, (40, 2)).astype(np.float32)
    k = rng.uniform(50, 150, 40)
    out = np.empty((3, 40))  # column after column
    lowest = scale_diagonal(kt, k, out)
    assert out[:2].T == pytest.approx(k[:, None] * kt.astype(float), rel=1e-15)
    assert np.all(out[2] == 0) and lowest == pytest.approx(float(kt.min()))
    kt[7, 1] = np.nan
    assert scale_diagonal(kt, np.array([2.0]), out) == -np.inf
    assert out[0, 3] == pytest.approx(2.0 * float(kt[3, 0]))


def test_within_is_the_open_interval_test():
    from grainheat.services.inference.kernels import within

    values = np.array([0.2, 0.5, 0.9])
    assert within(values, 0.0, 1.0) and not within(values, 0.2, 1.0)
    assert not within(values, 0.0, 0.9) and within(values, -np.inf, np.inf)
    for bad in (np.nan, np.inf, -np.inf):
        assert not within(np.array([0.5, bad]), -np.inf, np.inf)
    assert within(np.zeros(0), 0.0, 1.0)


def test_mismatched_columns_are_refused_before_the_kernels(surrogate):
    with pytest.raises(ValueError, match="as many fabrics"):
        surrogate.conductivity([0.13, 0.14], [0.0], 100.0)
    with pytest.raises(ValueError, match="conductivities"):
        surrogate.conductivity([0.13, 0.14], [0.0, 0.0], [100.0, 90.0, 80.0])


def test_the_schema_spells_the_surrogates_modes_and_default():
    """schemas.py restates the policies as a typing Literal (mypy needs the words): they
    must be the surrogate's MODES, with its DEFAULT_MODE as the request's default."""
    from typing import get_args

    from grainheat.services.contracts.wire import Outside
    from grainheat.services.inference.schemas import ConductivityRequest
    from grainheat.services.inference.surrogate import DEFAULT_MODE, MODES

    assert set(get_args(Outside)) == set(MODES)
    assert ConductivityRequest.model_fields["outside"].default == DEFAULT_MODE


# the load-time proof of positivity and the big-answer encoder (issue 25) ----------------------

def test_the_network_read_from_the_file_is_onnxruntimes(surrogate):
    """The chain :mod:`network` decodes from the ONNX protobuf (no onnx package) computes
    what onnxruntime computes, to float32 rounding, inside and far outside the region."""
    from grainheat.services.inference.network import read_chain

    chain = read_chain(MODEL, surrogate.input)
    x = np.random.default_rng(0).uniform([0.0, -1.0], [0.9, 1.0], (5000, 2)).astype(np.float32)
    theirs = surrogate.session.run(None, {surrogate.input: x})[0]
    assert np.max(np.abs(chain(x.astype(np.float64)) - theirs)) < 1e-5


def test_the_interval_bound_is_below_the_network_on_every_box(surrogate):
    """lower_bound(lo, hi) ≤ the network at 200 points of each of 300 random boxes."""
    from grainheat.services.inference.network import read_chain

    chain = read_chain(MODEL, surrogate.input)
    rng = np.random.default_rng(1)
    lo = rng.uniform([0.05, -0.5], [0.3, 0.5], (300, 2))
    hi = lo + rng.uniform(1e-4, 0.1, (300, 2))
    bound = chain.lower_bound(lo, hi)
    for i in range(300):
        points = rng.uniform(lo[i], hi[i], (200, 2))
        assert np.all(bound[i] <= chain(points).min(axis=0) + 1e-12)
    assert surrogate.proof.bound > surrogate.proof.margin > 0


def test_a_graph_the_proof_cannot_bound_is_refused(tmp_path):
    """A network the load check cannot read as a chain of affine maps and monotone
    activations (here x·x, the value times itself) is refused: positivity unproven."""
    onnx = pytest.importorskip("onnx")
    from onnx import TensorProto, helper

    from .helpers import copy_model, save_with_honest_card

    model = copy_model(tmp_path)
    graph = helper.make_graph(
        [helper.make_node("Mul", ["porosity_fabric", "porosity_fabric"], ["square"]),
         helper.make_node("Add", ["square", "one"], ["conductivity"])], "square",
        [helper.make_tensor_value_info("porosity_fabric", TensorProto.FLOAT, ["n", 2])],
        [helper.make_tensor_value_info("conductivity", TensorProto.FLOAT, ["n", 2])],
        [helper.make_tensor("one", TensorProto.FLOAT, [2], [1.0, 1.0])])
    save_with_honest_card(model, helper.make_model(
        graph, opset_imports=[helper.make_opsetid("", 17)]))
    onnx.checker.check_model(str(model))
    with pytest.raises(ModelFileError, match="cannot bound this network"):
        Surrogate(model)


@pytest.mark.parametrize("n", [1, 1000, (1 << 18) + 1, 5 * (1 << 16) + 5])
def test_a_big_json_answer_in_pieces_is_the_same_bytes(n):
    """The hot path encodes answers above 2¹⁸ items column by column in pieces (so the GIL
    turns); the bytes are those of one orjson call over the whole dict."""
    import orjson

    from grainheat.services.inference.route import json_answer

    rng = np.random.default_rng(2)
    tensor, inside = rng.uniform(-1, 300, (n, 3)), rng.random(n) < 0.5
    columns = np.ascontiguousarray(tensor.T)
    whole = orjson.dumps({"kxx": columns[0], "kyy": columns[1], "kxy": columns[2],
                          "inside": inside, "model_sha256": "ab" * 32},
                         option=orjson.OPT_SERIALIZE_NUMPY)
    answer = json_answer(tensor, inside, "ab" * 32)
    assert (answer if isinstance(answer, bytes) else b"".join(answer)) == whole


def test_each_array_is_held_to_the_item_limit_on_its_bytes():
    """The route counts each array's commas chunk by chunk as the body arrives: whatever the
    chunks, the answer of a scan of the whole body (:func:`_scan`)."""
    import random

    from grainheat.services.inference.route import ArrayCounter, column_over

    body = b'{"porosity": [' + b"0.1," * 9 + b'0.1], "fabric": [0, 0], "conductivity": 1}'
    assert column_over(body, 10) is None and column_over(body, 9) == body.index(b"[")
    assert column_over(b"[" * 10 + b"," * 50, 10) is None  # not a request: the parser says
    rng = random.Random(0)
    for _ in range(2000):
        body = bytes(rng.choice(b"[],x") for _ in range(rng.randint(0, 60)))
        limit, i = rng.randint(1, 6), 0
        counter = ArrayCounter(limit)
        while i < len(body):
            step = rng.randint(1, 7)
            counter.feed(body[i:i + step])
            i += step
        assert counter.over == _scan(body, limit), (body, limit)
        assert counter.commas == body.count(b",")


def _scan(body: bytes, limit: int) -> int | None:
    """The reference: the commas between each ``[`` and the next ``]`` of the whole body."""
    if body.count(b"[") > 9:
        return None
    start = body.find(b"[")
    while start >= 0:
        end = body.find(b"]", start)
        end = len(body) if end < 0 else end
        if body.count(b",", start, end) >= limit:
            return start
        start = body.find(b"[", end)
    return None
