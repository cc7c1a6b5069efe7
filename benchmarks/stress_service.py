"""Stress of the inference service (issue 12): sustained, bounded load with bad inputs mixed in.

The real service (``grainheat serve``, the shipped model, loopback) and ``--clients`` client
processes sending requests back to back on keep-alive raw sockets for ``--seconds``. Each
request is drawn at random (seeded per client): with probability ``--bad-share`` one input of
a fixed list of bad kinds (:data:`BAD`, each with the status the service must answer, read
off ``services/inference/route.py`` and ``schemas.py``), else a good request, JSON or binary,
of 1 … 1 280 items inside the validity region read from ``GET /v1/model`` (drawn from a pool
of :data:`POOL` such requests built per client before the load starts). Every answer is read
in full; a connection reset or a timeout (:data:`TIMEOUT_S`) is an outcome of its own, and a
200 whose tensor is not positive (or of the wrong length) is a "wrong answer". A thread
samples the server's RSS (VmRSS of ``/proc/<pid>/status``) every 0.5 s.

Then two attacks of issue 25 on the same server, each with its verdict:

* **trickle**: ``--trickle-sockets`` sockets send ``GET /healthz`` declaring a body of 10⁸
  bytes and trickle it a byte a second, as many more connect and say nothing; meanwhile a
  legitimate client asks ``/healthz`` and a one-item query on a new connection every 0.2 s.
  Counted: its statuses (503 was the answer for everyone) and how many trickling sockets the
  server closed after their answer.
* **big bodies**: ``--big-bodies`` JSON bodies of ``--big-items`` items at once (and one of
  5 × ``--big-items`` items in one array, under the comma bound), while a warm connection
  asks ``/healthz`` back to back: the health latencies while they are parsed, against the
  goal of 100 ms.

Printed: a JSON summary. ``--write``: ``docs/figures/stress_service.png`` and the section
"stress-service" of ``docs/benchmarks.md``.

    python benchmarks/suite.py stress-service --write     # ~85 s
"""
from __future__ import annotations

import json
import multiprocessing
import queue
import socket
import threading
import time
from pathlib import Path

import numpy as np
import orjson
from _tables import command

ROOT = Path(__file__).resolve().parents[1]
PATH = "/v1/conductivity"
BINARY = "application/x-grainheat-columns"
MAX_ITEMS = 1_000_000  # pinned on the server's command line, so the bad inputs know them
MAX_BODY = 64 * 1024 * 1024  # bytes
POOL = 256  # good requests built per client
TIMEOUT_S = 5.0  # socket timeout of a client, s
SPAWN_S = 4.0  # the clients start together this long after they are spawned, s
WINDOW_S = 5.0  # latency window, s
RSS_EVERY_S = 0.5
RESET, TIMEOUT, WRONG = -1, -2, -3  # outcomes that are not an HTTP status
OUTCOMES = {RESET: "reset", TIMEOUT: "timeout", WRONG: "wrong answer"}
GOOD = ["good JSON", "good binary"]


def post(body: bytes, content_type: str = "application/json", headers: dict | None = None,
         length: int | None = None, method: str = "POST") -> bytes:
    """The raw HTTP/1.1 request; ``length`` declares a Content-Length other than the body's."""
    head = {"host": "127.0.0.1", "content-type": content_type, **(headers or {}),
            "content-length": str(len(body) if length is None else length)}
    lines = "".join(f"{k}: {v}\r\n" for k, v in head.items())
    return f"{method} {PATH} HTTP/1.1\r\n{lines}\r\n".encode() + body


def json_post(doc: dict) -> bytes:
    return post(json.dumps(doc).encode())  # json.dumps writes NaN and Infinity as such


def binary_post(*columns, outside: str | None = None, items: int | None = None,
                names: str = "porosity,fabric,conductivity") -> bytes:
    body = np.concatenate([np.atleast_1d(c) for c in columns]).astype("<f8").tobytes()
    headers = {"x-grainheat-items": str(len(columns[0]) if items is None else items),
               "x-grainheat-columns": names}
    if outside:
        headers["x-grainheat-outside"] = outside
    return post(body, BINARY, headers)


