"""The coordination z = 2 n_c / n_d (contacts per disk) as a fifth known input column: a model
of (η, f, s, ln p, z) with an uncertainty output (the lead's shipped model has exactly these
columns) and one of (η, f, z), built by the onnx helper API (no torch) as in
``state_model.py``, served and checked against the same weights in numpy; older models ignore
a coordination sent."""
import json
import math

import httpx
import numpy as np
import pytest

from grainheat.clients.api.client import AsyncConductivityClient, ConductivityClient
from grainheat.services.contracts.card import COLUMNS, ModelFileError, ValidityRegion
from grainheat.services.contracts.wire import REQUEST_LAYOUTS, decode_binary, decode_binary_sd
from grainheat.services.inference.surrogate import (
    MissingInputError,
    OutsideValidityError,
    Surrogate,
)

from .conftest import running_server
from .helpers import fabric_rows, post_binary, rotation
from .state_model import (
    LNP_BOX,
    WITH_Z,
    Z_BOX,
    make_weights,
    numpy_network,
    shipped_hull,
    write_state_model,
)

pytest.importorskip("onnx")

K = 40.0  # W/(m·K)
RTOL = 2e-5  # float32 network against the float64 reference (test_state_inputs.py)
ETA_F_Z = ["porosity", "f", "coordination"]


@pytest.fixture(scope="module")
def five(tmp_path_factory):
    """(model file, weights) of (η, f, s, ln p, z) with σ."""
    return write_state_model(tmp_path_factory.mktemp("five"), inputs=WITH_Z, seed=4)


@pytest.fixture(scope="module")
def three(tmp_path_factory):
    """(model file, weights) of (η, f, z) without σ."""
    return write_state_model(tmp_path_factory.mktemp("three"), inputs=ETA_F_Z,
                             uncertainty=False, seed=5)


@pytest.fixture(scope="module")
def surrogate(five):
    return Surrogate(five[0])


@pytest.fixture(scope="module")
def five_server(five):
    with running_server("--max-items", "5000", model=five[0]) as url:
        yield url


def _items(n: int = 6, seed: int = 3):
    """η, f (axes), stress rows [n, 3] Pa and z [n], all inside the region."""
    rng = np.random.default_rng(seed)
    hull = shipped_hull()
    centre = hull.mean(axis=0)
    t = rng.uniform(0.0, 0.6, n)
    plane = centre + t[:, None] * (hull[rng.integers(0, len(hull), n)] - centre)
    s = rng.uniform(-0.4, 0.4, n)
    p = np.exp(rng.uniform(LNP_BOX[0] + 0.2, LNP_BOX[1] - 0.2, n))
    stress = np.column_stack([p * (1 + s), p * (1 - s), rng.uniform(-0.3, 0.3, n) * p])
    z = rng.uniform(Z_BOX[0] + 0.1, Z_BOX[1] - 0.1, n)
    return plane[:, 0], plane[:, 1], stress, z


def _reference(weights, columns, eta, f, stress, z, theta=None):
    """(K [n, 3], σ of K [n, 3]) by hand: each column of ``columns`` worked out from its
    definition (s of the stress rotated into the frame θ, ln p, z as given), the network in
    numpy, K = k·R diag(K̃) Rᵀ and the variances rotated with it."""
    n = eta.size
    theta = np.zeros(n) if theta is None else np.broadcast_to(theta, (n,))
    rows, sds = [], []
    for i in range(n):
        r = rotation(theta[i])
        x = {"porosity": eta[i], "f": f[i], "coordination": z[i]}
        if stress is not None:
            sigma = np.array([[stress[i, 0], stress[i, 2]], [stress[i, 2], stress[i, 1]]])
            local = r.T @ sigma @ r
            x["stress_anisotropy"] = (local[0, 0] - local[1, 1]) / (local[0, 0] + local[1, 1])
            x["log_mean_stress"] = math.log(0.5 * np.trace(sigma))
        kt, sd = numpy_network(weights, np.array([[x[c] for c in columns]]))
        tensor = K * (r @ np.diag(kt[0]) @ r.T)
        rows.append([tensor[0, 0], tensor[1, 1], tensor[0, 1]])
        c, s = math.cos(theta[i]), math.sin(theta[i])
        v1, v2 = (K * sd[0]) ** 2
        sds.append([math.sqrt(c**4 * v1 + s**4 * v2), math.sqrt(s**4 * v1 + c**4 * v2),
                    math.sqrt(c * c * s * s * (v1 + v2))])
    return np.array(rows), np.array(sds)


