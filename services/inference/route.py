"""``POST /v1/conductivity`` as a raw ASGI handler: the hot path skips FastAPI's routing,
dependency resolution and response classes (its OpenAPI entry is still generated from the
request and response models of :mod:`.schemas`, see :mod:`.routes.docs`).

Order of work, cheapest refusal first: method, token, model, content type, declared sizes
(body bytes; for binary the item count) before reading; the body is read with a size limit
and a deadline (408); a JSON body's item count is bounded on its raw bytes before parsing.
Bodies above :data:`OFFLOAD_BYTES` are parsed, evaluated and encoded in a worker thread,
so ``/healthz`` and small requests keep answering. Every failure is a JSON answer with a
status: a 4xx naming the problem, or a logged 500; the connection stays usable.
"""
from __future__ import annotations

import asyncio
import hmac
import json
import logging
import time
from collections.abc import Callable

import numpy as np
import orjson

from ..contracts.wire import BINARY, encode_binary
from .metrics import Metrics
from .schemas import InputError, most_commas, parse_binary, parse_json
from .settings import ServiceSettings
from .surrogate import NonPhysicalError, OutsideValidityError, Surrogate

log = logging.getLogger(__name__)
access = logging.getLogger("grainheat.access")

PATH = "/v1/conductivity"
OFFLOAD_BYTES = 256 * 1024
JSON_TYPE = [(b"content-type", b"application/json")]
CLOSE = [(b"connection", b"close")]


class Refused(Exception):
    """An answer decided before the body is read (status, message, close the connection)."""

    def __init__(self, status: int, message: str, close: bool = False):
        super().__init__(message)
        self.status, self.close = status, close