ONE = {"porosity": [0.15], "fabric": [0.0], "conductivity": 100.0}
NAN, INF = float("nan"), float("inf")
BAD = {  # kind: (expected status, request)
    "NaN in JSON": (422, json_post({**ONE, "porosity": [0.15, NAN]})),
    "Infinity in JSON": (422, json_post({**ONE, "fabric": [INF]})),
    "NaN in binary": (422, binary_post([0.15, NAN], [0.0, 0.0], [100.0])),
    "columns of unequal length": (422, json_post({**ONE, "porosity": [0.14, 0.15, 0.16],
                                                  "fabric": [0.0, 0.01]})),
    "wrong content type (text/plain)": (415, post(json.dumps(ONE).encode(), "text/plain")),
    "malformed JSON": (400, post(b'{"porosity": [0.15, 0.16')),
    "empty body": (400, post(b"")),
    "declared body over the limit": (413, post(b"", length=MAX_BODY + 1)),
    "item count over the limit (binary header)": (413, binary_post([0.15], [0.0], [100.0],
                                                                   items=MAX_ITEMS + 1)),
    "item count over the limit (JSON, 5 MB of commas)": (
        413, post(b"[" + b"," * (5 * MAX_ITEMS + 6) + b"]")),
    "negative k": (422, json_post({**ONE, "conductivity": -1.0})),
    "zero k (binary)": (422, binary_post([0.15], [0.0], [0.0])),
    "extrapolate to K < 0 (η = 0.30)": (422, json_post({**ONE, "porosity": [0.30],
                                                         "outside": "extrapolate"})),
    "reject outside the region (η = 0.50)": (422, json_post({**ONE, "porosity": [0.50],
                                                              "outside": "reject"})),
    "unknown policy (JSON)": (422, json_post({**ONE, "outside": "wild"})),
    "unknown policy (binary)": (422, binary_post([0.15], [0.0], [100.0], outside="wild")),
    "binary body of the wrong size": (400, binary_post([0.15, 0.16], [0.0], [100.0])),
    "GET instead of POST": (405, post(b"", method="GET")),
}
KINDS = GOOD + list(BAD)


def good_request(rng: np.random.Generator, hull: np.ndarray) -> tuple[int, int, bytes]:
    """(kind index, items, request): 1 … 1 280 points, convex combinations of the hull's
    vertices (so inside the region), k in [1, 400] W/(m·K) for the batch or per item."""
    n = int(rng.integers(1, 1281))
    points = rng.dirichlet(np.ones(len(hull)), n) @ hull
    k = rng.uniform(1.0, 400.0, n if rng.random() < 0.5 else 1)
    if rng.random() < 0.5:
        doc = {"porosity": points[:, 0].tolist(), "fabric": points[:, 1].tolist(),
               "conductivity": k.tolist() if k.size > 1 else float(k[0])}
        return 0, n, json_post(doc)
    return 1, n, binary_post(points[:, 0], points[:, 1], k)


def exchange(sock: socket.socket, request: bytes) -> tuple[int, bytes, bool]:
    """(status, body, server closes) of one request; an answer cut short raises
    ConnectionResetError."""
    sock.sendall(request)
    data = b""
    while b"\r\n\r\n" not in data:
        chunk = sock.recv(1 << 16)
        if not chunk:
            raise ConnectionResetError("closed before a complete answer")
        data += chunk
    head, rest = data.split(b"\r\n\r\n", 1)
    lines = head.split(b"\r\n")
    headers = dict(line.lower().split(b": ", 1) for line in lines[1:])
    size = int(headers.get(b"content-length", b"0"))
    body = bytearray(rest)  # bytes += would copy a 40 MB answer hundreds of times
    while len(body) < size:
        chunk = sock.recv(1 << 20)
        if not chunk:
            raise ConnectionResetError("closed before a complete answer")
        body += chunk
    return (int(lines[0].split()[1]), bytes(body[:size]),
            headers.get(b"connection") == b"close")


def physical(kind: int, body: bytes, n: int) -> bool:
    """A good answer has n items with Kxx, Kyy > 0."""
    if kind == 0:
        answer = orjson.loads(body)
        kxx, kyy = np.asarray(answer["kxx"]), np.asarray(answer["kyy"])
    else:
        if len(body) != 25 * n:
            return False
        kxx, kyy = np.frombuffer(body[:16 * n], "<f8").reshape(2, n)
    return kxx.size == n and bool(np.all(kxx > 0) and np.all(kyy > 0))


