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
    head, rest = data.split(b"\r\n\r\n", 1)
    lines = head.decode("latin-1").split("\r\n")
    headers = dict(line.lower().split(": ", 1) for line in lines[1:])
    size = int(headers.get("content-length", 0))
    body = bytearray(rest)  # not bytes +=: a 40 MB answer would be copied hundreds of times
    while len(body) < size:
        chunk = sock.recv(1 << 20)
        if not chunk:
            raise ConnectionError("closed in the body")
        body += chunk
    return int(lines[0].split()[1]), headers, bytes(body[:size])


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


# 3. cheap sockets must not lock clients out (issue 25, case 1) -------------------------------

def _trickle_open(url: str, count: int, head: bytes) -> list[socket.socket]:
    socks = []
    for _ in range(count):
        sock = _connect(url, timeout=10)
        sock.sendall(head)
        socks.append(sock)
    return socks


def _closed_by_server(sock: socket.socket, seconds: float) -> bool:
    """True if the server closes ``sock`` within ``seconds`` (what it sends first is read and
    dropped), False if it is still open then."""
    sock.settimeout(seconds)
    try:
        while sock.recv(65536):
            pass
        return True
    except TimeoutError:
        return False
    except ConnectionResetError:
        return True


def _legitimate_client(url: str) -> tuple[int, int]:
    """(status of GET /healthz, status of a one-item query) from a new connection."""
    with httpx.Client(timeout=10) as client:
        health = client.get(url + "/healthz").status_code
        query = client.post(url + "/v1/conductivity", content=GOOD,
                            headers={"content-type": "application/json"}).status_code
    return health, query


def test_520_trickling_and_520_silent_sockets_do_not_lock_a_client_out():
    """The probe's attack at the default limits (--limit-concurrency 512): 520 sockets send
    ``GET /healthz`` with a declared body of 10⁸ bytes and trickle it, 520 more connect and
    say nothing. A new client's health check and query are still answered 200 (they were
    503 for as long as the sockets stayed), and each trickling socket is closed by the
    server after its answer although it keeps sending (the keep-alive timer that every byte
    reset no longer decides)."""
    head = (b"GET /healthz HTTP/1.1\r\nhost: 127.0.0.1\r\ncontent-length: 100000000\r\n\r\n"
            b"x")
    with running_server() as url:
        trickle = _trickle_open(url, 520, head)
        silent = [_connect(url) for _ in range(520)]
        try:
            for _ in range(2):  # bytes keep arriving while the client comes
                for sock in trickle:
                    try:
                        sock.send(b"x")
                    except OSError:
                        pass
                assert _legitimate_client(url) == (200, 200)
            assert _closed_by_server(trickle[0], 6.0)
            assert _closed_by_server(trickle[-1], 6.0)
        finally:
            for sock in trickle + silent:
                sock.close()


def test_beyond_the_connection_cap_the_oldest_idle_connection_makes_room():
    """With --limit-connections 40 (and every timeout far longer than the test), 30 silent
    sockets, 10 that send a request head a byte at a time and 10 slow bodies of queries fill
    the cap: a new client's requests are still answered (each new connection closed the
    oldest that had no request being worked on), and the first silent socket was closed."""
    args = ("--limit-concurrency", "8", "--limit-connections", "40", "--header-timeout", "60",
            "--body-timeout", "60", "--keep-alive-timeout", "60")
    with running_server(*args) as url:
        silent = [_connect(url) for _ in range(30)]
        heads = _trickle_open(url, 10, b"POST /v1/conductivity HTTP/1.1\r\nhost: 1")
        bodies = _trickle_open(url, 10, _request("/v1/conductivity", b"{" + b" " * 10**6)[
            :-10**6] + b"{")
        try:
            assert _legitimate_client(url) == (200, 200)
            assert _closed_by_server(silent[0], 5.0)
        finally:
            for sock in silent + heads + bodies:
                sock.close()


def test_a_head_over_the_cap_is_a_431_and_the_server_answers_on():
    """50 MiB of headers were read in full and answered 200; now a head over
    --max-header-bytes (64 KiB by default) is a 431, the connection is closed, and the
    next client is answered."""
    with running_server() as url:
        with _connect(url) as sock:
            sock.sendall(b"GET /healthz HTTP/1.1\r\nhost: 127.0.0.1\r\n"
                         + (b"x-filler: " + b"a" * 8180 + b"\r\n") * 25)  # 200 KiB, open
            status, headers, body = _response(sock)
            assert status == 431 and b"max-header-bytes" in body
            assert headers.get("connection") == "close"
            assert _closed_by_server(sock, 5.0)
        assert _legitimate_client(url) == (200, 200)


# 4. big JSON bodies do not stall everyone (issue 25, case 4) ---------------------------------

def _million_items() -> bytes:
    """A valid JSON batch of 10⁶ items (about 20 MB; six-digit numbers)."""
    rng = np.random.default_rng(1)
    eta = ",".join(f"{v:.6f}" for v in rng.uniform(0.12, 0.16, 1_000_000))
    f = ",".join(f"{v:.6f}" for v in rng.uniform(-0.02, 0.04, 1_000_000))
    return f'{{"porosity": [{eta}], "fabric": [{f}], "conductivity": 100.0}}'.encode()


