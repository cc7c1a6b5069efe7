"""The service takes the model's inputs as its card declares them (issue 21): a model of
(η, f, s, ln p) with an uncertainty output, built by the onnx helper API (no torch), served
and checked against the same weights in numpy; today's (η, f) model unchanged beside it."""
import json
import math
import re

import httpx
import numpy as np
import pytest

from grainheat.clients.api.client import ConductivityClient
from grainheat.services.contracts.card import ModelFileError, ValidityRegion, card_path
from grainheat.services.contracts.wire import BINARY, decode_binary, decode_binary_sd
from grainheat.services.inference.surrogate import (
    MissingInputError,
    OutsideValidityError,
    Surrogate,
)

from .conftest import running_server
from .helpers import GOOD, fabric_rows, post_binary, reseal, rotation
from .state_model import (
    LNP_BOX,
    S_BOX,
    make_weights,
    numpy_network,
    shipped_hull,
    write_state_model,
)

K = 40.0  # W/(m·K)
# float32 network against the float64 reference: inputs rounded to 2⁻²⁴ relative (ln p ≈ 12
# → 1e-6 absolute), weights of O(1), K̃ ≈ 0.5: a few 1e-6 relative
RTOL = 2e-5


@pytest.fixture(scope="module")
def state(tmp_path_factory):
    """(model file, its weights)."""
    return write_state_model(tmp_path_factory.mktemp("state"))


@pytest.fixture(scope="module")
def surrogate(state):
    return Surrogate(state[0])


@pytest.fixture(scope="module")
def state_server(state):
    with running_server("--max-items", "5000", model=state[0]) as url:
        yield url


def _items(n: int = 6, seed: int = 3):
    """η, f (axes), stress rows [n, 3] Pa, all inside the region."""
    rng = np.random.default_rng(seed)
    hull = shipped_hull()
    centre = hull.mean(axis=0)
    t = rng.uniform(0.0, 0.6, n)
    plane = centre + t[:, None] * (hull[rng.integers(0, len(hull), n)] - centre)
    s = rng.uniform(-0.4, 0.4, n)
    p = np.exp(rng.uniform(LNP_BOX[0] + 0.2, LNP_BOX[1] - 0.2, n))
    stress = np.column_stack([p * (1 + s), p * (1 - s), rng.uniform(-0.3, 0.3, n) * p])
    return plane[:, 0], plane[:, 1], stress


def _reference(weights, eta, f, stress, theta=None):
    """(K [n, 3], σ of K [n, 3]) by hand: s and ln p from the stress rotated into the frame
    θ (the axes when None) by R(θ)ᵀ σ R(θ), the network in numpy, K = k·R diag(K̃) Rᵀ and the
    variances rotated with it."""
    n = eta.size
    theta = np.zeros(n) if theta is None else np.broadcast_to(theta, (n,))
    rows, sds = [], []
    for i in range(n):
        r = rotation(theta[i])
        sigma = np.array([[stress[i, 0], stress[i, 2]], [stress[i, 2], stress[i, 1]]])
        local = r.T @ sigma @ r
        x = [eta[i], f[i], (local[0, 0] - local[1, 1]) / (local[0, 0] + local[1, 1]),
             math.log(0.5 * np.trace(sigma))]
        kt, sd = numpy_network(weights, np.array([x]))
        tensor = K * (r @ np.diag(kt[0]) @ r.T)
        rows.append([tensor[0, 0], tensor[1, 1], tensor[0, 1]])
        c, s = math.cos(theta[i]), math.sin(theta[i])
        v1, v2 = (K * sd[0]) ** 2
        sds.append([math.sqrt(c**4 * v1 + s**4 * v2), math.sqrt(s**4 * v1 + c**4 * v2),
                    math.sqrt(c * c * s * s * (v1 + v2))])
    return np.array(rows), np.array(sds)


# ------------------------------------------------------------------ in process