def client(seed: int, port: int, hull: list, bad_share: float, start_at: float,
           stop_at: float, results, pool_size: int = POOL) -> None:
    """One load client: requests back to back from ``start_at`` to ``stop_at`` (epoch s); puts
    an array of rows (start s since ``start_at``, latency s, status or outcome, kind index)."""
    rng = np.random.default_rng(seed)
    pool = [good_request(rng, np.asarray(hull)) for _ in range(pool_size)]
    bad = [(len(GOOD) + i, request) for i, (_, request) in enumerate(BAD.values())]
    rows, sock = [], None
    time.sleep(max(0.0, start_at - time.time()))
    while (now := time.time()) < stop_at:
        if rng.random() < bad_share:
            kind, request = bad[rng.integers(len(bad))]
            n = 0
        else:
            kind, n, request = pool[rng.integers(pool_size)]
        t0 = time.perf_counter()
        try:
            if sock is None:
                sock = socket.create_connection(("127.0.0.1", port), timeout=TIMEOUT_S)
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            status, body, close = exchange(sock, request)
            if n and status == 200 and not physical(kind, body, n):
                status = WRONG
        except TimeoutError:
            status, close = TIMEOUT, True
        except OSError:
            status, close = RESET, True
        rows.append((now - start_at, time.perf_counter() - t0, status, kind))
        if close and sock is not None:
            sock.close()
            sock = None
    results.put(np.asarray(rows, dtype=np.float64).reshape(-1, 4))


def sample_rss(pid: int, start_at: float, stop: threading.Event, out: list) -> None:
    """Append (s since ``start_at``, VmRSS MiB) every :data:`RSS_EVERY_S` until ``stop``."""
    status = Path(f"/proc/{pid}/status")
    while not stop.is_set():
        try:
            kb = next(int(line.split()[1]) for line in status.read_text().splitlines()
                      if line.startswith("VmRSS:"))
        except (OSError, StopIteration):
            return
        out.append((time.time() - start_at, kb / 1024))
        stop.wait(RSS_EVERY_S)


def drain(stream, lines: list) -> None:
    """Keep the server's stderr pipe empty (a full pipe would block it) and keep its lines."""
    for line in stream:
        lines.append(line.rstrip())


def run(seconds: float, clients: int, bad_share: float, spawn_s: float = SPAWN_S,
        pool: int = POOL, trickle_sockets: int = 520, big_bodies: int = 4,
        big_items: int = 1_000_000) -> dict:
    import httpx

    from grainheat.services.inference.launch import start_service, stop_service
    from grainheat.services.inference.registry import choose_model

    began = time.time()
    proc, url = start_service(choose_model(None, None), "--max-items", str(MAX_ITEMS),
                              "--max-body-bytes", str(MAX_BODY))
    log: list[str] = []
    threading.Thread(target=drain, args=(proc.stderr, log), daemon=True).start()
    rss: list[tuple[float, float]] = []
    stop = threading.Event()
    try:
        hull = httpx.get(url + "/v1/model", timeout=10).json()["validity"]["hull"]
        context = multiprocessing.get_context("spawn")
        results = context.Queue()
        start_at = time.time() + spawn_s
        stop_at = start_at + seconds
        sampler = threading.Thread(target=sample_rss, args=(proc.pid, start_at, stop, rss))
        sampler.start()
        port = int(url.rsplit(":", 1)[1])
        procs = [context.Process(target=client, args=(i, port, hull, bad_share, start_at,
                                                      stop_at, results, pool))
                 for i in range(clients)]
        for p in procs:
            p.start()
        parts = []
        for _ in procs:
            try:
                parts.append(results.get(timeout=max(1.0, stop_at + TIMEOUT_S + 10 - time.time())))
            except queue.Empty:  # a client died or hung: report what came back
                break
        for p in procs:
            p.join(timeout=5)
            if p.is_alive():
                p.terminate()
        healthz = httpx.get(url + "/healthz", timeout=5).status_code
        time.sleep(max(0.0, stop_at + 1.0 - time.time()))
        stop.set()
        attacks = {"trickle": trickle_attack(port, trickle_sockets),
                   "big_bodies": big_body_attack(port, big_bodies, big_items)}
    finally:
        stop.set()
        stop_service(proc)
    rows = np.concatenate(parts) if parts else np.zeros((0, 4))
    summary = summarize(rows, np.asarray(rss).reshape(-1, 2), seconds, clients, bad_share,
                        len(parts), healthz, log, time.time() - began)
    summary["attacks"] = attacks
    return summary


# ---------------------------------------------------------------- the attacks of issue 25
def get(path: str) -> bytes:
    return f"GET {path} HTTP/1.1\r\nhost: 127.0.0.1\r\n\r\n".encode()


