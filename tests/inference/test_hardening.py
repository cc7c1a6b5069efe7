"""The service as an attacker or a careless user meets it (issue 14), on real uvicorn servers
on 127.0.0.1: big bodies while /healthz is polled, slow clients, the inputs that were 500s
(each followed by a good request on the same socket), tampered and lying models, admin
apart from query, SIGTERM draining, /metrics, and only SPD tensors from every policy.

Raw sockets are used where the connection itself is the subject (same socket reused, a
client that stalls); each test is bounded to a few requests and seconds.
"""
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import numpy as np
import pytest

from grainheat.services.contracts.card import ModelFileError, card_digest, card_path
from grainheat.services.inference.launch import start_service, stop_service
from grainheat.services.inference.registry import default_model_path
from grainheat.services.inference.surrogate import (
    MODES,
    NonPhysicalError,
    OutsideValidityError,
    Surrogate,
)

from .conftest import running_server

GOOD = b'{"porosity": [0.13], "fabric": [0.0], "conductivity": 100}'


# raw HTTP/1.1 on one socket ------------------------------------------------------------------

def _connect(url: str, timeout: float = 10.0) -> socket.socket:
    host, port = url.removeprefix("http://").split(":")
    return socket.create_connection((host, int(port)), timeout=timeout)


def _request(path: str, body: bytes, content_type: str = "application/json",
             extra: str = "") -> bytes:
    return (f"POST {path} HTTP/1.1\r\nhost: 127.0.0.1\r\ncontent-type: {content_type}\r\n"
            f"content-length: {len(body)}\r\n{extra}\r\n").encode() + body


def _response(sock: socket.socket) -> tuple[int, dict, bytes]:
    """(status, headers, body) of one response read from ``sock``."""
    data = b""
    while b"\r\n\r\n" not in data:
        chunk = sock.recv(65536)
        if not chunk:
            raise ConnectionError(f"closed after {data[:200]!r}")
        data += chunk
    head, body = data.split(b"\r\n\r\n", 1)
    lines = head.decode("latin-1").split("\r\n")
    headers = dict(line.lower().split(": ", 1) for line in lines[1:])
    size = int(headers.get("content-length", 0))
    while len(body) < size:
        chunk = sock.recv(65536)
        if not chunk:
            raise ConnectionError("closed in the body")
        body += chunk
    return int(lines[0].split()[1]), headers, body[:size]


def _closed_within(sock: socket.socket, seconds: float) -> float:
    """Seconds until the server closes ``sock`` (fails if it stays open longer)."""
    t0 = time.perf_counter()
    sock.settimeout(seconds)
    try:
        while sock.recv(65536):
            pass
    except TimeoutError:
        pytest.fail(f"the server held the connection for more than {seconds} s")
    except ConnectionResetError:
        pass
    return time.perf_counter() - t0


# 1. the inputs that were 500s, each followed by a good request on the same socket -------------

TRIGGERS = [
    ("/v1/conductivity", b'{"porosity": [1' + b"0" * 309 + b'], "fabric": [0], '
                         b'"conductivity": 100}', (422,)),
    ("/v1/conductivity", b'{"porosity": [1' + b"0" * 4301 + b'], "fabric": [0], '
                         b'"conductivity": 100}', (400, 422)),
    ("/v1/conductivity", b'{"porosity": ' + b"[" * 1200 + b"]" * 1200
                         + b', "conductivity": 1}', (400, 422)),
    ("/v1/conductivity", b"[" * 100_000 + b"]" * 100_000, (400, 422)),
    ("/v1/admin/reload", b'{"path": ' + b"[" * 1200 + b"]" * 1200 + b"}", (400, 422)),
    ("/v1/admin/reload", b'{"path": 12}', (422,)),
    ("/v1/admin/reload", b'{"sha256": "' + b"a" * 64 + b'"}', (404,)),
    ("/v1/admin/reload", b'{"path": "' + b"x" * 5000 + b'"}', (413,)),
]