def test_the_state_model_loads_and_answers_its_numpy_twin(state, surrogate):
    model, weights = state
    assert surrogate.columns == ("porosity", "f", "stress_anisotropy", "log_mean_stress")
    assert surrogate.needs_stress and surrogate.uncertainty == "conductivity_sd"
    assert surrogate.request_fields == ["porosity", "fabric", "stress", "conductivity"]
    assert surrogate.proof.bound > surrogate.proof.margin
    eta, f, stress = _items()
    answer = surrogate.evaluate(eta, f, K, stress=stress)
    expected, expected_sd = _reference(weights, eta, f, stress)
    assert answer.inside.all()
    np.testing.assert_allclose(answer.tensor, expected, rtol=RTOL, atol=1e-9)
    np.testing.assert_allclose(answer.sd, expected_sd, rtol=RTOL, atol=1e-9)
    assert np.all(answer.sd >= 0)


def test_rotating_fabric_and_stress_together_rotates_k_and_its_sd(state, surrogate):
    """F and σ turned by θ: K = R K(0) Rᵀ, and σ of K the variances of the principal σ
    rotated (Var Kxx = c⁴σ1² + s⁴σ2², …); against the numpy twin too."""
    _, weights = state
    eta, f, stress = _items(5, seed=7)
    f0 = np.abs(f) + 0.01
    base = surrogate.evaluate(eta, fabric_rows(f0, np.zeros(5)), K, stress=stress)
    theta = np.array([0.3, -1.1, 0.7, 2.0, 1.5707963])
    turned_fabric = fabric_rows(f0, theta)
    turned_stress = []
    for row, t in zip(stress, theta):
        r = rotation(t)
        sigma = r @ np.array([[row[0], row[2]], [row[2], row[1]]]) @ r.T
        turned_stress.append([sigma[0, 0], sigma[1, 1], sigma[0, 1]])
    turned = surrogate.evaluate(eta, turned_fabric, K, stress=np.array(turned_stress))
    for i, t in enumerate(theta):
        r = rotation(t)
        k0 = np.array([[base.tensor[i, 0], base.tensor[i, 2]],
                       [base.tensor[i, 2], base.tensor[i, 1]]])
        k1 = r @ k0 @ r.T
        np.testing.assert_allclose(turned.tensor[i], [k1[0, 0], k1[1, 1], k1[0, 1]],
                                   rtol=1e-5, atol=1e-5 * K)
        v1, v2 = base.sd[i, 0] ** 2, base.sd[i, 1] ** 2  # the principal σ (θ = 0)
        c, s = math.cos(t), math.sin(t)
        np.testing.assert_allclose(turned.sd[i], np.sqrt([c**4 * v1 + s**4 * v2,
                                                           s**4 * v1 + c**4 * v2,
                                                           c * c * s * s * (v1 + v2)]),
                                   rtol=1e-4, atol=1e-6 * K)
    expected, expected_sd = _reference(weights, eta, f0, np.array(turned_stress), theta)
    np.testing.assert_allclose(turned.tensor, expected, rtol=RTOL, atol=1e-5 * K)
    np.testing.assert_allclose(turned.sd, expected_sd, rtol=1e-4, atol=1e-6 * K)


def test_missing_or_malformed_stress_is_refused_in_process(surrogate):
    eta, f, stress = _items(3)
    with pytest.raises(MissingInputError, match="needs 'stress' per item"):
        surrogate.evaluate(eta, f, K)
    with pytest.raises(ValueError, match=r"\[3, 3\]"):
        surrogate.evaluate(eta, f, K, stress=stress[:2])
    bad = stress.copy()
    bad[1, :2] = [-1.0, -2.0]
    with pytest.raises(ValueError, match=r"p = .* > 0 .*items \[1\]"):
        surrogate.evaluate(eta, f, K, stress=bad)


def test_outside_counts_every_column_and_clamp_clips_to_the_box(state, surrogate):
    """(η, f) inside the hull but s or ln p beyond the box: outside; clamp answers at the
    point clipped to the box, reject names the items."""
    _, weights = state
    eta, f, stress = _items(3)
    p = 0.5 * (stress[:, 0] + stress[:, 1])
    s_out = S_BOX[1] + 0.3
    stress[0] = [p[0] * (1 + s_out), p[0] * (1 - s_out), 0.0]  # s beyond the box
    big = math.exp(LNP_BOX[1] + 1.0)
    stress[1] = [big, big, 0.0]  # ln p beyond the box
    answer = surrogate.evaluate(eta, f, K, "clamp", stress=stress)
    assert answer.inside.tolist() == [False, False, True]
    x = np.column_stack([eta, f, [S_BOX[1], 0.0, (stress[2, 0] - stress[2, 1])
                                  / (stress[2, 0] + stress[2, 1])],
                         [math.log(p[0]), LNP_BOX[1], math.log(p[2])]])
    kt, _ = numpy_network(weights, x)
    np.testing.assert_allclose(answer.tensor[:, :2], K * kt, rtol=RTOL)
    with pytest.raises(OutsideValidityError) as err:
        surrogate.evaluate(eta, f, K, "reject", stress=stress)
    assert err.value.items.tolist() == [0, 1]
    region = ValidityRegion.from_card(surrogate.card)
    assert region.contains_inputs(x).tolist() == [True] * 3
    assert region.contains_inputs(np.column_stack([eta, f, [s_out, 0, 0], x[:, 3]])
                                  ).tolist() == [False, True, True]