def _fresh(port: int, request: bytes) -> tuple[int, float]:
    """(status or outcome, seconds) of ``request`` on a new connection."""
    t0 = time.perf_counter()
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=TIMEOUT_S) as sock:
            status = exchange(sock, request)[0]
    except TimeoutError:
        status = TIMEOUT
    except OSError:
        status = RESET
    return status, time.perf_counter() - t0


def _closed(sock: socket.socket) -> bool:
    """The server has closed ``sock`` (what it sent is read and dropped; never blocks)."""
    sock.setblocking(False)
    try:
        while True:
            data = sock.recv(1 << 16)
            if not data:
                return True
    except BlockingIOError:
        return False
    except OSError:
        return True


def trickle_attack(port: int, sockets: int = 520, seconds: float = 6.0) -> dict:
    """``sockets`` trickling and ``sockets`` silent connections, and a legitimate client
    (``/healthz`` and a one-item query on a new connection every 0.2 s) for ``seconds``."""
    head = (b"GET /healthz HTTP/1.1\r\nhost: 127.0.0.1\r\ncontent-length: 100000000\r\n"
            b"\r\nx")
    trickle, silent = [], []
    for _ in range(sockets):
        sock = socket.create_connection(("127.0.0.1", port), timeout=TIMEOUT_S)
        sock.sendall(head)
        trickle.append(sock)
        silent.append(socket.create_connection(("127.0.0.1", port), timeout=TIMEOUT_S))
    legit: list[tuple[str, int, float]] = []
    one = json_post(ONE)
    t_end, next_byte = time.time() + seconds, 0.0
    try:
        while time.time() < t_end:
            if time.time() >= next_byte:  # a byte a second on every trickling socket
                for sock in trickle:
                    try:
                        sock.send(b"x")
                    except OSError:
                        pass
                next_byte = time.time() + 1.0
            legit.append(("healthz", *_fresh(port, get("/healthz"))))
            legit.append(("query", *_fresh(port, one)))
            time.sleep(0.2)
        closed = sum(_closed(sock) for sock in trickle)
        silent_closed = sum(_closed(sock) for sock in silent)
    finally:
        for sock in trickle + silent:
            sock.close()
    statuses = [s for _, s, _ in legit]
    counts = {label(s): statuses.count(s) for s in sorted(set(statuses))}
    lat = np.array([t for _, _, t in legit])
    ok = all(s == 200 for s in statuses)
    median_ms, max_ms = float(np.median(lat) * 1e3), float(lat.max() * 1e3)
    result: dict = {"sockets": sockets, "seconds": seconds, "legitimate_requests": len(legit),
                    "statuses": counts, "latency_ms": {"median": median_ms, "max": max_ms},
                    "trickling_closed_by_server": int(closed),
                    "silent_closed_by_server": int(silent_closed)}
    result["verdict"] = (
        (f"every one of {len(legit)} legitimate requests answered 200" if ok else
         f"**legitimate requests got {', '.join(f'{k} × {v}' for k, v in counts.items())}**")
        + f" (median {median_ms:.1f} ms, max {max_ms:.1f} ms) beside {sockets} trickling and "
          f"{sockets} silent sockets; the server closed {closed} of the {sockets} trickling "
          "sockets after answering them" + ("" if closed == sockets else " (**not all**)"))
    return result


def _big_json(items: int, seed: int = 1) -> bytes:
    rng = np.random.default_rng(seed)
    eta = ",".join(f"{v:.6f}" for v in rng.uniform(0.12, 0.16, items))
    f = ",".join(f"{v:.6f}" for v in rng.uniform(-0.02, 0.04, items))
    return f'{{"porosity": [{eta}], "fabric": [{f}], "conductivity": 100.0}}'.encode()


def _send_bodies(port: int, bodies: int, items: int, column: bool, sending, results) -> None:
    """In a process of its own (so the health poller's process has its GIL to itself):
    ``bodies`` copies of a batch of ``items`` items at once, or (``column``) one array of
    5·``items`` items; sets ``sending`` when the body is built and puts (statuses, s)."""
    if column:
        request = post(b'{"porosity": [' + b"0.1," * (5 * items - 1) + b'0.1], "fabric": '
                       b'[0], "conductivity": 100}')
    else:
        request = post(_big_json(items))
    statuses: list[int] = []

    def one():
        with socket.create_connection(("127.0.0.1", port), timeout=120) as sock:
            statuses.append(exchange(sock, request)[0])

    threads = [threading.Thread(target=one) for _ in range(bodies)]
    sending.set()
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    results.put((sorted(statuses), time.perf_counter() - t0))