@pytest.mark.parametrize("path, body, statuses", TRIGGERS,
                         ids=["int309", "int4301", "nest1200", "nest1e5", "reload-nest",
                              "reload-int", "reload-unknown", "reload-long"])
def test_each_former_500_is_a_4xx_and_the_socket_stays_usable(server, path, body, statuses):
    with _connect(server) as sock:
        sock.sendall(_request(path, body))
        status, headers, answer = _response(sock)
        assert status in statuses, answer[:300]
        assert json.loads(answer)["detail"]
        sock.sendall(_request("/v1/conductivity", GOOD))
        status, _, answer = _response(sock)
        assert status == 200 and json.loads(answer)["inside"] == [True]


def test_strings_and_booleans_are_not_numbers(server):
    for bad in (b'{"porosity": ["0.13"], "fabric": [0], "conductivity": 100}',
                b'{"porosity": [true], "fabric": [0], "conductivity": 100}',
                b'{"porosity": [0.13], "fabric": [0], "conductivity": "100"}'):
        r = httpx.post(server + "/v1/conductivity", content=bad,
                       headers={"content-type": "application/json"})
        assert r.status_code == 422 and "Input should be a valid number" in r.json()["detail"]


# 2. one client must not stall everyone --------------------------------------------------------

def test_healthz_answers_while_big_bodies_are_parsed():
    """Four clients each send a big body (a 60 MiB run of ``0,``, under the body limit but
    30·10⁶ items, which the raw item bound refuses; and 10⁵-item JSON batches that are
    parsed and answered) while /healthz is polled: its worst latency stays under 0.5 s (it
    was 4 s for one 64 MiB body and 14 s for four). The senders use raw sockets, whose
    sendall releases the GIL, so the poller in this process measures the server."""
    rng = np.random.default_rng(0)
    n = 100_000
    valid = json.dumps({"porosity": rng.uniform(0.11, 0.17, n).tolist(),
                        "fabric": rng.uniform(-0.02, 0.06, n).tolist(),
                        "conductivity": 100.0}).encode()
    junk = b'{"porosity": [' + b"0," * (30 * 1024 * 1024) + b'0]}'
    with running_server() as url:
        statuses, latencies = [], []
        warm, sending, stop = threading.Event(), threading.Event(), threading.Event()

        def poll():
            with httpx.Client(timeout=10) as client:
                for _ in range(3):  # a warm connection first: only the load is measured
                    assert client.get(url + "/healthz").status_code == 200
                warm.set()
                while not stop.is_set():
                    t0 = time.perf_counter()
                    assert client.get(url + "/healthz").status_code == 200
                    if sending.is_set():
                        latencies.append(time.perf_counter() - t0)
                    time.sleep(0.01)

        def send(body):
            with _connect(url, timeout=60) as sock:
                sock.sendall(_request("/v1/conductivity", body))
                statuses.append(_response(sock)[0])

        poller = threading.Thread(target=poll)
        poller.start()
        assert warm.wait(30)
        senders = [threading.Thread(target=send, args=(b,)) for b in (junk, valid, valid, junk)]
        sending.set()
        for t in senders:
            t.start()
        for t in senders:
            t.join()
        stop.set()
        poller.join()
    assert sorted(statuses) == [200, 200, 413, 413]
    print(f"healthz worst {max(latencies):.3f} s over {len(latencies)} polls")
    assert len(latencies) >= 3 and max(latencies) < 0.5, latencies


def _peak_rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    pytest.skip("no /proc/<pid>/status VmHWM on this system")


def test_a_body_of_commas_is_refused_without_being_buffered():
    """60 MiB of ``0,`` (30·10⁶ items): a 413, and the server's peak memory grows by less
    than 30 MiB (buffering the body would take ≥ 60 MiB, joining it twice that)."""
    junk = b'{"porosity": [' + b"0," * (30 * 1024 * 1024) + b'0]}'
    proc, url = start_service(default_model_path())
    try:
        before = _peak_rss_mib(proc.pid)
        with _connect(url, timeout=60) as sock:
            sock.sendall(_request("/v1/conductivity", junk))
            status, _, body = _response(sock)
        assert status == 413 and b"items" in body
        assert _peak_rss_mib(proc.pid) - before < 30
    finally:
        stop_service(proc)