def test_pack_state_is_its_numpy_reference(surrogate):
    """The kernel's columns are s = (cos 2θ (σxx − σyy) + 2 sin 2θ σxy)/(σxx + σyy) and
    ln p, and its flags the hull test and the box of the other columns."""
    from grainheat.services.inference.kernels import pack_state

    rng = np.random.default_rng(11)
    n = 500
    hull = shipped_hull()
    eta = rng.uniform(hull[:, 0].min() - 0.01, hull[:, 0].max() + 0.01, n)
    f = rng.uniform(hull[:, 1].min() - 0.02, hull[:, 1].max() + 0.02, n)
    p = np.exp(rng.uniform(LNP_BOX[0] - 0.5, LNP_BOX[1] + 0.5, n))
    stress = np.column_stack([p * rng.uniform(0.2, 1.8, n), p * rng.uniform(0.2, 1.8, n),
                              p * rng.uniform(-0.5, 0.5, n)])
    stress[:, 1] = 2 * p - stress[:, 0]
    angle = rng.uniform(-1.6, 1.6, n)
    region = ValidityRegion.from_card(surrogate.card)
    normal, offset = region.half_planes()
    low, high = region.box_min.astype(float), region.box_max.astype(float)
    codes = np.array([0, 1, 2, 3], dtype=np.int64)
    for cos2, sin2, frame in ((np.cos(2 * angle), np.sin(2 * angle), angle),
                              (np.ones(1), np.zeros(1), np.zeros(n))):
        x = np.empty((n, 4), np.float32)
        inside = np.empty(n, bool)
        outside = pack_state(eta, f, cos2, sin2, stress, np.zeros(1), codes, normal, offset,
                             low, high, x, inside)
        c2, s2 = np.cos(2 * frame), np.sin(2 * frame)
        s = (c2 * (stress[:, 0] - stress[:, 1]) + 2 * s2 * stress[:, 2]) / (2 * p)
        reference = np.column_stack([eta, f, s, np.log(p)])
        np.testing.assert_allclose(x, reference.astype(np.float32), rtol=1e-6)
        expected = region.contains_inputs(reference)
        assert inside.tolist() == expected.tolist() and outside == int((~expected).sum())
        assert 0 < outside < n


def test_the_chain_reader_follows_the_first_output_only(state):
    """The σ branch (members' outputs, Sub from the first output, Sum, Sqrt: no chain) is
    not read; the chain is the fused d–48–2 network of the first output."""
    from grainheat.services.inference.network import read_chain

    model, weights = state
    chain = read_chain(model, "state", 4)
    assert chain.inputs == 4 and chain.outputs == 2
    assert [layer for layer in chain.layers if isinstance(layer, str)] == ["Tanh"]
    eta, f, stress = _items(20)
    x = np.column_stack([eta, f, np.zeros(20), np.full(20, 11.0)])
    np.testing.assert_allclose(chain(x), numpy_network(weights, x)[0], rtol=1e-6)


def test_a_card_with_an_unknown_column_is_refused_at_load(tmp_path):
    model, _ = write_state_model(tmp_path, columns=["porosity", "f", "stress_anisotropy",
                                                    "temperature"])
    with pytest.raises(ModelFileError, match=r"inputs.columns names \['temperature'\]"):
        Surrogate(model)