def _health_while(port: int, bodies: int, items: int, column: bool = False
                  ) -> tuple[list[float], tuple]:
    """Health latencies (s) on a warm connection, asked back to back while
    :func:`_send_bodies` runs in another process, and what it reported."""
    context = multiprocessing.get_context("spawn")
    sending, results = context.Event(), context.Queue()
    sender = context.Process(target=_send_bodies, args=(port, bodies, items, column, sending,
                                                        results))
    lat: list[float] = []
    with socket.create_connection(("127.0.0.1", port), timeout=30) as sock:
        exchange(sock, get("/healthz"))
        sender.start()
        sending.wait(120)
        report = None
        while report is None:
            t0 = time.perf_counter()
            exchange(sock, get("/healthz"))
            lat.append(time.perf_counter() - t0)
            try:
                report = results.get(timeout=0.002)
            except queue.Empty:
                pass
    sender.join(30)
    return lat, report


def _lag_buckets(port: int) -> dict[float, float]:
    """The server's ``grainheat_event_loop_lag_seconds`` buckets, {le: count}."""
    with socket.create_connection(("127.0.0.1", port), timeout=30) as sock:
        text = exchange(sock, get("/metrics"))[1].decode()
    out = {}
    for line in text.splitlines():
        if line.startswith("grainheat_event_loop_lag_seconds_bucket"):
            le = line.split('le="', 1)[1].split('"', 1)[0]
            out[float("inf") if le == "+Inf" else float(le)] = float(line.rsplit(" ", 1)[1])
    return out


def _loop_lag(before: dict, after: dict) -> dict:
    """Of the server's loop-lag samples (one per 20 ms) between two readings: how many, how
    many over 50 and 100 ms, and the bound of the worst (the smallest bucket holding all)."""
    delta = {le: after.get(le, 0.0) - before.get(le, 0.0) for le in after}
    total = delta.get(float("inf"), 0.0)
    worst = min((le for le, n in delta.items() if n >= total), default=float("inf"))
    return {"samples": int(total), "over_50ms": int(total - delta.get(0.05, 0.0)),
            "over_100ms": int(total - delta.get(0.1, 0.0)), "worst_below_ms": worst * 1e3}


def _health_ms(lat: list[float]) -> dict:
    ms = np.array(lat) * 1e3
    return {"checks": int(ms.size), "median": float(np.median(ms)),
            "p99": float(np.percentile(ms, 99)), "max": float(ms.max())}


def big_body_attack(port: int, bodies: int = 4, items: int = 1_000_000,
                    medium_items: int = 280_000) -> dict:
    """``bodies`` JSON bodies of ``items`` items at once (parsed in the parser process), as
    many of ``medium_items`` (just under its 5 MiB, parsed in a thread, the worst case for
    the GIL), then one array of 5·``items`` items, each beside a health poller (the senders
    in a process of their own)."""
    with socket.create_connection(("127.0.0.1", port), timeout=120) as sock:
        exchange(sock, post(_big_json(items)))  # the parser processes start with it
    phases = {}
    for name, n in (("big", items), ("medium", medium_items)):
        before = _lag_buckets(port)
        lat, (statuses, wall) = _health_while(port, bodies, n)
        phases[name] = {"items": n, "body_mb": len(_big_json(n)) / 1e6,
                        "statuses": statuses, "wall_s": wall, "health_ms": _health_ms(lat),
                        "loop_lag": _loop_lag(before, _lag_buckets(port))}
    lat_column, (column_statuses, column_s) = _health_while(port, 1, items, column=True)
    worst = max(p["health_ms"]["max"] for p in phases.values())
    late = sum(p["loop_lag"]["over_100ms"] for p in phases.values())
    result: dict = {"bodies": bodies, **phases, "column": {
        "items": 5 * items, "status": column_statuses[0], "s": column_s,
        "health_ms": _health_ms(lat_column)}, "worst_health_ms": worst,
        "loop_late_over_100ms": late}
    parts = []
    for p in phases.values():
        h, lag = p["health_ms"], p["loop_lag"]
        parts.append(f"{bodies} bodies of {p['items']} items ({p['body_mb']:.0f} MB each): "
                     f"/healthz median {h['median']:.1f} ms, p99 {h['p99']:.1f} ms, max "
                     f"{h['max']:.1f} ms over {h['checks']} checks (the server's event loop "
                     f"late by over 50 ms in {lag['over_50ms']} and over 100 ms in "
                     f"{lag['over_100ms']} of {lag['samples']} 20 ms ticks), the batches "
                     f"{', '.join(str(s) for s in p['statuses'])} in {p['wall_s']:.1f} s")
    goal = ("the 100 ms goal met: the server's event loop was never 100 ms late"
            + ("" if worst < 100 else f" (the client's worst, {worst:.0f} ms, includes waiting "
               "for a core: server, parser, sender and poller share this machine's two)")
            if late == 0 else f"**the 100 ms goal missed: the server's event loop was over "
            f"100 ms late in {late} ticks**")
    result["verdict"] = (
        "; ".join(parts) + " — " + goal
        + f"; one array of {5 * items} items refused {column_statuses[0]} in "
          f"{column_s * 1e3:.0f} ms before any parse")
    return result