def test_slow_clients_are_cut_off():
    """A socket that sends nothing, half its headers, or half its body is closed (or given
    a 408) within the timeouts (1 s here) instead of being held for ever."""
    with running_server("--header-timeout", "1", "--body-timeout", "1") as url:
        with _connect(url) as silent:
            assert _closed_within(silent, 5.0) < 3.0
        with _connect(url) as half_headers:
            half_headers.sendall(b"POST /v1/conductivity HTTP/1.1\r\nhost: 127.0.0.1\r\n")
            assert _closed_within(half_headers, 5.0) < 3.0
        with _connect(url) as half_body:
            half_body.sendall(_request("/v1/conductivity", GOOD)[:-10])
            t0 = time.perf_counter()
            status, headers, _ = _response(half_body)
            assert status == 408 and headers.get("connection") == "close"
            assert time.perf_counter() - t0 < 3.0
        assert httpx.post(url + "/v1/conductivity", content=GOOD,
                          headers={"content-type": "application/json"}).status_code == 200


def test_sigterm_drains_the_request_in_flight():
    """SIGTERM while a body is half sent: the request still gets its 200, then the server
    exits (uvicorn re-raises the signal once it has drained, so the code is −15: a clean
    exit by SIGTERM, as a supervisor expects)."""
    proc, url = start_service(default_model_path())
    try:
        with _connect(url) as sock:
            request = _request("/v1/conductivity", GOOD)
            sock.sendall(request[:-10])
            time.sleep(0.3)
            proc.send_signal(signal.SIGTERM)
            time.sleep(0.3)
            sock.sendall(request[-10:])
            status, _, body = _response(sock)
        assert status == 200 and json.loads(body)["inside"] == [True]
        assert proc.wait(timeout=15) in (0, -signal.SIGTERM)
    finally:
        stop_service(proc)


# 3. models: sealed cards, probes, the registry, admin apart ------------------------------------

def _copy_model(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    model = folder / "surrogate.onnx"
    shutil.copy(default_model_path(), model)
    shutil.copy(card_path(default_model_path()), card_path(model))
    return model


def _rewrite_card(model: Path, change, reseal: bool = True) -> None:
    card = json.loads(card_path(model).read_text())
    change(card)
    if reseal:
        card["card_sha256"] = card_digest(card)
    card_path(model).write_text(json.dumps(card))


def _set(path: list, value):
    def change(card):
        target = card
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value
    return change


@pytest.mark.parametrize("change, reseal, message", [
    (_set(["metrics", "validation", "r2_kxx"], 0.999), False, "changed after it was written"),
    (_set(["inputs", "name"], "x"), True, "input name 'x' is not the model's"),
    (_set(["validity", "hull"], [[0.1, 0.0], [0.2, 0.0], [0.3, 0.0]]), True,
     "hull is empty"),
    (_set(["validity", "hull"], [[0.1, 0.0]]), True, "≥ 3 finite"),
    (lambda card: card["probes"]["outputs"][0].__setitem__(0, 0.5), True,
     "disagrees with its card's probes"),
    (lambda card: card.pop("probes"), True, "has no 'probes'"),
], ids=["tampered", "input-name", "empty-hull", "one-vertex", "probes-disagree", "no-probes"])
def test_a_lying_card_is_refused(tmp_path, change, reseal, message):
    model = _copy_model(tmp_path)
    _rewrite_card(model, change, reseal)
    with pytest.raises(ModelFileError, match=re.escape(message)):
        Surrogate(model)


def _negative_model(folder: Path) -> Path:
    """A well-formed ONNX model of one's own that answers K̃ = −(η, f) − 1, with an honest
    card (its probes are its own answers)."""
    onnx = pytest.importorskip("onnx")
    from onnx import TensorProto, helper

    node = helper.make_node("Sub", ["minus_one", "porosity_fabric"], ["conductivity"])
    graph = helper.make_graph(
        [node], "negative",
        [helper.make_tensor_value_info("porosity_fabric", TensorProto.FLOAT, ["n", 2])],
        [helper.make_tensor_value_info("conductivity", TensorProto.FLOAT, ["n", 2])],
        [helper.make_tensor("minus_one", TensorProto.FLOAT, [2], [-1.0, -1.0])])
    model = _copy_model(folder)
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)]), model)
    card = json.loads(card_path(model).read_text())
    points = np.asarray(card["probes"]["points"], dtype=np.float32)
    card["probes"]["outputs"] = (-1.0 - points).astype(float).tolist()
    from grainheat.services.contracts.card import write_card

    write_card(model, {k: v for k, v in card.items() if k not in ("sha256", "card_sha256")})
    return model