@pytest.mark.parametrize("columns, message", [
    (["f", "porosity", "stress_anisotropy", "log_mean_stress"], "must start with"),
    (["porosity", "f", "log_mean_stress", "log_mean_stress"], "name each column once"),
    (["porosity", "f", "stress_anisotropy"], "box_min has 4 values for the 3"),
])
def test_a_card_whose_columns_do_not_fit_is_refused(tmp_path, columns, message):
    model, _ = write_state_model(tmp_path, columns=columns)
    with pytest.raises(ModelFileError, match=re.escape(message)):
        Surrogate(model)


def test_the_proof_refuses_a_state_network_negative_inside_its_region(tmp_path):
    """K̃xx < 0 where ln p is in the top tenth of the box, positive at every probe and far
    from them: the bound over 4-D cells finds it (a witness with ln p near the top)."""
    weights = make_weights(shipped_hull(), negative_corner=True)
    model, _ = write_state_model(tmp_path, weights)
    with pytest.raises(ModelFileError, match="inside its validity region") as err:
        Surrogate(model)
    text = str(err.value)
    assert "log_mean_stress" in text
    lnp = float(text.split("= (")[2].split(")")[0].split(",")[3])
    assert lnp > LNP_BOX[0] + 0.85 * (LNP_BOX[1] - LNP_BOX[0])


def test_a_card_without_its_uncertainty_output_is_refused(tmp_path):
    """The card says σ, the graph has one output: refused naming the outputs."""
    model, _ = write_state_model(tmp_path, uncertainty=False)
    reseal(model, lambda card: card.__setitem__("uncertainty", {"output": "conductivity_sd"}))
    assert json.loads(card_path(model).read_text())["uncertainty"]
    with pytest.raises(ModelFileError, match="2 outputs"):
        Surrogate(model)


def test_a_state_model_without_sd_answers_no_sd(tmp_path):
    model, _ = write_state_model(tmp_path, uncertainty=False)
    surrogate = Surrogate(model)
    eta, f, stress = _items(2)
    assert surrogate.evaluate(eta, f, K, stress=stress).sd is None


# ------------------------------------------------------------------ over HTTP

def test_a_json_request_with_stress_is_answered_as_the_numpy_twin(state, state_server):
    _, weights = state
    eta, f, stress = _items()
    r = httpx.post(state_server + "/v1/conductivity", json={
        "porosity": eta.tolist(), "fabric": f.tolist(), "conductivity": K,
        "stress": stress.tolist()})
    assert r.status_code == 200, r.text
    body = r.json()
    expected, expected_sd = _reference(weights, eta, f, stress)
    np.testing.assert_allclose(np.column_stack([body["kxx"], body["kyy"], body["kxy"]]),
                               expected, rtol=RTOL, atol=1e-9)
    np.testing.assert_allclose(body["k_sd"], expected_sd, rtol=RTOL, atol=1e-9)
    assert all(v >= 0 for row in body["k_sd"] for v in row) and all(body["inside"])
    columns = httpx.post(state_server + "/v1/conductivity", json={
        "porosity": eta.tolist(), "fabric": f.tolist(), "conductivity": K,
        "stress_xx": stress[:, 0].tolist(), "stress_yy": stress[:, 1].tolist(),
        "stress_xy": stress[:, 2].tolist()}).json()
    assert columns == body


def test_binary_and_the_client_carry_stress_and_sd(state, state_server):
    _, weights = state
    eta, f, stress = _items(7)
    fab = fabric_rows(np.abs(f), np.linspace(0, 1, 7))
    r = post_binary(state_server, {"porosity": eta, "fabric_xx": fab[:, 0],
                                   "fabric_yy": fab[:, 1], "fabric_xy": fab[:, 2],
                                   "stress_xx": stress[:, 0], "stress_yy": stress[:, 1],
                                   "stress_xy": stress[:, 2]}, K)
    assert r.status_code == 200, r.text
    assert r.headers["x-grainheat-columns"] == "kxx,kyy,kxy,inside,kxx_sd,kyy_sd,kxy_sd"
    assert len(r.content) == 49 * 7
    tensor, inside = decode_binary(r.content, 7)
    sd = decode_binary_sd(r.content, 7)
    with ConductivityClient(state_server, binary_from=1) as binary, \
            ConductivityClient(state_server, binary_from=10**9) as as_json:
        a = binary.conductivity(eta, fab, K, stress=stress)
        b = as_json.conductivity(eta, fab, K, stress=stress)
        assert binary.readiness()["request_fields"] == ["porosity", "fabric", "stress",
                                                        "conductivity"]
        assert binary.readiness()["k_sd"] is True
    np.testing.assert_array_equal(a.conductivity, tensor)
    np.testing.assert_array_equal(a.k_sd, sd)
    np.testing.assert_allclose(b.conductivity, tensor, rtol=1e-15)
    np.testing.assert_allclose(b.k_sd, sd, rtol=1e-15)
    assert inside.all() and np.all(sd >= 0) and np.any(sd[:, 2] > 0)


