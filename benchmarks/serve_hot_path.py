"""The service's hot path in-process, the figures of docs/inference.md: JSON parsers and
encoders on 10⁵ items, and the conductivity route's handler hot and after an idle pause.

    python benchmarks/suite.py serve-hot-path --write
"""
from __future__ import annotations

import asyncio
import json
import statistics
import time

import numpy as np
import orjson

from grainheat.services.inference.app import create_app
from grainheat.services.inference.model_holder import ModelHolder
from grainheat.services.inference.registry import default_model_path
from grainheat.services.inference.schemas import ConductivityRequest
from grainheat.services.inference.settings import ServiceSettings


def best(fn, repeats: int = 7) -> float:
    """Fastest of ``repeats`` calls, ms."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * min(times)


def parsers(n: int = 100_000, repeats: int = 7) -> dict:
    """Fastest of ``repeats`` (ms) of each parser and encoder on ``n`` items."""
    rng = np.random.default_rng(0)
    body = json.dumps({"porosity": rng.uniform(0.1, 0.18, n).tolist(),
                       "fabric": rng.uniform(-0.09, 0.09, n).tolist(),
                       "conductivity": 1.0}).encode()
    out = {"json.loads": best(lambda: json.loads(body), repeats),
           "orjson.loads": best(lambda: orjson.loads(body), repeats),
           "pydantic model_validate_json (strict)":
               best(lambda: ConductivityRequest.model_validate_json(body), repeats)}
    try:
        import msgspec

        class Request(msgspec.Struct):
            porosity: list[float]
            conductivity: float
            fabric: list[float] | None = None

        out["msgspec (typed)"] = best(lambda: msgspec.json.decode(body, type=Request), repeats)
    except ImportError:
        pass
    k = rng.uniform(1, 2, (3, n))
    inside = np.ones(n, bool)
    out["encode: json.dumps of lists"] = best(lambda: json.dumps(
        {"kxx": k[0].tolist(), "kyy": k[1].tolist(), "kxy": k[2].tolist(),
         "inside": inside.tolist()}), repeats)
    out["encode: orjson from numpy"] = best(lambda: orjson.dumps(
        {"kxx": k[0], "kyy": k[1], "kxy": k[2], "inside": inside},
        option=orjson.OPT_SERIALIZE_NUMPY), repeats)
    return out


def handler(n: int = 1280, calls: int = 1000) -> dict:
    """Median µs of the route's handler for a binary batch, back to back and after a 1 ms
    pause per call (a server between requests)."""
    app = create_app(ServiceSettings(model_path=default_model_path()))
    app.holder = ModelHolder(default_model_path())
    rng = np.random.default_rng(0)
    body = np.concatenate([rng.uniform(0.11, 0.17, n), rng.uniform(-0.02, 0.06, n),
                           [100.0]]).astype("<f8").tobytes()
    scope = {"type": "http", "path": "/v1/conductivity", "method": "POST", "headers": [
        (b"content-type", b"application/x-grainheat-columns"),
        (b"x-grainheat-items", str(n).encode()),
        (b"x-grainheat-columns", b"porosity,fabric,conductivity"),
        (b"content-length", str(len(body)).encode())]}

    async def run() -> dict:
        async def receive():
            return {"type": "http.request", "body": body, "more_body": False}

        async def send(message):
            return None

        for _ in range(min(100, calls)):
            await app(scope, receive, send)
        out = {}
        for label, pause in (("hot", 0.0), ("after a 1 ms pause", 0.001)):
            times = []
            for _ in range(calls):
                if pause:
                    time.sleep(pause)
                t0 = time.perf_counter()
                await app(scope, receive, send)
                times.append(time.perf_counter() - t0)
            out[label] = 1e6 * statistics.median(times)
        return out

    return asyncio.run(run())


def measure(items: int = 100_000, repeats: int = 7, batch: int = 1280,
            calls: int = 1000) -> str:
    lines = [f"In-process, one thread; {items} items, fastest of {repeats}:", "",
             "| parser or encoder | ms |", "|---|---|"]
    lines += [f"| {name} | {ms:.1f} |" for name, ms in parsers(items, repeats).items()]
    lines += ["", f"The conductivity route's handler on a binary batch of {batch} items, "
              f"median of {calls} calls:", "", "| calls | µs |", "|---|---|"]
    lines += [f"| {name} | {us:.0f} |" for name, us in handler(batch, calls).items()]
    return "\n".join(lines)


if __name__ == "__main__":
    from suite import script_main

    script_main("serve-hot-path")
