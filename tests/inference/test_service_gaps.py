"""Gaps in the service tests (issue 6): the async client, the binary body with the full fabric
tensor and per-item k, linearity in k, SIGHUP reload, and the ``outside`` policies end to end.

Every test talks to a real uvicorn server on 127.0.0.1 (the ``server`` fixture of conftest.py,
or a process of its own where it has to be signalled); each is bounded to a few requests.
"""
import asyncio
import math
import os
import signal
import time

import httpx
import numpy as np
import pytest

from grainheat.clients.api.client import ApiError, AsyncConductivityClient, ConductivityClient
from grainheat.services.contracts.card import ValidityRegion
from grainheat.services.contracts.wire import BINARY, decode_binary
from grainheat.services.inference.launch import start_service, stop_service
from grainheat.services.inference.registry import default_model_path
from grainheat.services.inference.surrogate import Surrogate

REL = 1e-12


def _rotation(theta: float) -> np.ndarray:
    return np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])


def _fabric_rows(f0, theta) -> np.ndarray:
    """(Fxx, Fyy, Fxy) rows of F = R(θ) diag((1+f0)/2, (1−f0)/2) R(θ)ᵀ."""
    rows = []
    for f, t in zip(np.broadcast_to(f0, np.shape(theta)), theta):
        r = _rotation(t)
        tensor = r @ np.diag([(1 + f) / 2, (1 - f) / 2]) @ r.T
        rows.append([tensor[0, 0], tensor[1, 1], tensor[0, 1]])
    return np.array(rows)


def _rotate_principal(k12: np.ndarray, theta) -> np.ndarray:
    """(Kxx, Kyy, Kxy) rows of R(θ) diag(k1, k2) R(θ)ᵀ, by hand."""
    rows = []
    for (k1, k2), t in zip(k12, theta):
        r = _rotation(t)
        k = r @ np.diag([k1, k2]) @ r.T
        rows.append([k[0, 0], k[1, 1], k[0, 1]])
    return np.array(rows)


def _post_binary(url: str, columns: dict, k, outside: str | None = None) -> httpx.Response:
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


def _decode(response: httpx.Response, n: int):
    assert response.status_code == 200, response.text
    assert response.headers["content-type"].startswith(BINARY)
    assert response.headers["x-grainheat-items"] == str(n)
    assert len(response.content) == 25 * n
    return decode_binary(response.content, n)


@pytest.fixture(scope="module")
def surrogate():
    return Surrogate(default_model_path())


@pytest.fixture(scope="module")
def region(server):
    """The validity region as the running server reports it (its model card)."""
    return ValidityRegion.from_card(httpx.get(server + "/v1/model").json())


# 1. the async client ---------------------------------------------------------------------------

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
        full = _fabric_rows(rng.uniform(0.0, 0.05, n), rng.uniform(-math.pi, math.pi, n))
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


# 2. binary body with the full fabric tensor and per-item k -------------------------------------