def test_a_missing_stress_is_a_422_naming_it(state_server):
    eta, f, _ = _items(2)
    r = httpx.post(state_server + "/v1/conductivity", json={
        "porosity": eta.tolist(), "fabric": f.tolist(), "conductivity": K})
    assert r.status_code == 422
    assert r.json()["detail"] == ("this model needs 'stress' per item (its inputs: porosity, "
                                  "f, stress_anisotropy, log_mean_stress)")
    r = post_binary(state_server, {"porosity": eta, "fabric": f}, K)
    assert r.status_code == 422 and "needs 'stress'" in r.json()["detail"]
    r = httpx.post(state_server + "/v1/conductivity", content=GOOD,
                   headers={"content-type": "application/json"})
    assert r.status_code == 422 and "'stress'" in r.json()["detail"]


@pytest.mark.parametrize("change, expect", [
    (lambda s: s[:2], "stress: 2 rows, but porosity has 3"),
    (lambda s: [row[:2] for row in s], "stress.0"),
    (lambda s: [[-1.0, -1.0, 0.0]] + s[1:], "must be > 0 Pa (compression positive); not at "
                                            "items [0]"),
    (lambda s: {"stress_xx": [1e5] * 3, "stress_yy": [1e5] * 3}, "all of"),
    (lambda s: {"stress_xx": [1e5] * 2, "stress_yy": [1e5] * 3, "stress_xy": [0.0] * 3},
     "stress_xx: 2 values, but porosity has 3"),
])
def test_a_wrong_stress_is_a_422_naming_it(state_server, change, expect):
    eta, f, stress = _items(3)
    body = {"porosity": eta.tolist(), "fabric": f.tolist(), "conductivity": K}
    changed = change(stress.tolist())
    body.update(changed if isinstance(changed, dict) else {"stress": changed})
    r = httpx.post(state_server + "/v1/conductivity", json=body)
    assert r.status_code == 422 and expect in r.json()["detail"], r.text


def test_a_wrong_binary_stress_is_a_422_or_400(state_server):
    eta, f, stress = _items(3)
    stress[2, 1] = np.nan
    cols = {"porosity": eta, "fabric": f, "stress_xx": stress[:, 0],
            "stress_yy": stress[:, 1], "stress_xy": stress[:, 2]}
    r = post_binary(state_server, cols, K)
    assert r.status_code == 422 and "stress_yy: not finite" in r.json()["detail"]
    assert "items [2]" in r.json()["detail"]
    r = post_binary(state_server, {"porosity": eta, "fabric": f, "stress_xx": stress[:, 0]},
                    K)
    assert r.status_code == 400 and "X-Grainheat-Columns" in r.json()["detail"]


def test_reject_and_flags_count_the_stress_columns_over_http(state_server):
    eta, f, stress = _items(3)
    big = math.exp(LNP_BOX[1] + 1.0)
    stress[1] = [big, big, 0.0]
    body = {"porosity": eta.tolist(), "fabric": f.tolist(), "conductivity": K,
            "stress": stress.tolist()}
    r = httpx.post(state_server + "/v1/conductivity", json=body)
    assert r.status_code == 200 and r.json()["inside"] == [True, False, True]
    r = httpx.post(state_server + "/v1/conductivity", json={**body, "outside": "reject"})
    assert r.status_code == 422 and "[1]" in r.json()["detail"]