# ------------------------------------------------------------------ the card and the load

def test_coordination_is_the_fifth_known_column():
    assert COLUMNS == ("porosity", "f", "stress_anisotropy", "log_mean_stress", "coordination")
    assert ("porosity", "fabric", "stress_xx", "stress_yy", "stress_xy", "coordination",
            "conductivity") in REQUEST_LAYOUTS
    assert REQUEST_LAYOUTS[:4] == (
        ("porosity", "fabric", "conductivity"),
        ("porosity", "fabric_xx", "fabric_yy", "fabric_xy", "conductivity"),
        ("porosity", "fabric", "stress_xx", "stress_yy", "stress_xy", "conductivity"),
        ("porosity", "fabric_xx", "fabric_yy", "fabric_xy", "stress_xx", "stress_yy",
         "stress_xy", "conductivity"))  # the layouts before the coordination, unchanged
    assert len(REQUEST_LAYOUTS) == 8
    assert all(layout[-1] == "conductivity" for layout in REQUEST_LAYOUTS)


def test_the_five_column_model_loads_is_proven_and_answers_its_numpy_twin(five, surrogate):
    _, weights = five
    assert surrogate.columns == tuple(WITH_Z)
    assert surrogate.needs_stress and surrogate.needs_coordination
    assert surrogate.request_fields == ["porosity", "fabric", "stress", "coordination",
                                        "conductivity"]
    # the proof over the (η, f) hull × the box of (s, ln p, z): 32·32·4³ start cells, few
    # split, a reasonable count
    assert surrogate.proof.bound > surrogate.proof.margin
    assert surrogate.proof.cells < 200_000
    eta, f, stress, z = _items()
    answer = surrogate.evaluate(eta, f, K, stress=stress, coordination=z)
    expected, expected_sd = _reference(weights, WITH_Z, eta, f, stress, z)
    assert answer.inside.all()
    np.testing.assert_allclose(answer.tensor, expected, rtol=RTOL, atol=1e-9)
    np.testing.assert_allclose(answer.sd, expected_sd, rtol=RTOL, atol=1e-9)
    tensor, inside = surrogate.conductivity(eta, f, K, stress=stress, coordination=z)
    np.testing.assert_array_equal(tensor, answer.tensor)
    # z matters: another z, another K
    other = surrogate.evaluate(eta, f, K, stress=stress, coordination=z + 0.3).tensor
    assert np.all(np.abs(other[:, :2] - answer.tensor[:, :2]) > 1e-9)