def test_a_column_over_the_item_limit_is_refused_before_parsing():
    """One array of 5·10⁶ items (19 MB, under the comma bound of 5n + 5 for all columns
    together) was parsed in full before its 413; each array is now held to the item limit
    on its raw bytes."""
    body = b'{"porosity": [' + b"0.1," * (5 * 1_000_000 - 1) + b'0.1], "fabric": [0], ' \
           b'"conductivity": 100}'
    with running_server() as url:
        with _connect(url, timeout=60) as sock:
            sock.sendall(_request("/v1/conductivity", body))
            status, _, answer = _response(sock)
        assert status == 413 and "nothing was parsed" in json.loads(answer)["detail"]


def _children(pid: int) -> list[tuple[int, str]]:
    """(pid, command line) of the processes whose parent is ``pid`` (Linux /proc)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            if int(fields[1]) == pid:
                found.append((int(stat.parent.name), (stat.parent / "cmdline").read_bytes()
                              .replace(b"\0", b" ").decode(errors="replace")))
        except (OSError, IndexError, ValueError):
            continue
    return found


def test_health_is_answered_while_four_million_item_bodies_are_parsed():
    """Four bodies of 10⁶ items sent at once (pydantic-core holds the GIL for a whole parse,
    so from a worker thread /healthz still waited seconds and a client got a 408): once all
    four are sent, ten health checks in a row and a small query are answered before the
    first of the four batches is, and all four are then answered 200. The parse ran in a
    parser process, a child of the server (how long health waits is the figure of
    benchmarks/stress_service.py's big-body attack, not a test's)."""
    if not Path("/proc/self/stat").exists():
        pytest.skip("needs Linux /proc")
    body = _million_items()
    proc, url = start_service(default_model_path())
    try:
        _four_bodies_and_a_client(url, body)
        parsers = [pid for pid, line in _children(proc.pid) if "multiprocessing" in line]
        assert parsers, _children(proc.pid)
    finally:
        stop_service(proc)
    deadline = time.time() + 10  # and the parser ends with the server (it was left, orphaned)
    while any(Path(f"/proc/{pid}").exists() for pid in parsers):
        assert time.time() < deadline, f"parser processes {parsers} outlived the server"
        time.sleep(0.05)


def _four_bodies_and_a_client(url: str, body: bytes) -> None:
    with httpx.Client(timeout=60) as health:
        assert health.get(url + "/healthz").status_code == 200
        order: list[str] = []
        statuses: list[int] = []
        sent = [threading.Event() for _ in range(4)]

        def send(i):
            with _connect(url, timeout=120) as sock:
                sock.sendall(_request("/v1/conductivity", body))
                sent[i].set()
                statuses.append(_response(sock)[0])
            order.append("batch")

        threads = [threading.Thread(target=send, args=(i,)) for i in range(4)]
        for t in threads:
            t.start()
        for event in sent:
            assert event.wait(120)
        for _ in range(10):
            assert health.get(url + "/healthz").status_code == 200
            order.append("health")
        r = health.post(url + "/v1/conductivity", content=GOOD,
                        headers={"content-type": "application/json"})
        assert r.status_code == 200
        order.append("query")
        for t in threads:
            t.join(120)
    assert statuses == [200] * 4
    assert order[:11] == ["health"] * 10 + ["query"], order


def test_over_the_work_limit_a_request_gets_a_json_503():
    """--limit-concurrency counts requests being worked on: with a limit of 1, a query sent
    while a 10⁶-item batch is being worked on gets a JSON 503 with Retry-After, while 30
    silent sockets beside them (which counted, before) change nothing; then it is answered."""
    body = _million_items()
    with running_server("--limit-concurrency", "1", "--limit-connections", "64") as url:
        silent = [_connect(url) for _ in range(30)]
        try:
            assert _legitimate_client(url) == (200, 200)
            with _connect(url, timeout=120) as big:
                big.sendall(_request("/v1/conductivity", body))
                time.sleep(0.2)  # its body has arrived; it is being parsed
                r = httpx.post(url + "/v1/conductivity", content=GOOD, timeout=30,
                               headers={"content-type": "application/json"})
                assert r.status_code == 503 and "limit-concurrency" in r.json()["detail"]
                assert r.headers["retry-after"] == "1"
                assert _response(big)[0] == 200
            assert _legitimate_client(url) == (200, 200)
        finally:
            for sock in silent:
                sock.close()


def test_an_answer_before_the_body_says_connection_close_and_a_late_body_keeps_alive(server):
    """A request refused before its body has come (here a 415) is answered with
    ``connection: close`` and the connection ends after it (the client must not reuse it: it
    used to be half-closed silently, and a client that reused it got nothing). A body that
    comes in two parts and is read keeps the connection for the next request."""
    with _connect(server) as sock:
        request = _request("/v1/conductivity", GOOD, content_type="text/plain")
        sock.sendall(request[:-20])
        status, headers, _ = _response(sock)
        assert status == 415 and headers.get("connection") == "close"
        assert _closed_by_server(sock, 5.0)
    with _connect(server) as sock:
        request = _request("/v1/conductivity", GOOD)
        sock.sendall(request[:-20])
        time.sleep(0.2)
        sock.sendall(request[-20:])
        status, headers, _ = _response(sock)
        assert status == 200 and headers.get("connection") != "close"
        sock.sendall(request)
        assert _response(sock)[0] == 200
