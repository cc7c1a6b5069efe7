"""The wire end to end (issue 6): the async client answers as the sync one, the binary body
with the full fabric tensor and per-item k equals the JSON one, and K is linear in k item by
item.

Every test talks to a real uvicorn server on 127.0.0.1 (the ``server`` fixture of
conftest.py); each is bounded to a few requests.
"""
import asyncio
import math

import httpx
import numpy as np
import pytest

from grainheat.clients.api.client import ApiError, AsyncConductivityClient, ConductivityClient
from grainheat.services.contracts.wire import BINARY, decode_binary

from .helpers import fabric_rows, post_binary, rotate_principal

REL = 1e-12


def _decode(response: httpx.Response, n: int):
    assert response.status_code == 200, response.text
    assert response.headers["content-type"].startswith(BINARY)
    assert response.headers["x-grainheat-items"] == str(n)
    assert len(response.content) == 25 * n
    return decode_binary(response.content, n)


# 1. the async client -------------------------------------------------------------------------

def _record_content_types(client, sink: list, is_async: bool) -> None:
    def hook(request):
        if request.method == "POST":
            sink.append(request.headers.get("content-type", "").split(";")[0])

    async def ahook(request):
        hook(request)

    client.http.event_hooks = {"request": [ahook if is_async else hook], "response": []}


def test_async_client_answers_as_the_sync_client(server):
    """Same batches through both clients, below and above ``binary_from`` (JSON, then binary),
    with scalar and full fabric, scalar and per-item k: the same answers to 1e-12."""
    rng = np.random.default_rng(11)
    binary_from = 16
    batches = []
    for n in (5, 40):  # 5 < binary_from: JSON; 40 >= binary_from: binary
        eta = rng.uniform(0.115, 0.175, n)
        f = rng.uniform(-0.05, 0.05, n)
        full = fabric_rows(rng.uniform(0.0, 0.05, n), rng.uniform(-math.pi, math.pi, n))
        k = rng.uniform(5.0, 300.0, n)
        batches += [(eta, f, 100.0), (eta, full, k), (eta, f, k)]

    sync_types, async_types = [], []
    with ConductivityClient(server, binary_from=binary_from) as client:
        _record_content_types(client, sync_types, is_async=False)
        expected = [client.conductivity(*b) for b in batches]

    async def run():
        async with AsyncConductivityClient(server, binary_from=binary_from) as client:
            _record_content_types(client, async_types, is_async=True)
            one_by_one = [await client.conductivity(*b) for b in batches]
            together = await asyncio.gather(*(client.conductivity(*b) for b in batches))
            return one_by_one, together

    one_by_one, together = asyncio.run(asyncio.wait_for(run(), timeout=30))
    kinds = ["application/json"] * 3 + [BINARY] * 3
    assert sync_types == kinds and async_types == kinds * 2  # the switch happened, both sides
    for answers in (one_by_one, together):
        for got, want in zip(answers, expected, strict=True):
            assert got.conductivity.shape == want.conductivity.shape
            assert got.conductivity == pytest.approx(want.conductivity, rel=REL, abs=1e-300)
            assert np.array_equal(got.inside, want.inside)
            assert got.model_sha256 == want.model_sha256 != ""
    # the full-fabric batches really carry a Kxy, so the comparison of that column means something
    assert np.abs(expected[4].conductivity[:, 2]).max() > 1e-3


def test_async_client_reports_errors_like_the_sync_client(server):
    async def run():
        async with AsyncConductivityClient(server) as client:
            with pytest.raises(ApiError) as err:
                await client.conductivity([0.13, 0.40], [0.0, 0.0], 100.0, "reject")
            return err.value

    err = asyncio.run(asyncio.wait_for(run(), timeout=30))
    assert err.status == 422 and "[1]" in str(err)


# 2. binary body with the full fabric tensor and per-item k -----------------------------------