def test_a_rotated_fabric_and_stress_with_z_rotate_k(five, surrogate):
    """z is a count: it does not turn; with F and σ turned by θ, K = R K(0) Rᵀ and the
    numpy twin agrees."""
    _, weights = five
    eta, f, stress, z = _items(5, seed=8)
    f0 = np.abs(f) + 0.01
    theta = np.array([0.3, -1.1, 0.7, 2.0, 1.5707963])
    turned_stress = []
    for row, t in zip(stress, theta):
        r = rotation(t)
        sigma = r @ np.array([[row[0], row[2]], [row[2], row[1]]]) @ r.T
        turned_stress.append([sigma[0, 0], sigma[1, 1], sigma[0, 1]])
    turned_stress = np.array(turned_stress)
    base = surrogate.evaluate(eta, fabric_rows(f0, np.zeros(5)), K, stress=stress,
                              coordination=z)
    turned = surrogate.evaluate(eta, fabric_rows(f0, theta), K, stress=turned_stress,
                                coordination=z)
    for i, t in enumerate(theta):
        r = rotation(t)
        k1 = r @ np.array([[base.tensor[i, 0], base.tensor[i, 2]],
                           [base.tensor[i, 2], base.tensor[i, 1]]]) @ r.T
        np.testing.assert_allclose(turned.tensor[i], [k1[0, 0], k1[1, 1], k1[0, 1]],
                                   rtol=1e-5, atol=1e-5 * K)
    expected, expected_sd = _reference(weights, WITH_Z, eta, f0, turned_stress, z, theta)
    np.testing.assert_allclose(turned.tensor, expected, rtol=RTOL, atol=1e-5 * K)
    np.testing.assert_allclose(turned.sd, expected_sd, rtol=1e-4, atol=1e-6 * K)


def test_an_eta_f_z_model_needs_no_stress(three):
    """(η, f, z): no stress column, so no stress needed (one sent is ignored); the fabric
    tensor's frame turns K and z stays."""
    model, weights = three
    surrogate = Surrogate(model)
    assert surrogate.columns == tuple(ETA_F_Z) and surrogate.uncertainty is None
    assert not surrogate.needs_stress and surrogate.needs_coordination
    assert surrogate.request_fields == ["porosity", "fabric", "coordination", "conductivity"]
    assert surrogate.proof.bound > surrogate.proof.margin
    eta, f, stress, z = _items(5, seed=9)
    answer = surrogate.evaluate(eta, f, K, coordination=z)
    assert answer.sd is None and answer.inside.all()
    expected, _ = _reference(weights, ETA_F_Z, eta, f, None, z)
    np.testing.assert_allclose(answer.tensor, expected, rtol=RTOL, atol=1e-9)
    np.testing.assert_array_equal(
        surrogate.evaluate(eta, f, K, stress=stress, coordination=z).tensor, answer.tensor)
    theta = np.linspace(-1.2, 1.4, 5)
    f0 = np.abs(f) + 0.01
    turned = surrogate.evaluate(eta, fabric_rows(f0, theta), K, coordination=z).tensor
    expected, _ = _reference(weights, ETA_F_Z, eta, f0, None, z, theta)
    np.testing.assert_allclose(turned, expected, rtol=RTOL, atol=1e-5 * K)
    with pytest.raises(MissingInputError, match="needs 'coordination' per item") as err:
        surrogate.evaluate(eta, f, K, stress=stress)
    assert err.value.field == "coordination"


def test_missing_or_malformed_coordination_is_refused_in_process(surrogate):
    eta, f, stress, z = _items(3)
    with pytest.raises(MissingInputError) as err:
        surrogate.evaluate(eta, f, K, stress=stress)
    assert str(err.value) == ("this model needs 'coordination' per item (its inputs: "
                              "porosity, f, stress_anisotropy, log_mean_stress, coordination)")
    assert err.value.field == "coordination"
    with pytest.raises(MissingInputError, match="needs 'stress'") as err:
        surrogate.evaluate(eta, f, K, coordination=z)
    assert err.value.field == "stress"
    with pytest.raises(ValueError, match=r"coordination: 3 items need \[3\]"):
        surrogate.evaluate(eta, f, K, stress=stress, coordination=z[:2])
    for bad, message in ((-0.5, r"≥ 0 .*items \[1\]"), (np.nan, r"not finite .*items \[1\]"),
                         (np.inf, r"not finite .*items \[1\]")):
        zz = z.copy()
        zz[1] = bad
        with pytest.raises(ValueError, match=message):
            surrogate.evaluate(eta, f, K, stress=stress, coordination=zz)
    # z = 0 (a region of rattlers) is a coordination, outside this model's box
    zz = z.copy()
    zz[0] = 0.0
    assert surrogate.evaluate(eta, f, K, stress=stress, coordination=zz).inside.tolist() == [
        False, True, True]


