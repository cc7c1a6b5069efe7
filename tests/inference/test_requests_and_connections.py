"""The requests and connections an attacker or a careless client makes (issue 14), on real
uvicorn servers on 127.0.0.1: the inputs that were 500s (each followed by a good request on
the same socket), strings for numbers, big bodies while /healthz is polled, a body of commas,
slow clients, and SIGTERM while a body is half sent.

Raw sockets are used where the connection itself is the subject (same socket reused, a
client that stalls); each test is bounded to a few requests and seconds.
"""
import json
import signal
import socket
import threading
import time
from pathlib import Path

import httpx
import numpy as np
import pytest

from grainheat.services.inference.launch import start_service, stop_service
from grainheat.services.inference.registry import default_model_path

from .conftest import running_server
from .helpers import GOOD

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


def _closed_within(sock: socket.socket, seconds: float) -> None:
    """The server closes ``sock`` before ``seconds`` pass (a deadline that keeps a held
    connection from hanging the test; it fails then)."""
    sock.settimeout(seconds)
    try:
        while sock.recv(65536):
            pass
    except TimeoutError:
        pytest.fail(f"the server held the connection for more than {seconds} s")
    except ConnectionResetError:
        pass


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
    """A 10⁵-item JSON batch is sent in full, then /healthz on a warm connection: the health
    answer arrives before the batch's (the batch is parsed, evaluated and encoded off the
    event loop; a server that did that on its loop would answer health only after it), in
    each of three rounds, one of them beside a 60 MiB run of ``0,`` (30·10⁶ items, which the
    raw item bound refuses as it arrives). Every request is answered. How long health waits
    is a benchmark's figure (benchmarks/stress_service.py), not a test's."""
    rng = np.random.default_rng(0)
    n = 100_000
    valid = json.dumps({"porosity": rng.uniform(0.11, 0.17, n).tolist(),
                        "fabric": rng.uniform(-0.02, 0.06, n).tolist(),
                        "conductivity": 100.0}).encode()
    junk = b'{"porosity": [' + b"0," * (30 * 1024 * 1024) + b'0]}'
    with running_server() as url, httpx.Client(timeout=60) as health:
        for _ in range(3):  # a warm connection: only the order under load is asked
            assert health.get(url + "/healthz").status_code == 200
        statuses, orders = [], []
        for extra in (None, junk, None):
            order: list[str] = []
            sent = threading.Event()

            def send(body, sent=sent, order=order):
                with _connect(url, timeout=60) as sock:
                    sock.sendall(_request("/v1/conductivity", body))
                    sent.set()
                    statuses.append(_response(sock)[0])
                order.append("batch")

            others = [threading.Thread(target=send, args=(extra, threading.Event(), []))
                      ] if extra is not None else []
            for t in others:
                t.start()
            batch = threading.Thread(target=send, args=(valid,))
            batch.start()
            assert sent.wait(60)
            assert health.get(url + "/healthz").status_code == 200
            order.append("health")
            batch.join()
            for t in others:
                t.join()
            orders.append(order)
    assert sorted(statuses) == [200, 200, 200, 413]
    assert orders == [["health", "batch"]] * 3, orders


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
    a 408) by the timeouts (1 s here, far below the defaults) instead of being held: each
    wait's 4 s deadline is the hang guard, below the defaults, so only the flags can close
    them in time."""
    with running_server("--header-timeout", "1", "--body-timeout", "1") as url:
        with _connect(url) as silent:
            _closed_within(silent, 4.0)
        with _connect(url) as half_headers:
            half_headers.sendall(b"POST /v1/conductivity HTTP/1.1\r\nhost: 127.0.0.1\r\n")
            _closed_within(half_headers, 4.0)
        with _connect(url, timeout=4.0) as half_body:
            half_body.sendall(_request("/v1/conductivity", GOOD)[:-10])
            status, headers, _ = _response(half_body)
            assert status == 408 and headers.get("connection") == "close"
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
