"""``grainheat bench serve``: the service on loopback against its two floors, in one run.

* Transport floor: a bare uvicorn ASGI echo (:mod:`services.inference.echo`) sent the very
  same request bodies by the same raw httpx client, so a ratio is the service's own cost.
* Model floor: the same model in-process (``Surrogate.conductivity``, validity test and
  scaling included) against bare onnxruntime on the same float32 inputs.

Batches of 1, 1 280 and 10⁵ items in JSON and binary (median and p99 of ``repeats`` round
trips), our typed client for 1 280 binary items, then ``clients`` processes sending 1 280-item
binary requests for ``seconds`` (bounded) for the throughput in items/s.
"""
from __future__ import annotations

import json
import multiprocessing
import socket
import statistics
import subprocess
import sys
import time
from typing import Any

import httpx
import numpy as np

from grainheat.services.inference.launch import free_port, start_service, stop_service

from .client import ConductivityClient

BINARY = "application/x-grainheat-columns"


def _percentile(values, q):
    return float(np.percentile(np.asarray(values), q))


def _bodies(rng, n: int) -> dict[str, tuple[bytes, dict]]:
    eta, f = rng.uniform(0.11, 0.17, n), rng.uniform(-0.02, 0.06, n)
    binary = (np.concatenate([eta, f, [100.0]]).astype("<f8").tobytes(),
              {"content-type": BINARY, "x-grainheat-items": str(n),
               "x-grainheat-columns": "porosity,fabric,conductivity"})
    text = (json.dumps({"porosity": eta.tolist(), "fabric": f.tolist(),
                        "conductivity": 100.0}).encode(), {"content-type": "application/json"})
    return {"json": text, "binary": binary}


def _paired_round_trips(client, urls: tuple[str, str], body: bytes, headers: dict,
                        count: int) -> tuple[list[float], list[float]]:
    """Round-trip times to the service and to the echo, alternated request by request so
    both see the same load on the shared cores."""
    for url in urls:  # warm both connections
        assert client.post(url, content=body, headers=headers).status_code == 200
    times: tuple[list[float], list[float]] = ([], [])
    for _ in range(count):
        for url, out in zip(urls, times):
            t0 = time.perf_counter()
            response = client.post(url, content=body, headers=headers)
            out.append(time.perf_counter() - t0)
            assert response.status_code == 200
    return times


def _stats(times: list[float]) -> dict:
    return {"median_s": statistics.median(times), "p99_s": _percentile(times, 99)}


def _best_median(fn, count: int) -> float:
    times = []
    for _ in range(count):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def run_serve_benchmark(repeats: int = 200, seconds: float = 5.0, clients: int = 4) -> dict:
    # the load clients are spawned processes that import this module: the model's stack
    # (onnxruntime, numba) and the database's (h5py) stay out of their start-up
    from grainheat.services.inference.registry import default_model_path  # noqa: PLC0415 (start-up of the load clients: h5py)
    from grainheat.services.inference.surrogate import Surrogate  # noqa: PLC0415 (start-up of the load clients: onnxruntime, numba)

    model = Surrogate(default_model_path())
    rng = np.random.default_rng(0)
    eta, f = rng.uniform(0.11, 0.17, 1280), rng.uniform(-0.02, 0.06, 1280)
    x = np.column_stack([eta, f]).astype(np.float32)
    bare = _best_median(lambda: model.session.run(None, {model.input: x}), 20 * repeats)
    in_process = _best_median(lambda: model.conductivity(eta, f, 100.0), 20 * repeats)
    proc, url = start_service(default_model_path())
    echo_proc, echo_url = _start_echo()
    try:
        rows = []
        with httpx.Client() as client:
            for n in (1, 1280, 100_000):
                count = max(10, repeats // (1 + n // 5_000))
                row: dict[str, Any] = {"items": n}
                for label, (body, headers) in _bodies(rng, n).items():
                    times = _paired_round_trips(client, (url + "/v1/conductivity", echo_url),
                                                body, headers, count)
                    service, echo = _stats(times[0]), _stats(times[1])
                    row[label] = {**service, "echo_median_s": echo["median_s"],
                                  "ratio_to_echo": service["median_s"] / echo["median_s"]}
                rows.append(row)
        with ConductivityClient(url, binary_from=1) as typed:
            typed.conductivity(eta, f, 100.0)
            typed_median = _best_median(lambda: typed.conductivity(eta, f, 100.0), repeats)
        concurrent = _concurrent(url, clients, seconds)
    finally:
        stop_service(proc)
        stop_service(echo_proc)
    by_items = {r["items"]: r for r in rows}
    floor_rate = 1280 / in_process
    return {
        "batches": rows,
        "in_process_1280": {"bare_onnxruntime_s": bare, "surrogate_s": in_process,
                            "ratio": in_process / bare},
        "typed_client_1280_binary_s": typed_median,
        "concurrent": {**concurrent, "in_process_items_per_s": floor_rate},
        "goals": {
            "binary_1280_over_echo": by_items[1280]["binary"]["ratio_to_echo"],
            "one_item_over_echo": by_items[1]["binary"]["ratio_to_echo"],
            "one_item_json_over_echo": by_items[1]["json"]["ratio_to_echo"],
            "json_1280_over_echo": by_items[1280]["json"]["ratio_to_echo"],
            "json_100000_s": by_items[100_000]["json"]["median_s"],
            "in_process_over_bare_onnxruntime": in_process / bare,
            "concurrent_items_per_s": concurrent["items_per_s"]},
        "note": "2 cores shared by the server and the clients",
    }


def _start_echo():
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "grainheat.services.inference.echo",
                             str(port)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}/"
    deadline = time.time() + 30
    while time.time() < deadline:
        try:
            httpx.post(url, content=b"x")
            return proc, url
        except httpx.HTTPError:
            time.sleep(0.1)
    proc.kill()
    raise RuntimeError("the echo server did not start")