def test_the_eta_f_model_takes_todays_requests_and_ignores_a_stress(server):
    """The shipped (η, f) model: the answer with a stress is the answer without; no k_sd;
    /readyz says it needs no stress; a malformed stress is still a 422."""
    body = {"porosity": [0.13, 0.15], "fabric": [0.0, 0.05], "conductivity": 100}
    plain = httpx.post(server + "/v1/conductivity", json=body).json()
    assert "k_sd" not in plain
    stressed = httpx.post(server + "/v1/conductivity", json={
        **body, "stress": [[1e5, 2e5, 0.0], [3e5, 1e5, 1e4]]}).json()
    assert stressed == plain
    ready = httpx.get(server + "/readyz").json()
    assert ready["inputs"] == ["porosity", "f"] and ready["k_sd"] is False
    assert ready["request_fields"] == ["porosity", "fabric", "conductivity"]
    r = httpx.post(server + "/v1/conductivity", json={**body, "stress": [[1e5, 2e5, 0.0]]})
    assert r.status_code == 422 and "stress: 1 rows" in r.json()["detail"]
    r = post_binary(server, {"porosity": [0.13], "fabric": [0.0], "stress_xx": [1e5],
                             "stress_yy": [1e5], "stress_xy": [0.0]}, 100.0)
    assert r.status_code == 200 and r.headers["x-grainheat-columns"] == "kxx,kyy,kxy,inside"
    assert len(r.content) == 25


def test_the_openapi_document_has_the_optional_fields(server):
    spec = httpx.get(server + "/openapi.json").json()
    request = spec["components"]["schemas"]["ConductivityRequest"]
    assert {"stress", "stress_xx", "stress_yy", "stress_xy"} <= set(request["properties"])
    assert "stress" not in request.get("required", [])
    assert "k_sd" in spec["components"]["schemas"]["ConductivityResponse"]["properties"]
    assert BINARY in spec["paths"]["/v1/conductivity"]["post"]["requestBody"]["content"]


def test_a_parser_process_carries_the_stress():
    """Big JSON bodies are parsed in another process: the stress comes back with the batch
    (and no stress where the body has none)."""
    from grainheat.services.inference.parsing import _Parser

    eta, f, stress = _items(4)
    parser = _Parser(100)
    try:
        body = json.dumps({"porosity": eta.tolist(), "fabric": f.tolist(), "conductivity": K,
                           "stress": stress.tolist()}).encode()
        batch = parser.exchange([body[:10], body[10:]])
        np.testing.assert_array_equal(batch.stress, stress)
        np.testing.assert_array_equal(batch.porosity, eta)
        assert parser.exchange([GOOD]).stress is None
    finally:
        parser.close()


def test_an_isotropic_fabric_takes_the_stress_frame(surrogate):
    """F = I/2 has no frame of its own: the stress's principal frame is taken, so a turned
    stress gives the turned K (and s ≥ 0 there: the same K as the stress's own axes)."""
    p, s = 2e5, 0.3
    base = surrogate.evaluate([0.14], [[0.5, 0.5, 0.0]], K,
                              stress=[[p * (1 + s), p * (1 - s), 0.0]]).tensor[0]
    for t in (0.4, -1.0, 2.2):
        r = rotation(t)
        sigma = r @ np.diag([p * (1 + s), p * (1 - s)]) @ r.T
        got = surrogate.evaluate([0.14], [[0.5, 0.5, 0.0]], K,
                                 stress=[[sigma[0, 0], sigma[1, 1], sigma[0, 1]]]).tensor[0]
        k1 = r @ np.array([[base[0], base[2]], [base[2], base[1]]]) @ r.T
        np.testing.assert_allclose(got, [k1[0, 0], k1[1, 1], k1[0, 1]], rtol=1e-5,
                                   atol=1e-5 * K)


@pytest.mark.parametrize("n", [3, (1 << 18) + 1])
def test_a_json_answer_with_k_sd_in_pieces_is_the_same_bytes(n):
    """k_sd rows after model_sha256; above 2¹⁸ items in pieces, the same bytes as one orjson
    call over the whole dict."""
    import orjson

    from grainheat.services.inference.route import json_answer

    rng = np.random.default_rng(5)
    tensor, inside, sd = rng.uniform(0, 300, (n, 3)), rng.random(n) < 0.5, rng.random((n, 3))
    columns = np.ascontiguousarray(tensor.T)
    whole = orjson.dumps({"kxx": columns[0], "kyy": columns[1], "kxy": columns[2],
                          "inside": inside, "model_sha256": "ab" * 32, "k_sd": sd},
                         option=orjson.OPT_SERIALIZE_NUMPY)
    answer = json_answer(tensor, inside, "ab" * 32, sd)
    assert (answer if isinstance(answer, bytes) else b"".join(answer)) == whole