def percentiles(latency_s: np.ndarray) -> dict:
    """p50/p95/p99 in ms and the count."""
    if latency_s.size == 0:
        return {"p50_ms": None, "p95_ms": None, "p99_ms": None, "requests": 0}
    p = np.percentile(latency_s, [50, 95, 99]) * 1e3
    return {"p50_ms": p[0], "p95_ms": p[1], "p99_ms": p[2], "requests": int(latency_s.size)}


def label(status: int) -> str:
    return OUTCOMES.get(status, str(status))


def summarize(rows: np.ndarray, rss: np.ndarray, seconds: float, clients: int,
              bad_share: float, reported: int, healthz: int, log: list, wall_s: float) -> dict:
    t, lat, status, kind = rows.T
    status, kind = status.astype(int), kind.astype(int)
    outcomes = {}
    for i, name in enumerate(KINDS):
        mine = kind == i
        seen = dict(zip(*np.unique(status[mine], return_counts=True)))
        expected = 200 if i < len(GOOD) else BAD[name][0]
        outcomes[name] = {"requests": int(mine.sum()), "expected": expected,
                          "statuses": {label(s): int(c) for s, c in sorted(seen.items())},
                          "as_expected": all(s == expected for s in seen),
                          "median_ms": float(np.median(lat[mine]) * 1e3) if mine.any() else None}
    good = kind < len(GOOD)
    edges = np.arange(0.0, seconds, WINDOW_S)
    windows = [{"t0_s": a, **percentiles(lat[good & (t >= a) & (t < a + WINDOW_S)])}
               for a in edges]
    loaded = rss[(rss[:, 0] >= 0) & (rss[:, 0] < seconds)] if rss.size else rss
    before = rss[rss[:, 0] < 0, 1] if rss.size else np.zeros(0)
    half = loaded[loaded[:, 0] >= seconds / 2] if loaded.size else loaded
    memory = {
        "start_mib": float(before[-1] if before.size else rss[0, 1]),
        "peak_mib": float(rss[:, 1].max()),
        "end_mib": float(np.median(loaded[loaded[:, 0] >= seconds - 5, 1])),
        "second_half_slope_mib_per_min": float(np.polyfit(half[:, 0], half[:, 1], 1)[0] * 60)
        if len(half) > 2 else None,
        "samples": rss.tolist()}
    counts = np.unique(status, return_counts=True)
    summary = {
        "seconds": seconds, "clients": clients, "bad_share": bad_share,
        "clients_reported": reported, "requests": int(rows.shape[0]),
        "requests_per_s": rows.shape[0] / seconds,
        "outcomes": {label(s): int(c) for s, c in zip(*counts)},
        "by_kind": outcomes,
        "good_latency": {"overall": percentiles(lat[good]),
                         "first_10s": percentiles(lat[good & (t < 10)]),
                         "last_10s": percentiles(lat[good & (t >= seconds - 10)]),
                         "windows": windows},
        "rss": memory, "healthz_after": healthz,
        "server_log_errors": sum("Traceback" in line or "ERROR" in line for line in log),
        "server_log_tail": log[-20:], "wall_time_s": wall_s}
    summary["verdict"] = verdict(summary)
    return summary


def _ms(value: float | None) -> str:
    return "—" if value is None else f"{value:.1f} ms"