def _load(url: str, seconds: float, ready, results) -> None:
    """One load client: keep-alive HTTP/1.1 on a raw socket, the request bytes built once,
    so the client's own CPU per request is a few µs (httpx spends ~0.3 ms, which on two
    shared cores would measure the client, not the server). It connects and gets one answer,
    waits at the ``ready`` barrier for the other clients, then counts answers for ``seconds``
    (at most 200 000): a client that was slow to spawn starts late, never not at all."""
    body, headers = _bodies(np.random.default_rng(1), 1280)["binary"]
    host, port = url.removeprefix("http://").split(":")
    request = ("POST /v1/conductivity HTTP/1.1\r\nhost: 127.0.0.1\r\n"
               + "".join(f"{k}: {v}\r\n" for k, v in headers.items())
               + f"content-length: {len(body)}\r\n\r\n").encode() + body

    def round_trip(sock: socket.socket) -> None:
        sock.sendall(request)
        data = b""
        while b"\r\n\r\n" not in data:
            data += sock.recv(1 << 16)
        head, rest = data.split(b"\r\n\r\n", 1)
        assert head.startswith(b"HTTP/1.1 200"), head[:100]
        size = int(head.lower().split(b"content-length: ")[1].split(b"\r\n")[0])
        while len(rest) < size:
            rest += sock.recv(1 << 16)

    done = 0
    with socket.create_connection((host, int(port))) as sock:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        round_trip(sock)  # a warm connection first
        ready.wait(timeout=120)  # a client that never connects breaks the barrier: no hang
        started = time.time()
        while time.time() < started + seconds and done < 200_000:
            round_trip(sock)
            done += 1
    results.put((done, started, time.time()))


def _concurrent(url: str, clients: int, seconds: float) -> dict:
    """``clients`` processes (not threads: one GIL would bound the clients, not the server),
    started together at a barrier once each has a warm connection."""
    context = multiprocessing.get_context("spawn")
    results = context.Queue()
    ready = context.Barrier(clients)
    procs = [context.Process(target=_load, args=(url, seconds, ready, results))
             for _ in range(clients)]
    for p in procs:
        p.start()
    reports = [results.get(timeout=seconds + 120) for _ in procs]
    for p in procs:
        p.join(timeout=30)
    elapsed = max(r[2] for r in reports) - min(r[1] for r in reports)
    requests = sum(r[0] for r in reports)
    return {"clients": clients, "items_per_request": 1280, "requests": requests,
            "seconds": elapsed, "items_per_s": requests * 1280 / elapsed}