class ConductivityRoute:
    def __init__(self, settings: ServiceSettings, current: Callable[[], Surrogate | None],
                 metrics: Metrics):
        self.settings = settings
        self.current = current
        self.metrics = metrics
        self._bearer = f"Bearer {settings.token}".encode() if settings.token else None

    async def __call__(self, scope, receive, send) -> None:
        t0 = time.perf_counter()
        headers = dict(scope["headers"])
        items = 0
        try:
            self._check_request(scope, headers)
            body = await self._read(receive, headers)
            if body is None:  # the client went away
                return
            if len(body) > OFFLOAD_BYTES:
                status, payload, extra, items = await asyncio.to_thread(self._answer, body,
                                                                        headers)
            else:
                status, payload, extra, items = self._answer(body, headers)
        except Refused as err:
            status, payload = err.status, _detail(str(err))
            extra = JSON_TYPE + (CLOSE if err.close else [])
        await send({"type": "http.response.start", "status": status,
                    "headers": [*extra, (b"content-length", str(len(payload)).encode())]})
        await send({"type": "http.response.body", "body": payload})
        seconds = time.perf_counter() - t0
        self.metrics.request(PATH, status, seconds)
        if self.settings.access_log:
            access.info(json.dumps({"route": PATH, "status": status, "items": items,
                                    "ms": round(1e3 * seconds, 3),
                                    "client": (scope.get("client") or ["?"])[0]}))

    def _check_request(self, scope, headers: dict) -> None:
        if scope["method"] != "POST":
            raise Refused(405, "POST only")
        if self._bearer is not None and not hmac.compare_digest(
                headers.get(b"authorization", b""), self._bearer):
            raise Refused(401, "missing or wrong API token (Authorization: Bearer …)")
        if self.current() is None:
            raise Refused(503, "the model is not loaded yet")
        kind = headers.get(b"content-type", b"").split(b";")[0].strip()
        if kind not in (b"application/json", BINARY.encode()):
            raise Refused(415, f"content type must be application/json or {BINARY}, got "
                               f"{kind.decode('latin-1') or 'none'}")
        declared = headers.get(b"content-length", b"")
        limit = self.settings.max_body_bytes
        if declared.isdigit() and int(declared) > limit:
            raise Refused(413, f"the body ({int(declared)} bytes) is over the limit of "
                               f"{limit}", close=True)
        if kind != b"application/json":
            items = headers.get(b"x-grainheat-items", b"")
            if items.isdigit() and int(items) > self.settings.max_items:
                raise Refused(413, f"the batch has {int(items)} items, above the limit of "
                                   f"{self.settings.max_items}", close=True)

    async def _read(self, receive, headers: dict) -> bytes | None:
        """The body, within the byte limit and the deadline; a JSON body is also held to
        the item bound of :func:`.schemas.most_commas` chunk by chunk: a body of a million
        commas is drained (not buffered) and refused once it has arrived."""
        chunks, size, limit = [], 0, self.settings.max_body_bytes
        json_body = headers.get(b"content-type", b"").startswith(b"application/json")
        commas, most = 0, most_commas(self.settings.max_items)
        try:
            async with asyncio.timeout(self.settings.body_timeout):
                while True:
                    message = await receive()
                    if message["type"] == "http.disconnect":
                        return None
                    chunk = message.get("body", b"")
                    size += len(chunk)
                    if size > limit:
                        raise Refused(413, f"the body is over the limit of {limit} bytes",
                                      close=True)
                    if json_body and commas <= most:
                        commas += chunk.count(b",")
                    if commas <= most:
                        chunks.append(chunk)  # else drain: the client gets its 413 cleanly
                    if not message.get("more_body", False):
                        break
        except TimeoutError:
            raise Refused(408, f"the body did not arrive within {self.settings.body_timeout} "
                               "s", close=True) from None
        if commas > most:
            raise Refused(413, f"the batch has more than {self.settings.max_items} items "
                               "(the limit)")
        return chunks[0] if len(chunks) == 1 else b"".join(chunks)

    def _answer(self, body: bytes, headers: dict) -> tuple[int, bytes, list, int]:
        """(status, body, headers, items): parse, evaluate, encode; never raises."""
        binary = headers.get(b"content-type", b"").startswith(BINARY.encode())
        batch = None
        try:
            if binary:
                text = {k.decode("latin-1"): v.decode("latin-1") for k, v in headers.items()
                        if k.startswith(b"x-grainheat-")}
                batch = parse_binary(body, text, self.settings.max_items)
            else:
                batch = parse_json(body, self.settings.max_items)
            surrogate = self.current()  # one model for the whole request
            assert surrogate is not None
            tensor, inside = surrogate.conductivity(batch.porosity, batch.fabric,
                                                    batch.conductivity, batch.outside)
        except InputError as err:
            return err.status, _detail(str(err)), JSON_TYPE, 0
        except (OutsideValidityError, NonPhysicalError) as err:
            self.metrics.rejected(type(err).__name__, batch.porosity.size if batch else 0)
            prefix = "reject" if isinstance(err, OutsideValidityError) else "extrapolate"
            return 422, _detail(f"{prefix}: {err}"), JSON_TYPE, 0
        except Exception:
            log.exception("POST %s failed", PATH)
            return 500, _detail("internal error (logged on the server)"), JSON_TYPE, 0
        n = inside.size
        self.metrics.items.observe(n)
        outside = n - int(np.count_nonzero(inside))
        if outside:
            self.metrics.outside(batch.outside, outside)
        if binary:
            return 200, encode_binary(tensor, inside), [
                (b"content-type", BINARY.encode()), (b"x-grainheat-items", str(n).encode()),
                (b"x-grainheat-columns", b"kxx,kyy,kxy,inside"),
                (b"x-grainheat-model", surrogate.sha256.encode())], n
        columns = np.ascontiguousarray(tensor.T)
        payload = orjson.dumps({"kxx": columns[0], "kyy": columns[1], "kxy": columns[2],
                                "inside": inside, "model_sha256": surrogate.sha256},
                               option=orjson.OPT_SERIALIZE_NUMPY)
        return 200, payload, JSON_TYPE, n


def _detail(message: str) -> bytes:
    return orjson.dumps({"detail": message})