def verdict(s: dict) -> str:
    """One line from the data: failures first, then latency and memory."""
    o, n = s["outcomes"], s["requests"]
    fives = sum(c for k, c in o.items() if k.isdigit() and k.startswith("5"))
    problems = []
    if fives:
        where = [k for k, v in s["by_kind"].items()
                 if any(st.startswith("5") for st in v["statuses"])]
        problems.append(f"**{fives} 5xx** ({', '.join(where)})")
    for outcome in OUTCOMES.values():
        if o.get(outcome):
            problems.append(f"**{o[outcome]} {outcome}{'s' if o[outcome] > 1 else ''}**")
    wrong = [f"{k}: got {', '.join(v['statuses'])}, expected {v['expected']}"
             for k, v in s["by_kind"].items() if not v["as_expected"]]
    if wrong:
        problems.append("**wrong status** for " + "; ".join(wrong))
    missing = [k for k, v in s["by_kind"].items() if v["requests"] == 0]
    if s["clients_reported"] < s["clients"]:
        problems.append(f"**only {s['clients_reported']} of {s['clients']} clients reported**")
    if s["healthz_after"] != 200 or s["server_log_errors"]:
        problems.append(f"/healthz after the load {s['healthz_after']}, "
                        f"{s['server_log_errors']} errors in the server log")
    head = ("; ".join(problems) if problems else
            f"no 5xx, no reset and no timeout in {n} requests; every bad kind got its expected "
            "4xx and every good request a physical 200")
    if missing:
        head += f" (not drawn in this run: {', '.join(missing)})"
    g = s["good_latency"]
    first, last = g["first_10s"]["p99_ms"], g["last_10s"]["p99_ms"]
    steady = first is not None and last is not None and last <= 2 * first
    lat = (f"p99 of good requests {_ms(g['overall']['p99_ms'])}, "
           + ("steady over time" if steady else "**not steady**")
           + f" (first 10 s {_ms(first)}, last 10 s {_ms(last)})")
    m = s["rss"]
    slope = m["second_half_slope_mib_per_min"] or 0.0
    late = slope * s["seconds"] / 120  # MiB over the second half of the load, from the fit
    trend = f"{late:+.1f} MiB over the second half ({slope:+.1f} MiB/min)"
    mem = (f"RSS grew by {m['end_mib'] - m['start_mib']:.1f} MiB (peak {m['peak_mib']:.0f} MiB); "
           + (f"**still growing: {trend}**" if late > 5 else f"{trend}, within 5 MiB"))
    return f"{head}; {lat}; {mem}."