def test_binary_full_fabric_with_per_item_k_equals_json(server):
    rng = np.random.default_rng(5)
    n = 64
    eta = rng.uniform(0.115, 0.175, n)
    fab = _fabric_rows(rng.uniform(0.0, 0.06, n), rng.uniform(-math.pi, math.pi, n))
    k = rng.uniform(1.0, 400.0, n)
    response = _post_binary(server, {"porosity": eta, "fabric_xx": fab[:, 0],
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
    principal = _fabric_rows(f0, np.zeros(n))
    rotated = _fabric_rows(f0, thetas)

    def ask(fab):
        return _decode(_post_binary(server, {"porosity": eta, "fabric_xx": fab[:, 0],
                                             "fabric_yy": fab[:, 1],
                                             "fabric_xy": fab[:, 2]}, k), n)

    base, base_inside = ask(principal)
    turned, turned_inside = ask(rotated)
    assert base_inside.all() and turned_inside.all()
    assert np.all(np.abs(base[:, 2]) <= 1e-12 * np.abs(base[:, :2]).max())  # diagonal
    assert np.all(base[:, 0] > base[:, 1])  # the major axis conducts better (f0 > 0)
    expected = _rotate_principal(base[:, :2], thetas)
    scale = np.abs(base).max()
    assert turned == pytest.approx(expected, rel=1e-10, abs=1e-12 * scale)
    # the rotation matters: at θ ≠ 0, π/2 the answer has a Kxy of the sign of sin 2θ
    off = np.abs(np.sin(2 * thetas)) > 0.1
    assert np.all(np.sign(turned[off, 2]) == np.sign(np.sin(2 * thetas[off])))


def test_binary_full_fabric_with_one_k_for_the_batch(server):
    """The 4n + 1 layout (one conductivity for the whole batch) equals n copies of it."""
    n = 9
    eta = np.linspace(0.12, 0.17, n)
    fab = _fabric_rows(np.full(n, 0.03), np.linspace(-1.5, 1.5, n))
    cols = {"porosity": eta, "fabric_xx": fab[:, 0], "fabric_yy": fab[:, 1],
            "fabric_xy": fab[:, 2]}
    one, _ = _decode(_post_binary(server, cols, 73.0), n)
    many, _ = _decode(_post_binary(server, cols, np.full(n, 73.0)), n)
    assert np.array_equal(one, many)


# 3. per-item k: K is linear in k ---------------------------------------------------------------

@pytest.mark.parametrize("binary_from", [10**9, 1], ids=["json", "binary"])
@pytest.mark.parametrize("full", [False, True], ids=["f", "tensor"])
def test_k_scales_linearly_per_item(server, binary_from, full):
    rng = np.random.default_rng(3)
    n = 24
    eta = rng.uniform(0.115, 0.175, n)
    fabric = (_fabric_rows(rng.uniform(0.0, 0.06, n), rng.uniform(-3, 3, n)) if full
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


# 4. SIGHUP reload ------------------------------------------------------------------------------

def test_one_sighup_reloads_and_the_server_keeps_answering():
    """One SIGHUP (two in a row are a known hang, not tested here): the server re-reads its
    model file, stays up and ready, and answers as before (the file is unchanged)."""
    proc, url = start_service(default_model_path())
    try:
        fd = proc.stderr.fileno()
        os.set_blocking(fd, False)  # the log is read while the server runs; never block on it

        def log() -> str:
            try:
                return os.read(fd, 1 << 16).decode(errors="replace")
            except BlockingIOError:
                return ""

        body = {"porosity": [0.12, 0.15, 0.40], "fabric_xx": [0.52, 0.5, 0.5],
                "fabric_yy": [0.48, 0.5, 0.5], "fabric_xy": [0.01, 0.0, 0.0],
                "conductivity": [80.0, 120.0, 100.0]}
        before = httpx.post(url + "/v1/conductivity", json=body, timeout=10).json()
        sha = httpx.get(url + "/readyz", timeout=10).json()["model_sha256"]
        seen = log()

        proc.send_signal(signal.SIGHUP)
        deadline = time.time() + 10.0
        ready = card = None
        while time.time() < deadline:
            assert proc.poll() is None, f"SIGHUP killed the server (rc {proc.returncode})"
            seen += log()
            try:
                ready = httpx.get(url + "/readyz", timeout=2)
                card = httpx.get(url + "/v1/model", timeout=2)
            except httpx.HTTPError:
                ready = card = None
            if ("SIGHUP" in seen and ready is not None and ready.status_code == 200
                    and card.status_code == 200):
                break
            time.sleep(0.05)
        assert "SIGHUP: model reloaded" in seen, seen[-2000:]
        assert "refused" not in seen
        assert ready.json()["status"] == "ready" and ready.json()["model_sha256"] == sha
        assert card.json()["sha256"] == sha

        assert httpx.get(url + "/healthz", timeout=10).json() == {"status": "ok"}
        after = httpx.post(url + "/v1/conductivity", json=body, timeout=10).json()
        assert after == before and after["inside"] == [True, True, False]
        # exactly one swap so far (the SIGHUP's): an explicit reload is the second
        r = httpx.post(url + "/v1/admin/reload", timeout=10)
        assert r.status_code == 200 and r.json()["model_sha256"] == sha
        assert r.json()["swaps"] == 2
        assert proc.poll() is None
    finally:
        stop_service(proc)


# 5. the outside policies -----------------------------------------------------------------------

OUT_ETA = [0.13, 0.40, 0.15, 0.13]  # items 1 (η far too high) and 3 (f far too high) outside
OUT_F = [0.01, 0.0, -0.02, 0.5]
OUT_K = [100.0, 50.0, 100.0, 200.0]


def test_reject_is_a_422_that_names_the_items(server):
    body = {"porosity": OUT_ETA, "fabric": OUT_F, "conductivity": OUT_K, "outside": "reject"}
    r = httpx.post(server + "/v1/conductivity", json=body, timeout=10)
    assert r.status_code == 422
    detail = r.json()["detail"]
    assert "reject" in detail and "2 items outside" in detail and "[1, 3]" in detail
    r = _post_binary(server, {"porosity": np.array(OUT_ETA), "fabric": np.array(OUT_F)},
                     np.array(OUT_K), outside="reject")
    assert r.status_code == 422 and "[1, 3]" in r.json()["detail"]
    # all inside: reject answers normally
    ok = httpx.post(server + "/v1/conductivity", timeout=10, json={
        **body, "porosity": [OUT_ETA[0], OUT_ETA[2]], "fabric": [OUT_F[0], OUT_F[2]],
        "conductivity": 100.0})
    assert ok.status_code == 200 and ok.json()["inside"] == [True, True]


def test_clamp_answers_at_the_projected_point(server, region):
    with ConductivityClient(server) as client:
        clamp = client.conductivity(OUT_ETA, OUT_F, OUT_K, "clamp")
        projected = region.project(np.column_stack([OUT_ETA, OUT_F]))
        assert region.contains(projected).all()
        assert not np.allclose(projected, np.column_stack([OUT_ETA, OUT_F]))
        at_edge = client.conductivity(projected[:, 0], projected[:, 1], OUT_K, "extrapolate")
    assert clamp.inside.tolist() == [True, False, True, False]
    assert at_edge.inside.all()
    assert clamp.conductivity == pytest.approx(at_edge.conductivity, rel=REL, abs=1e-300)


def test_clamp_with_a_rotated_full_fabric(server, region):
    """An outside fabric tensor is clamped in its principal frame and rotated back."""
    theta, f_out, eta = 0.6, 0.4, 0.13
    fab = _fabric_rows([f_out], [theta])
    with ConductivityClient(server) as client:
        clamp = client.conductivity([eta], fab, 90.0, "clamp")
        edge = region.project(np.array([[eta, f_out]]))[0]
        principal = client.conductivity([edge[0]], [edge[1]], 90.0).conductivity
    assert clamp.inside.tolist() == [False]
    expected = _rotate_principal(principal[:, :2], [theta])
    assert clamp.conductivity == pytest.approx(expected, rel=1e-10, abs=1e-12 * expected.max())


NEAR_ETA = [0.13, 0.19, 0.15, 0.13]  # items 1 and 3 just outside, where the network is > 0
NEAR_F = [0.01, 0.0, -0.02, 0.11]


def test_extrapolate_flags_and_answers_at_the_point_itself(server, surrogate):
    with ConductivityClient(server) as client:
        default = client.conductivity(NEAR_ETA, NEAR_F, OUT_K)  # the default policy: clamp
        ext = client.conductivity(NEAR_ETA, NEAR_F, OUT_K, "extrapolate")
        clamp = client.conductivity(NEAR_ETA, NEAR_F, OUT_K, "clamp")
    assert ext.inside.tolist() == default.inside.tolist() == [True, False, True, False]
    assert np.array_equal(default.conductivity, clamp.conductivity)
    network = np.array(OUT_K)[:, None] * surrogate.dimensionless(np.array(NEAR_ETA),
                                                                 np.array(NEAR_F))
    assert ext.conductivity[:, :2] == pytest.approx(network, rel=REL)
    assert np.all(np.isfinite(ext.conductivity)) and np.all(ext.conductivity[:, 2] == 0)
    inside = ext.inside
    assert ext.conductivity[inside] == pytest.approx(clamp.conductivity[inside], rel=REL)
    for i in np.nonzero(~inside)[0]:  # outside: not the clamped answer
        assert abs(ext.conductivity[i, 0] - clamp.conductivity[i, 0]) > 1e-6 * OUT_K[i]


def test_extrapolate_into_negative_conductivity_is_a_422(server):
    """η = 0.40 is far outside: the network answers K̃ < 0 there, which is refused."""
    body = {"porosity": OUT_ETA, "fabric": OUT_F, "conductivity": OUT_K,
            "outside": "extrapolate"}
    r = httpx.post(server + "/v1/conductivity", json=body, timeout=10)
    assert r.status_code == 422 and "physical range" in r.json()["detail"]
    assert "[1" in r.json()["detail"]


def test_a_storm_of_sighups_leaves_the_server_answering():
    """Ten SIGHUPs 1 ms apart (two were enough to hang the server for good): /healthz and a
    query still answer within seconds, and the reloads were folded, not queued one per signal
    while a reload held its lock."""
    proc, url = start_service(default_model_path())
    try:
        body = {"porosity": [0.13], "fabric": [0.0], "conductivity": 100.0}
        before = httpx.post(url + "/v1/conductivity", json=body, timeout=5).json()
        for _ in range(10):
            os.kill(proc.pid, signal.SIGHUP)
            time.sleep(0.001)
        deadline = time.time() + 15
        while True:
            try:
                health = httpx.get(url + "/healthz", timeout=2)
                break
            except httpx.HTTPError:
                assert time.time() < deadline, "the server stopped answering after SIGHUPs"
        assert health.status_code == 200 and proc.poll() is None
        after = httpx.post(url + "/v1/conductivity", json=body, timeout=5).json()
        assert after["kxx"] == before["kxx"]
        time.sleep(1.0)  # let the folded reloads finish
        swaps = httpx.post(url + "/v1/admin/reload", json={}, timeout=10).json()["swaps"]
        assert 2 <= swaps <= 11  # at least one SIGHUP reload plus this one, at most one each
    finally:
        stop_service(proc)


@pytest.mark.parametrize("path, status", [(12, 422), (["x"], 422), ("/etc/passwd", 422),
                                          ("x" * 5000, 413), ({"a": 1}, 422)])
def test_a_reload_path_is_refused_and_the_connection_stays_usable(server, path, status):
    """A path was a 500 that reset the connection, then any path was loaded; now a reload
    takes only a registered sha256 (or nothing), and the next request works on the same
    connection."""
    with httpx.Client(base_url=server, timeout=10) as http:
        response = http.post("/v1/admin/reload", json={"path": path})
        assert response.status_code == status
        if status == 422:
            assert "path: a reload takes a registered model" in response.json()["detail"]
        good = http.post("/v1/conductivity", json={"porosity": [0.13], "fabric": [0.0],
                                                   "conductivity": 100.0})
        assert good.status_code == 200