def test_outside_counts_z_and_clamp_clips_it_to_the_box(five, surrogate):
    _, weights = five
    eta, f, stress, z = _items(3)
    z = z.copy()
    z[0], z[2] = Z_BOX[1] + 1.0, Z_BOX[0] - 0.5
    answer = surrogate.evaluate(eta, f, K, "clamp", stress=stress, coordination=z)
    assert answer.inside.tolist() == [False, True, False]
    expected, _ = _reference(weights, WITH_Z, eta, f, stress, np.clip(z, *Z_BOX))
    np.testing.assert_allclose(answer.tensor, expected, rtol=RTOL, atol=1e-9)
    with pytest.raises(OutsideValidityError) as err:
        surrogate.evaluate(eta, f, K, "reject", stress=stress, coordination=z)
    assert err.value.items.tolist() == [0, 2]
    region = ValidityRegion.from_card(surrogate.card)
    assert region.dimensions == 5
    x = np.column_stack([eta, f, np.zeros(3), np.full(3, 11.0), z])
    assert region.contains_inputs(x).tolist() == [False, True, False]


def test_pack_state_fills_z_as_given(surrogate):
    """Codes (0, 1, 2, 3, 4) and (0, 1, 4): z is the column as given (a placeholder stress
    is never read for the second) and the box holds it."""
    from grainheat.services.inference.kernels import pack_state

    rng = np.random.default_rng(12)
    n = 400
    hull = shipped_hull()
    eta = rng.uniform(hull[:, 0].min(), hull[:, 0].max(), n)
    f = rng.uniform(hull[:, 1].min(), hull[:, 1].max(), n)
    p = np.exp(rng.uniform(LNP_BOX[0], LNP_BOX[1], n))
    stress = np.column_stack([p * 1.2, p * 0.8, 0.05 * p])
    z = rng.uniform(Z_BOX[0] - 0.5, Z_BOX[1] + 0.5, n)
    region = ValidityRegion.from_card(surrogate.card)
    normal, offset = region.half_planes()
    low, high = region.box_min.astype(float), region.box_max.astype(float)
    s = (stress[:, 0] - stress[:, 1]) / (2 * p)
    for codes, reference, arg in (
            ([0, 1, 2, 3, 4], np.column_stack([eta, f, s, np.log(p), z]), stress),
            ([0, 1, 4], np.column_stack([eta, f, z]), np.ones((1, 3)))):
        d = len(codes)
        keep = [0, 1] + [2 + [2, 3, 4].index(c) for c in codes[2:]]
        lo, hi = low[keep], high[keep]
        x = np.empty((n, d), np.float32)
        inside = np.empty(n, bool)
        outside = pack_state(eta, f, np.ones(1), np.zeros(1), arg, z,
                             np.array(codes, dtype=np.int64), normal, offset, lo, hi, x, inside)
        np.testing.assert_allclose(x, reference.astype(np.float32), rtol=1e-6)
        expected = region.contains(reference[:, :2]) & np.all(
            (reference[:, 2:] >= lo[2:]) & (reference[:, 2:] <= hi[2:]), axis=1)
        assert inside.tolist() == expected.tolist() and outside == int((~expected).sum())
        assert 0 < outside < n


@pytest.mark.parametrize("column", ["coordination", "log_mean_stress"])
def test_the_proof_refuses_a_five_column_network_negative_inside_its_region(tmp_path, column):
    """K̃xx < 0 where z (or ln p) is in the top tenth of its box, positive at every probe:
    the bound over 5-D cells (32 children a split) runs out of budget before a cell centre
    comes near, and the worst cells' corners give the witness."""
    weights = make_weights(shipped_hull(), negative_corner=True, columns=WITH_Z,
                           negative_column=column)
    model, _ = write_state_model(tmp_path, weights, inputs=WITH_Z)
    with pytest.raises(ModelFileError, match="inside its validity region") as err:
        Surrogate(model)
    text = str(err.value)
    assert "(η, f, stress_anisotropy, log_mean_stress, coordination)" in text
    point = [float(v) for v in text.split("= (")[2].split(")")[0].split(",")]
    lo, hi = (Z_BOX if column == "coordination" else LNP_BOX)
    assert point[WITH_Z.index(column)] > lo + 0.85 * (hi - lo)


