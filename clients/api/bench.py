"""``grainheat bench serve``: the service on loopback against the in-process floor.

Starts ``grainheat serve`` on a free 127.0.0.1 port, then for batches of 1, 1 280 and 10⁵
items, in JSON and in binary, times ``repeats`` round trips with our client (median, p99);
the floor is the same model evaluated in-process (``Surrogate.conductivity``). Then 4
concurrent clients send 1 280-item binary requests for ``seconds`` (bounded) and the
throughput in items/s is reported.
"""
from __future__ import annotations

import statistics
import subprocess
import sys
import threading
import time
from typing import Any

import numpy as np

from grainheat.services.inference.launch import free_port, start_service, stop_service


def _percentile(values, q):
    return float(np.percentile(np.asarray(values), q))


def run_serve_benchmark(repeats: int = 200, seconds: float = 5.0, clients: int = 4) -> dict:
    from grainheat.services.inference.surrogate import Surrogate, default_model_path

    from .client import ConductivityClient

    model = Surrogate(default_model_path())
    proc, url = start_service(default_model_path())
    try:
        rng = np.random.default_rng(0)
        rows = []
        for n in (1, 1280, 100_000):
            eta, f = rng.uniform(0.11, 0.17, n), rng.uniform(-0.02, 0.06, n)
            floor = []
            for _ in range(max(5, repeats // (1 + n // 10_000))):
                t0 = time.perf_counter()
                model.conductivity(eta, f, 100.0)
                floor.append(time.perf_counter() - t0)
            row: dict[str, Any] = {"items": n,
                                   "in_process_median_s": statistics.median(floor)}
            for label, binary_from in (("json", 10**12), ("binary", 1)):
                with ConductivityClient(url, binary_from=binary_from) as client:
                    client.conductivity(eta, f, 100.0)  # warm the connection
                    times = []
                    count = max(5, repeats // (1 + n // 10_000))
                    for _ in range(count):
                        t0 = time.perf_counter()
                        client.conductivity(eta, f, 100.0)
                        times.append(time.perf_counter() - t0)
                row[label] = {"median_s": statistics.median(times), "p99_s": _percentile(times, 99),
                              "ratio_to_in_process": statistics.median(times)
                              / row["in_process_median_s"]}
            rows.append(row)
        echo = _echo_round_trip(repeats)
        eta, f = rng.uniform(0.11, 0.17, 1280), rng.uniform(-0.02, 0.06, 1280)
        done = [0] * clients
        stop = time.perf_counter() + seconds

        def load(i):
            with ConductivityClient(url, binary_from=1) as client:
                while time.perf_counter() < stop and done[i] < 200_000:
                    client.conductivity(eta, f, 100.0)
                    done[i] += 1

        t0 = time.perf_counter()
        threads = [threading.Thread(target=load, args=(i,)) for i in range(clients)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        elapsed = time.perf_counter() - t0
        floor_rate = 1280 / next(r for r in rows if r["items"] == 1280)["in_process_median_s"]
        rate = sum(done) * 1280 / elapsed
        binary_1280 = next(r for r in rows if r["items"] == 1280)["binary"]["median_s"]
        return {"batches": rows,
                "bare_echo_1280_binary": {**echo, "service_ratio": binary_1280
                                          / echo["median_s"]},
                "concurrent": {"clients": clients, "items_per_request": 1280,
                               "requests": sum(done), "seconds": elapsed,
                               "items_per_s": rate, "in_process_items_per_s": floor_rate,
                               "ratio_to_in_process": floor_rate / rate},
                "note": "2 cores shared by server and clients"}
    finally:
        stop_service(proc)


def _echo_round_trip(repeats: int) -> dict:
    """Median round trip of a 1 280-item binary body (4 columns) through a bare uvicorn echo."""
    import httpx

    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "grainheat.services.inference.echo",
                             str(port)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}/"
    body = bytes(8 * 3 * 1280 + 8)
    try:
        with httpx.Client() as client:
            deadline = time.time() + 30
            while time.time() < deadline:
                try:
                    client.post(url, content=body)
                    break
                except httpx.HTTPError:
                    time.sleep(0.1)
            times = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                client.post(url, content=body)
                times.append(time.perf_counter() - t0)
        return {"median_s": statistics.median(times), "p99_s": _percentile(times, 99)}
    finally:
        proc.terminate()
        proc.wait(timeout=10)