def test_a_model_that_answers_negative_conductivity_is_refused(tmp_path):
    with pytest.raises(ModelFileError, match="K̃ ≤ 0 at its own probes"):
        Surrogate(_negative_model(tmp_path))


def test_reload_refuses_bad_models_and_keeps_the_old_one(tmp_path):
    """The configured file replaced by a tampered card or a negative model: 409 and the old
    model keeps serving; a registered model whose card differs from the registry's: 409."""
    import sqlite3

    model = _copy_model(tmp_path / "served")
    registry = tmp_path / "registry.sqlite"
    with sqlite3.connect(registry) as conn:
        conn.execute("CREATE TABLE models (sha256 TEXT PRIMARY KEY, file TEXT, "
                     "dataset_hash TEXT, card TEXT, created REAL)")
        other = _copy_model(tmp_path / "other")
        card = json.loads(card_path(other).read_text())
        card["split"]["seed"] = 99  # the registry's record of the card differs from the file's
        conn.execute("INSERT INTO models VALUES (?, ?, ?, ?, ?)",
                     (card["sha256"], "other/surrogate.onnx", "x", json.dumps(card), 0.0))
    with running_server("--db", str(registry), model=model) as url:
        sha = httpx.get(url + "/readyz").json()["model_sha256"]
        _rewrite_card(model, _set(["metrics", "validation", "r2_kxx"], 0.999), reseal=False)
        r = httpx.post(url + "/v1/admin/reload")
        assert r.status_code == 409 and "changed after" in r.json()["detail"]
        _negative_model(tmp_path / "served")
        r = httpx.post(url + "/v1/admin/reload")
        assert r.status_code == 409 and "K̃ ≤ 0" in r.json()["detail"]
        r = httpx.post(url + "/v1/admin/reload", json={"sha256": card["sha256"]})
        assert r.status_code == 409 and "not the one registered" in r.json()["detail"]
        assert httpx.get(url + "/readyz").json()["model_sha256"] == sha
        r = httpx.post(url + "/v1/conductivity", content=GOOD,
                       headers={"content-type": "application/json"})
        assert r.status_code == 200 and r.json()["model_sha256"] == sha


def test_admin_and_query_tokens_are_apart():
    env = {"GRAINHEAT_API_TOKEN": "query-token", "GRAINHEAT_ADMIN_TOKEN": "admin-token"}
    query, admin = ({"authorization": f"Bearer {t}"} for t in ("query-token", "admin-token"))
    with running_server(env=env) as url:
        assert httpx.post(url + "/v1/admin/reload", headers=query).status_code == 401
        assert httpx.post(url + "/v1/admin/reload").status_code == 401
        assert httpx.post(url + "/v1/admin/reload", headers=admin).status_code == 200
        body = {"porosity": [0.13], "fabric": [0.0], "conductivity": 100}
        assert httpx.post(url + "/v1/conductivity", json=body, headers=admin).status_code == 401
        assert httpx.post(url + "/v1/conductivity", json=body, headers=query).status_code == 200
        for path in ("/docs", "/openapi.json", "/v1/model"):
            assert httpx.get(url + path).status_code == 401
            assert httpx.get(url + path, headers=query).status_code == 200
        assert httpx.get(url + "/healthz").status_code == 200
    with running_server(env={"GRAINHEAT_API_TOKEN": "query-token"}) as url:
        r = httpx.post(url + "/v1/admin/reload", headers=query)
        assert r.status_code == 403 and "GRAINHEAT_ADMIN_TOKEN" in r.json()["detail"]