def test_binary_full_fabric_with_per_item_k_equals_json(server):
    rng = np.random.default_rng(5)
    n = 64
    eta = rng.uniform(0.115, 0.175, n)
    fab = fabric_rows(rng.uniform(0.0, 0.06, n), rng.uniform(-math.pi, math.pi, n))
    k = rng.uniform(1.0, 400.0, n)
    response = post_binary(server, {"porosity": eta, "fabric_xx": fab[:, 0],
                                     "fabric_yy": fab[:, 1], "fabric_xy": fab[:, 2]}, k)
    tensor, inside = _decode(response, n)
    assert response.headers["x-grainheat-columns"] == "kxx,kyy,kxy,inside"
    as_json = httpx.post(server + "/v1/conductivity", timeout=30, json={
        "porosity": eta.tolist(), "fabric_xx": fab[:, 0].tolist(),
        "fabric_yy": fab[:, 1].tolist(), "fabric_xy": fab[:, 2].tolist(),
        "conductivity": k.tolist()})
    assert as_json.status_code == 200, as_json.text
    data = as_json.json()
    expected = np.column_stack([data["kxx"], data["kyy"], data["kxy"]])
    assert tensor == pytest.approx(expected, rel=REL, abs=1e-300)
    assert inside.tolist() == data["inside"]
    assert response.headers["x-grainheat-model"] == data["model_sha256"]


def test_binary_rotated_fabric_gives_the_rotated_principal_answer(server):
    """F = R diag(λ1, λ2) Rᵀ ⇒ K = R diag(k1, k2) Rᵀ, with (k1, k2) the principal-frame answer
    (the same item with F diagonal) and the per-item k applied to each item."""
    thetas = np.array([0.0, 0.3, -0.7, math.pi / 4, math.pi / 2, 2.0, -2.9])
    n = thetas.size
    eta = np.linspace(0.12, 0.17, n)
    f0 = np.linspace(0.01, 0.07, n)
    k = np.linspace(10.0, 250.0, n)
    principal = fabric_rows(f0, np.zeros(n))
    rotated = fabric_rows(f0, thetas)

    def ask(fab):
        return _decode(post_binary(server, {"porosity": eta, "fabric_xx": fab[:, 0],
                                             "fabric_yy": fab[:, 1],
                                             "fabric_xy": fab[:, 2]}, k), n)

    base, base_inside = ask(principal)
    turned, turned_inside = ask(rotated)
    assert base_inside.all() and turned_inside.all()
    assert np.all(np.abs(base[:, 2]) <= 1e-12 * np.abs(base[:, :2]).max())  # diagonal
    assert np.all(base[:, 0] > base[:, 1])  # the major axis conducts better (f0 > 0)
    expected = rotate_principal(base[:, :2], thetas)
    scale = np.abs(base).max()
    assert turned == pytest.approx(expected, rel=1e-10, abs=1e-12 * scale)
    # the rotation matters: at θ ≠ 0, π/2 the answer has a Kxy of the sign of sin 2θ
    off = np.abs(np.sin(2 * thetas)) > 0.1
    assert np.all(np.sign(turned[off, 2]) == np.sign(np.sin(2 * thetas[off])))


def test_binary_full_fabric_with_one_k_for_the_batch(server):
    """The 4n + 1 layout (one conductivity for the whole batch) equals n copies of it."""
    n = 9
    eta = np.linspace(0.12, 0.17, n)
    fab = fabric_rows(np.full(n, 0.03), np.linspace(-1.5, 1.5, n))
    cols = {"porosity": eta, "fabric_xx": fab[:, 0], "fabric_yy": fab[:, 1],
            "fabric_xy": fab[:, 2]}
    one, _ = _decode(post_binary(server, cols, 73.0), n)
    many, _ = _decode(post_binary(server, cols, np.full(n, 73.0)), n)
    assert np.array_equal(one, many)


# 3. per-item k: K is linear in k -------------------------------------------------------------

@pytest.mark.parametrize("binary_from", [10**9, 1], ids=["json", "binary"])
@pytest.mark.parametrize("full", [False, True], ids=["f", "tensor"])
def test_k_scales_linearly_per_item(server, binary_from, full):
    rng = np.random.default_rng(3)
    n = 24
    eta = rng.uniform(0.115, 0.175, n)
    fabric = (fabric_rows(rng.uniform(0.0, 0.06, n), rng.uniform(-3, 3, n)) if full
              else rng.uniform(-0.05, 0.05, n))
    k = rng.uniform(0.5, 500.0, n)
    with ConductivityClient(server, binary_from=binary_from) as client:
        single = client.conductivity(eta, fabric, k).conductivity
        double = client.conductivity(eta, fabric, 2 * k).conductivity
        unit = client.conductivity(eta, fabric, 1.0).conductivity
    assert double == pytest.approx(2 * single, rel=REL, abs=1e-300)
    # per item, not one k for the batch: K_i / k_i is the dimensionless answer of item i
    assert single / k[:, None] == pytest.approx(unit, rel=REL, abs=1e-15)
    assert not np.allclose(single, k[0] * unit)