# ------------------------------------------------------------------ over HTTP

def test_a_json_request_with_coordination_is_answered_as_the_numpy_twin(five, five_server):
    _, weights = five
    eta, f, stress, z = _items()
    body = {"porosity": eta.tolist(), "fabric": f.tolist(), "conductivity": K,
            "stress": stress.tolist(), "coordination": z.tolist()}
    r = httpx.post(five_server + "/v1/conductivity", json=body)
    assert r.status_code == 200, r.text
    answer = r.json()
    expected, expected_sd = _reference(weights, WITH_Z, eta, f, stress, z)
    np.testing.assert_allclose(np.column_stack([answer["kxx"], answer["kyy"], answer["kxy"]]),
                               expected, rtol=RTOL, atol=1e-9)
    np.testing.assert_allclose(answer["k_sd"], expected_sd, rtol=RTOL, atol=1e-9)
    # every column of the request at once (nine arrays): the numpy twin's answer too
    fab = fabric_rows(np.abs(f), np.zeros(6))
    wide = {"porosity": eta.tolist(), "fabric_xx": fab[:, 0].tolist(),
            "fabric_yy": fab[:, 1].tolist(), "fabric_xy": fab[:, 2].tolist(),
            "conductivity": [K] * 6, "stress_xx": stress[:, 0].tolist(),
            "stress_yy": stress[:, 1].tolist(), "stress_xy": stress[:, 2].tolist(),
            "coordination": z.tolist()}
    r = httpx.post(five_server + "/v1/conductivity", json=wide)
    assert r.status_code == 200, r.text
    expected, _ = _reference(weights, WITH_Z, eta, np.abs(f), stress, z)
    np.testing.assert_allclose(r.json()["kxx"], expected[:, 0], rtol=RTOL)
    ready = httpx.get(five_server + "/readyz").json()
    assert ready["inputs"] == WITH_Z
    assert ready["request_fields"] == ["porosity", "fabric", "stress", "coordination",
                                       "conductivity"]


def test_binary_and_the_clients_carry_coordination(five, five_server):
    _, weights = five
    eta, f, stress, z = _items(7)
    fab = fabric_rows(np.abs(f), np.linspace(0, 1, 7))
    r = post_binary(five_server, {"porosity": eta, "fabric_xx": fab[:, 0],
                                  "fabric_yy": fab[:, 1], "fabric_xy": fab[:, 2],
                                  "stress_xx": stress[:, 0], "stress_yy": stress[:, 1],
                                  "stress_xy": stress[:, 2], "coordination": z}, K)
    assert r.status_code == 200, r.text
    assert len(r.content) == 49 * 7
    tensor, inside = decode_binary(r.content, 7)
    sd = decode_binary_sd(r.content, 7)
    assert inside.all() and np.any(tensor[:, 2] != 0)
    simple = post_binary(five_server, {"porosity": eta, "fabric": f,
                                       "stress_xx": stress[:, 0], "stress_yy": stress[:, 1],
                                       "stress_xy": stress[:, 2], "coordination": z}, K)
    expected, _ = _reference(weights, WITH_Z, eta, f, stress, z)
    np.testing.assert_allclose(decode_binary(simple.content, 7)[0], expected, rtol=RTOL,
                               atol=1e-9)
    with ConductivityClient(five_server, binary_from=1) as binary, \
            ConductivityClient(five_server, binary_from=10**9) as as_json:
        a = binary.conductivity(eta, fab, K, stress=stress, coordination=z)
        b = as_json.conductivity(eta, fab, K, stress=stress, coordination=z)
        assert binary.readiness()["request_fields"] == [
            "porosity", "fabric", "stress", "coordination", "conductivity"]
        with pytest.raises(ValueError, match="coordination: 6 values for 7 items"):
            binary.conductivity(eta, fab, K, stress=stress, coordination=z[:6])
    np.testing.assert_array_equal(a.conductivity, tensor)
    np.testing.assert_array_equal(a.k_sd, sd)
    np.testing.assert_allclose(b.conductivity, tensor, rtol=1e-15)

    async def through_async():
        async with AsyncConductivityClient(five_server, binary_from=1) as client:
            return await client.conductivity(eta, fab, K, stress=stress, coordination=z)

    import asyncio

    np.testing.assert_array_equal(asyncio.run(through_async()).conductivity, tensor)