def test_one_token_for_both_is_refused_at_start():
    env = {**os.environ, "GRAINHEAT_API_TOKEN": "same", "GRAINHEAT_ADMIN_TOKEN": "same"}
    out = subprocess.run([sys.executable, "-m", "grainheat.clients.cli", "serve", "--port",
                          "1"], capture_output=True, text=True, timeout=60, env=env)
    assert out.returncode == 2 and "must differ" in out.stderr


# 4. physical answers only ---------------------------------------------------------------------

def _spd(k: np.ndarray) -> bool:
    kxx, kyy, kxy = k[:, 0], k[:, 1], k[:, 2]
    return bool(np.all(kxx > 0) and np.all(kxx * kyy - kxy * kxy > 0))


@pytest.fixture(scope="module")
def far_grid():
    eta, f = np.meshgrid(np.linspace(0.01, 0.9, 24), np.linspace(-1.0, 1.0, 21))
    return eta.ravel(), f.ravel()


@pytest.mark.parametrize("mode", MODES)
def test_every_policy_answers_spd_or_refuses_far_outside(far_grid, mode):
    """Item by item over η ∈ [0.01, 0.9], f ∈ [−1, 1], scalar and rotated full fabric: an
    answer is symmetric positive definite, else the call is refused (OutsideValidity or
    NonPhysical, a 422 on the wire)."""
    surrogate = Surrogate(default_model_path())
    eta, f = far_grid
    theta = 0.7
    c, s = np.cos(theta), np.sin(theta)
    tensor = np.column_stack([0.5 + 0.5 * f * (c * c - s * s), 0.5 - 0.5 * f * (c * c - s * s),
                              f * c * s])
    answered = 0
    for i in range(eta.size):
        for fabric in (f[i:i + 1], tensor[i:i + 1]):
            try:
                k, _ = surrogate.conductivity(eta[i:i + 1], fabric, 100.0, mode)
            except (OutsideValidityError, NonPhysicalError):
                continue
            assert _spd(k), (eta[i], f[i], k)
            answered += 1
    if mode == "clamp":
        assert answered == 2 * eta.size  # clamp always answers
    else:
        assert 0 < answered < 2 * eta.size  # the inside items, and only some outside


def test_the_server_clamps_the_far_grid_to_spd(server, far_grid):
    eta, f = far_grid
    r = httpx.post(server + "/v1/conductivity", json={"porosity": eta.tolist(),
                                                      "fabric": f.tolist(),
                                                      "conductivity": 100.0})
    k = np.column_stack([r.json()[c] for c in ("kxx", "kyy", "kxy")])
    assert r.status_code == 200 and _spd(k) and not all(r.json()["inside"])
    r = httpx.post(server + "/v1/conductivity", json={"porosity": eta.tolist(),
                                                      "fabric": f.tolist(),
                                                      "conductivity": 100.0,
                                                      "outside": "extrapolate"})
    assert r.status_code == 422 and "physical range" in r.json()["detail"]


# 5. operations: /metrics and the offline docs --------------------------------------------------

def _metric(text: str, name: str, **labels) -> float:
    want = ",".join(f'{k}="{v}"' for k, v in labels.items())
    labelled = r"\{" + re.escape(want) + r"\}" if want else ""
    pattern = "^" + re.escape(name) + labelled + r" (\S+)"
    found = re.search(pattern, text, re.MULTILINE)
    return float(found.group(1)) if found else 0.0