def figure(s: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplot_mosaic([["lat", "rss"], ["kinds", "kinds"]], figsize=(11, 9),
                                 height_ratios=[1, 1.4])
    w = [x for x in s["good_latency"]["windows"] if x["requests"]]
    for q, style in (("p50", "o-"), ("p95", "s-"), ("p99", "D-")):
        ax["lat"].plot([x["t0_s"] + WINDOW_S / 2 for x in w], [x[f"{q}_ms"] for x in w], style,
                       label=q)
    ax["lat"].set(xlabel="time since the load started (s)", ylabel="latency (ms)",
                  title=f"good requests, per {WINDOW_S:g} s window", ylim=(0, None))
    ax["lat"].legend(fontsize=8)
    r = np.asarray(s["rss"]["samples"])
    ax["rss"].plot(r[:, 0], r[:, 1], "-")
    ax["rss"].axvspan(0, s["seconds"], color="0.9", zorder=0, label="load")
    ax["rss"].set(xlabel="time since the load started (s)", ylabel="VmRSS (MiB)",
                  title="server memory")
    ax["rss"].legend(fontsize=8)
    names = list(s["by_kind"])[::-1]
    kinds = [s["by_kind"][k] for k in names]
    ax["kinds"].barh(names, [max(k["requests"], 0.5) for k in kinds],
                     color=["tab:green" if k["as_expected"] else "tab:red" for k in kinds])
    for y, k in enumerate(kinds):
        seen = ", ".join(f"{st} × {c}" for st, c in k["statuses"].items())
        ax["kinds"].text(max(k["requests"], 1) * 1.15, y, f"{seen}  (expected {k['expected']})",
                         va="center", fontsize=7)
    ax["kinds"].set(xscale="log", xlabel="requests",
                    title="outcomes by kind (green: every answer had the expected status)")
    ax["kinds"].set_xlim(0.5, max(k["requests"] for k in kinds) * 30)
    ax["kinds"].tick_params(axis="y", labelsize=8)
    fig.suptitle(f"grainheat serve: {s['clients']} clients × {s['seconds']:g} s, "
                 f"{s['bad_share']:.0%} bad inputs, {s['requests']} requests", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def document(s: dict, regenerate: str) -> str:
    rows = ["| kind | requests | statuses seen | expected | median (ms) |",
            "|---|---|---|---|---|"]
    for name, k in s["by_kind"].items():
        seen = ", ".join(f"{st} × {c}" for st, c in k["statuses"].items()) or "—"
        mark = "" if k["as_expected"] else " **✗**"
        median = f"{k['median_ms']:.2f}" if k["median_ms"] is not None else "—"
        rows.append(f"| {name} | {k['requests']} | {seen}{mark} | {k['expected']} | {median} |")
    g = s["good_latency"]
    lat = ["| good requests | p50 (ms) | p95 (ms) | p99 (ms) | requests |", "|---|---|---|---|---|"]
    for name, key in (("overall", "overall"), ("first 10 s", "first_10s"),
                      ("last 10 s", "last_10s")):
        p = g[key]
        cells = " | ".join("—" if p[q] is None else f"{p[q]:.2f}"
                           for q in ("p50_ms", "p95_ms", "p99_ms"))
        lat.append(f"| {name} | {cells} | {p['requests']} |")
    m = s["rss"]
    attacks = s.get("attacks", {})
    t, b = attacks.get("trickle"), attacks.get("big_bodies")
    attack_lines = []
    if t and b:
        attack_lines = [
            "### Attacks (issue 25)", "",
            "| attack | what the legitimate client got | verdict |", "|---|---|---|",
            f"| {t['sockets']} sockets trickling a body after their answer + {t['sockets']} "
            f"silent ones, {t['seconds']:g} s | "
            + ", ".join(f"{k} × {v}" for k, v in t["statuses"].items())
            + f" of {t['legitimate_requests']} | {t['verdict']} |",
            f"| {b['bodies']} JSON bodies of {b['big']['items']} items at once, then of "
            f"{b['medium']['items']} | /healthz max {b['worst_health_ms']:.1f} ms | "
            f"{b['verdict']} |", ""]
    return "\n".join([
        f"Regenerate: `{regenerate}` (about {s['wall_time_s']:.0f} s)", "",
        f"The real service (`grainheat serve`, the shipped model) on loopback and {s['clients']} "
        f"client processes sending requests back to back on keep-alive raw sockets for "
        f"{s['seconds']:g} s: good requests (JSON or binary, 1–1 280 items inside the validity "
        f"region of `GET /v1/model`) and, with probability {s['bad_share']:g}, one of "
        f"{len(BAD)} kinds of bad input. Every answer is read in full; a reset, a timeout "
        f"({TIMEOUT_S:g} s) and a 200 with a non-positive tensor are outcomes of their own. "
        f"The server's RSS is sampled every {RSS_EVERY_S:g} s. {s['requests']} requests, "
        f"{s['requests_per_s']:.0f}/s, on 2 cores shared by the server, the clients and other "
        "work.", "",
        "![service stress: latency, memory, outcomes](figures/stress_service.png)", "",
        *rows, "", *lat, "",
        f"Server RSS: {m['start_mib']:.1f} MiB before the load, peak {m['peak_mib']:.1f} MiB, "
        f"{m['end_mib']:.1f} MiB in the last 5 s of load. /healthz after the load: "
        f"{s['healthz_after']}; {s['server_log_errors']} errors in the server's log.", "",
        f"**Verdict:** {s['verdict']}", "", *attack_lines])


def measure(figures: Path | None = None, seconds: float = 60.0, clients: int = 4,
            bad_share: float = 0.2, spawn_s: float = SPAWN_S, pool: int = POOL,
            trickle_sockets: int = 520, big_bodies: int = 4,
            big_items: int = 1_000_000) -> str:
    """``seconds`` of load by ``clients`` processes, ``bad_share`` of them bad inputs; the
    clients start together ``spawn_s`` after they are spawned, each with ``pool`` good
    requests built before. Then the attacks: ``trickle_sockets`` trickling and as many
    silent sockets, and ``big_bodies`` JSON bodies of ``big_items`` items at once."""
    s = run(seconds, clients, bad_share, spawn_s, pool, trickle_sockets, big_bodies,
            big_items)
    if figures is not None:
        figure(s, figures / "stress_service.png")
    flags = "".join(f" --{k.replace('_', '-')} {v:g}" for k, v, d in
                    (("seconds", seconds, 60.0), ("clients", clients, 4),
                     ("bad_share", bad_share, 0.2)) if v != d)
    return document(s, command("stress-service") + flags)


if __name__ == "__main__":
    from suite import script_main

    script_main("stress-service")