def test_a_missing_coordination_is_a_422_naming_it(five_server):
    eta, f, stress, _ = _items(2)
    r = httpx.post(five_server + "/v1/conductivity", json={
        "porosity": eta.tolist(), "fabric": f.tolist(), "conductivity": K,
        "stress": stress.tolist()})
    assert r.status_code == 422
    assert r.json()["detail"] == ("this model needs 'coordination' per item (its inputs: "
                                  "porosity, f, stress_anisotropy, log_mean_stress, "
                                  "coordination)")
    r = post_binary(five_server, {"porosity": eta, "fabric": f, "stress_xx": stress[:, 0],
                                  "stress_yy": stress[:, 1], "stress_xy": stress[:, 2]}, K)
    assert r.status_code == 422 and "needs 'coordination'" in r.json()["detail"]


@pytest.mark.parametrize("coordination, expect", [
    ([4.0, 4.0], "coordination: 2 values, but porosity has 3"),
    ([4.0, -0.1, 4.0], "coordination: must be ≥ 0 (contacts per disk, z = 2 n_c / n_d); not "
                       "at items [1]"),
    ([[4.0], [4.0], [4.0]], "coordination.0"),
    (4.0, "coordination"),
    (["4", 4.0, 4.0], "coordination.0"),
])
def test_a_wrong_coordination_is_a_422_naming_it(five_server, coordination, expect):
    eta, f, stress, _ = _items(3)
    r = httpx.post(five_server + "/v1/conductivity", json={
        "porosity": eta.tolist(), "fabric": f.tolist(), "conductivity": K,
        "stress": stress.tolist(), "coordination": coordination})
    assert r.status_code == 422 and expect in r.json()["detail"], r.text


def test_a_wrong_binary_coordination_is_a_422_or_400(five_server):
    eta, f, stress, z = _items(3)
    stress_cols = {"stress_xx": stress[:, 0], "stress_yy": stress[:, 1],
                   "stress_xy": stress[:, 2]}
    for bad, message in ((np.nan, "coordination: not finite"), (-2.0, "must be ≥ 0")):
        zz = z.copy()
        zz[2] = bad
        r = post_binary(five_server, {"porosity": eta, "fabric": f, **stress_cols,
                                      "coordination": zz}, K)
        assert r.status_code == 422 and message in r.json()["detail"], r.text
        assert "items [2]" in r.json()["detail"]
    # the coordination before the stress: not a layout
    r = post_binary(five_server, {"porosity": eta, "fabric": f, "coordination": z,
                                  **stress_cols}, K)
    assert r.status_code == 400 and "X-Grainheat-Columns" in r.json()["detail"]


def test_reject_names_an_item_whose_z_is_outside_over_http(five_server):
    eta, f, stress, z = _items(3)
    z[1] = Z_BOX[1] + 2.0
    body = {"porosity": eta.tolist(), "fabric": f.tolist(), "conductivity": K,
            "stress": stress.tolist(), "coordination": z.tolist()}
    r = httpx.post(five_server + "/v1/conductivity", json=body)
    assert r.status_code == 200 and r.json()["inside"] == [True, False, True]
    r = httpx.post(five_server + "/v1/conductivity", json={**body, "outside": "reject"})
    assert r.status_code == 422 and "[1]" in r.json()["detail"]