def test_metrics_count_what_happened():
    with running_server() as url:
        for _ in range(3):
            httpx.post(url + "/v1/conductivity", json={"porosity": [0.13, 0.4],
                                                       "fabric": [0.0, 0.0],
                                                       "conductivity": 100})
        httpx.post(url + "/v1/conductivity", json={"porosity": [0.13, 0.4], "fabric": [0, 0],
                                                   "conductivity": 100, "outside": "reject"})
        httpx.post(url + "/v1/admin/reload")
        text = httpx.get(url + "/metrics").text
        sha = httpx.get(url + "/readyz").json()["model_sha256"]
    assert _metric(text, "grainheat_requests_total", route="/v1/conductivity",
                   status="200") == 3
    assert _metric(text, "grainheat_requests_total", route="/v1/conductivity",
                   status="422") == 1
    assert _metric(text, "grainheat_outside_validity_items_total", policy="clamp") == 3
    assert _metric(text, "grainheat_rejected_items_total", reason="OutsideValidityError") == 2
    assert _metric(text, "grainheat_items_per_request_count") == 3
    assert _metric(text, "grainheat_items_per_request_sum") == 6
    assert _metric(text, "grainheat_model_swaps_total") == 1
    assert _metric(text, "grainheat_model_info", sha256=sha) == 1
    assert _metric(text, "grainheat_request_seconds_count", route="/v1/conductivity") == 4


def test_docs_reference_nothing_outside(server):
    page = httpx.get(server + "/docs").text
    assert "swagger-ui-bundle.js" in page
    assert not re.findall(r"(?:src|href|url)\s*[:=]\s*['\"]?(?:https?:)?//", page), page
    for asset in re.findall(r"(?:src|href)=\"(/docs/assets/[^\"]+)\"", page):
        assert httpx.get(server + asset).status_code == 200, asset


def test_docs_render_in_a_browser_without_network(server):
    """Headless Chromium with every outside address sent to a dead proxy: Swagger UI runs
    from the package's files and renders the API's title from /openapi.json."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("chromium is not installed (Debian: apt-get install chromium)")
    out = subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu",
                          "--proxy-server=http://127.0.0.1:9", "--virtual-time-budget=8000",
                          "--dump-dom", server + "/docs"], capture_output=True, text=True,
                         timeout=120)
    assert 'class="title">grainheat inference' in out.stdout, out.stderr[-2000:]
    assert "/v1/conductivity" in out.stdout


def test_access_log_is_off_by_default_and_one_json_line_with_the_flag():
    for args, expect in (((), 0), (("--access-log",), 2)):
        proc, url = start_service(default_model_path(), *args)
        try:
            for _ in range(2):
                httpx.post(url + "/v1/conductivity", content=GOOD,
                           headers={"content-type": "application/json"})
        finally:
            stop_service(proc)
        lines = [json.loads(line) for line in proc.stderr.read().splitlines()
                 if line.startswith("{")]
        assert len(lines) == expect
        for line in lines:
            assert line["route"] == "/v1/conductivity" and line["status"] == 200
            assert line["items"] == 1 and line["ms"] > 0


def test_every_tunable_setting_is_a_serve_flag_with_the_models_default():
    """The flags come from plain data (fast --help); the settings model takes its defaults
    and descriptions from the same table, and every other field is special (model, db) or
    secret (tokens, environment only)."""
    from grainheat.services.inference.flags import TUNABLE
    from grainheat.services.inference.settings import ServiceSettings

    fields = ServiceSettings.model_fields
    assert set(fields) - set(TUNABLE) == {"model_path", "db_path", "token", "admin_token"}
    for name, (kind, default, text) in TUNABLE.items():
        assert fields[name].default == default and fields[name].description == text
        assert fields[name].annotation is kind
    out = subprocess.run([sys.executable, "-m", "grainheat.clients.cli", "serve", "--help"],
                         capture_output=True, text=True, timeout=60)
    for name in TUNABLE:
        assert "--" + name.replace("_", "-") in out.stdout