@pytest.mark.parametrize("inputs", [["porosity", "f"],
                                    ["porosity", "f", "stress_anisotropy", "log_mean_stress"]])
def test_an_older_model_ignores_a_coordination(tmp_path, inputs):
    """A model of (η, f) or of (η, f, s, ln p): the answer with a coordination is the answer
    without (JSON and binary); readyz does not ask for it; a malformed one is still a 422."""
    model, _ = write_state_model(tmp_path, inputs=inputs, uncertainty=False)
    eta, f, stress, z = _items(3)
    body = {"porosity": eta.tolist(), "fabric": f.tolist(), "conductivity": K}
    if len(inputs) > 2:
        body["stress"] = stress.tolist()
    with running_server(model=model) as url:
        plain = httpx.post(url + "/v1/conductivity", json=body).json()
        assert "kxx" in plain, plain
        with_z = httpx.post(url + "/v1/conductivity",
                            json={**body, "coordination": z.tolist()}).json()
        assert with_z == plain
        assert "coordination" not in httpx.get(url + "/readyz").json()["request_fields"]
        r = httpx.post(url + "/v1/conductivity", json={**body, "coordination": [-1.0] * 3})
        assert r.status_code == 422 and "coordination: must be ≥ 0" in r.json()["detail"]
        cols = {"porosity": eta, "fabric": f}
        if len(inputs) > 2:
            cols.update(stress_xx=stress[:, 0], stress_yy=stress[:, 1],
                        stress_xy=stress[:, 2])
        a = post_binary(url, cols, K)
        b = post_binary(url, {**cols, "coordination": z}, K)
        assert a.status_code == b.status_code == 200 and a.content == b.content
        np.testing.assert_allclose(decode_binary(a.content, 3)[0],
                                   np.column_stack([plain["kxx"], plain["kyy"],
                                                    plain["kxy"]]), rtol=1e-15)
    surrogate = Surrogate(model)
    assert not surrogate.needs_coordination
    kw = {"stress": stress} if len(inputs) > 2 else {}
    np.testing.assert_array_equal(surrogate.evaluate(eta, f, K, coordination=z, **kw).tensor,
                                  surrogate.evaluate(eta, f, K, **kw).tensor)


def test_a_parser_process_carries_the_coordination():
    from grainheat.services.inference.parsing import _Parser

    eta, f, stress, z = _items(4)
    parser = _Parser(100)
    try:
        body = json.dumps({"porosity": eta.tolist(), "fabric": f.tolist(), "conductivity": K,
                           "stress": stress.tolist(), "coordination": z.tolist()}).encode()
        batch = parser.exchange([body[:10], body[10:]])
        np.testing.assert_array_equal(batch.coordination, z)
        np.testing.assert_array_equal(batch.stress, stress)
        body = json.dumps({"porosity": eta.tolist(), "fabric": f.tolist(), "conductivity": K,
                           "coordination": z.tolist()}).encode()
        batch = parser.exchange([body])
        np.testing.assert_array_equal(batch.coordination, z)
        assert batch.stress is None
        body = json.dumps({"porosity": eta.tolist(), "fabric": f.tolist(),
                           "conductivity": K}).encode()
        assert parser.exchange([body]).coordination is None
    finally:
        parser.close()


def test_the_openapi_document_has_the_coordination(five_server):
    spec = httpx.get(five_server + "/openapi.json").json()
    request = spec["components"]["schemas"]["ConductivityRequest"]
    assert "coordination" in request["properties"]
    assert "coordination" not in request.get("required", [])
    binary = spec["paths"]["/v1/conductivity"]["post"]["requestBody"]["content"]
    assert "coordination" in json.dumps(binary)
