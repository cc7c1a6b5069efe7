"""``POST /v1/conductivity`` as a raw ASGI handler: the hot path skips FastAPI's routing,
dependency resolution and response classes (its OpenAPI entry is still generated from the
request and response models of :mod:`.schemas`, see :mod:`.routes.docs`).

Order of work, cheapest refusal first: method, headers given twice, token, model, content
type (case-insensitive), declared sizes (body bytes; for binary the item count) before
reading; the body is read with a size limit and a deadline (408); a JSON body's item count
is bounded on its raw bytes before parsing (all its commas, then each array's). Bodies above
:data:`OFFLOAD_BYTES` are evaluated and encoded in a worker thread, and JSON bodies above
:data:`.parsing.PROCESS_BYTES` parsed in a parser process (pydantic-core holds the GIL for a
whole parse), so ``/healthz`` and small requests keep answering. Every failure is a JSON
answer with a status: a 4xx naming the problem, a 503 (busy parsers; an answer the model
should not have given, :class:`.surrogate.UnprovenAnswerError`), or a logged 500; the
connection stays usable.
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

from ..contracts.wire import ANSWER_COLUMNS, ANSWER_COLUMNS_SD, BINARY, encode_binary
from .metrics import Metrics
from .parsing import PROCESS_BYTES, ParserBusy, ParserPool
from .schemas import Batch, InputError, most_commas, parse_binary, parse_json
from .settings import ServiceSettings
from .surrogate import (
    MissingInputError,
    NonPhysicalError,
    OutsideValidityError,
    Surrogate,
    UnprovenAnswerError,
)

log = logging.getLogger(__name__)
access = logging.getLogger("grainheat.access")

PATH = "/v1/conductivity"
OFFLOAD_BYTES = 256 * 1024
JSON_TYPE = [(b"content-type", b"application/json")]
CLOSE = [(b"connection", b"close")]
JSON, BINARY_TYPE = b"application/json", BINARY.encode()
SINGLE = (b"authorization", b"content-type", b"content-length", b"x-grainheat-items",
          b"x-grainheat-columns", b"x-grainheat-outside")  # a second one is a 400
ENCODE_WHOLE = 1 << 18  # answers of more items are encoded in pieces
ENCODE_CHUNK = 1 << 16  # values per orjson call of such an answer (a few ms each: the GIL turns)


class Refused(Exception):
    """An answer decided before the body is read (status, message, close the connection)."""

    def __init__(self, status: int, message: str, close: bool = False):
        super().__init__(message)
        self.status, self.close = status, close


class ConductivityRoute:
    def __init__(self, settings: ServiceSettings, current: Callable[[], Surrogate | None],
                 metrics: Metrics, parsers: ParserPool | None = None):
        self.settings = settings
        self.current = current
        self.metrics = metrics
        self.parsers = parsers if parsers is not None else ParserPool(1, settings.max_items)
        self._bearer = f"Bearer {settings.token}".encode() if settings.token else None
        # one body off the loop at a time: a parse in a thread holds the GIL throughout, and
        # a big batch's numpy and orjson calls a few ms each; several at once kept the event
        # loop from the GIL for longer
        self._heavy = asyncio.Semaphore(1)

    async def __call__(self, scope, receive, send) -> None:
        t0 = time.perf_counter()
        headers = dict(scope["headers"])
        items = 0
        try:
            kind = self._check_request(scope, headers)
            chunks = await self._read(receive, headers, kind)
            if chunks is None:  # the client went away
                return
            size = sum(map(len, chunks))
            batch = None
            if kind == JSON and size > PROCESS_BYTES:  # joined in the parser's thread
                batch = await self._parse_elsewhere(chunks)
                body = b""
            elif len(chunks) == 1:
                body = chunks[0]
            elif size > PROCESS_BYTES:  # a big copy: not on the event loop
                body = await asyncio.to_thread(b"".join, chunks)
            else:
                body = b"".join(chunks)
            if size > OFFLOAD_BYTES:
                async with self._heavy:
                    status, payload, extra, items = await asyncio.to_thread(
                        self._answer, body, headers, kind, batch)
            else:
                status, payload, extra, items = self._answer(body, headers, kind, batch)
        except Refused as err:
            status, payload = err.status, _detail(str(err))
            extra = JSON_TYPE + (CLOSE if err.close else [])
        if isinstance(payload, bytes):
            await send({"type": "http.response.start", "status": status,
                        "headers": [*extra, (b"content-length", str(len(payload)).encode())]})
            await send({"type": "http.response.body", "body": payload})
        else:  # a big JSON answer in pieces: never joined, sent as written
            await send({"type": "http.response.start", "status": status, "headers": [
                *extra, (b"content-length", str(sum(map(len, payload))).encode())]})
            for last, part in enumerate(payload, 1 - len(payload)):
                await send({"type": "http.response.body", "body": part, "more_body": last < 0})
        seconds = time.perf_counter() - t0
        self.metrics.request(PATH, status, seconds)
        if self.settings.access_log:
            access.info(json.dumps({"route": PATH, "status": status, "items": items,
                                    "ms": round(1e3 * seconds, 3),
                                    "client": (scope.get("client") or ["?"])[0]}))

    def _check_request(self, scope, headers: dict) -> bytes:
        """The normalized media type, once the request may be read; else :class:`Refused`."""
        if scope["method"] != "POST":
            raise Refused(405, "POST only")
        if len(headers) != len(scope["headers"]):  # some header came twice
            names = [k for k, _ in scope["headers"]]
            twice = [k.decode("latin-1") for k in SINGLE if names.count(k) > 1]
            if twice:
                raise Refused(400, f"more than one {', '.join(twice)} header: which one "
                                   "counts would be a guess")
        if self._bearer is not None and not hmac.compare_digest(
                headers.get(b"authorization", b""), self._bearer):
            raise Refused(401, "missing or wrong API token (Authorization: Bearer …)")
        if self.current() is None:
            raise Refused(503, "the model is not loaded yet")
        kind = headers.get(b"content-type", b"").split(b";")[0].strip().lower()
        if kind not in (JSON, BINARY_TYPE):  # media types are case-insensitive (RFC 9110)
            raise Refused(415, f"content type must be application/json or {BINARY}, got "
                               f"{kind.decode('latin-1') or 'none'}")
        declared = headers.get(b"content-length", b"")
        limit = self.settings.max_body_bytes
        if declared.isdigit() and int(declared) > limit:
            raise Refused(413, f"the body ({int(declared)} bytes) is over the limit of "
                               f"{limit}", close=True)
        if kind != JSON:
            items = headers.get(b"x-grainheat-items", b"")
            if items.isdigit() and int(items) > self.settings.max_items:
                raise Refused(413, f"the batch has {int(items)} items, above the limit of "
                                   f"{self.settings.max_items}", close=True)
        elif declared.isdigit() and int(declared) > PROCESS_BYTES:
            self.parsers.start()  # the parsers start while the body arrives
        return kind

    async def _read(self, receive, headers: dict, kind: bytes) -> list[bytes] | None:
        """The body's chunks, within the byte limit and the deadline; a JSON body is also
        held to the item bound of :func:`.schemas.most_commas`, chunk by chunk as it
        arrives: a body of a million commas is drained (not buffered) and refused once it
        has arrived. If it has ``max_items`` commas or more, each of its arrays is held to
        ``max_items`` items (:class:`ArrayCounter`, chunk by chunk in a worker thread, so no
        scan of a big body holds the event loop)."""
        chunks, size, limit = [], 0, self.settings.max_body_bytes
        json_body = kind == JSON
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
        if json_body and commas >= self.settings.max_items:  # then an array might be over
            over = await asyncio.to_thread(column_over, chunks, self.settings.max_items)
            if over is not None:
                raise Refused(413, f"an array of the body (from byte {over}) has more than "
                                   f"{self.settings.max_items} items (the limit); nothing "
                                   "was parsed")
        return chunks

    async def _parse_elsewhere(self, chunks: list[bytes]) -> Batch | InputError:
        """A big JSON body parsed in a parser process (:mod:`.parsing`); an input error is
        returned for :meth:`_answer` to report."""
        try:
            return await self.parsers.parse(chunks)
        except InputError as err:
            return err
        except ParserBusy as err:
            raise Refused(503, str(err)) from None

    def _answer(self, body: bytes, headers: dict, kind: bytes,
                parsed: Batch | InputError | None = None
                ) -> tuple[int, bytes | list[bytes], list, int]:
        """(status, body, headers, items): parse (unless ``parsed``), evaluate, encode;
        never raises."""
        binary = kind == BINARY_TYPE
        batch = None
        try:
            if isinstance(parsed, InputError):
                raise parsed
            if parsed is not None:
                batch = parsed
            elif binary:
                text = {k.decode("latin-1"): v.decode("latin-1") for k, v in headers.items()
                        if k.startswith(b"x-grainheat-")}
                batch = parse_binary(body, text, self.settings.max_items)
            else:
                batch = parse_json(body, self.settings.max_items)
            surrogate = self.current()  # one model for the whole request
            assert surrogate is not None
            answer = surrogate.evaluate(batch.porosity, batch.fabric, batch.conductivity,
                                        batch.outside, batch.stress, batch.coordination)
            tensor, inside, sd = answer.tensor, answer.inside, answer.sd
        except InputError as err:
            return err.status, _detail(str(err)), JSON_TYPE, 0
        except MissingInputError as err:
            return 422, _detail(str(err)), JSON_TYPE, 0
        except (OutsideValidityError, NonPhysicalError) as err:
            self.metrics.rejected(type(err).__name__, batch.porosity.size if batch else 0)
            prefix = "reject" if isinstance(err, OutsideValidityError) else "extrapolate"
            return 422, _detail(f"{prefix}: {err}"), JSON_TYPE, 0
        except UnprovenAnswerError as err:
            log.error("POST %s: %s", PATH, err)
            self.metrics.withheld(err.items.size)
            return 503, _detail(str(err)), JSON_TYPE, 0
        except Exception:
            log.exception("POST %s failed", PATH)
            return 500, _detail("internal error (logged on the server)"), JSON_TYPE, 0
        n = inside.size
        self.metrics.items.observe(n)
        outside = n - int(np.count_nonzero(inside))
        if outside:
            self.metrics.outside(batch.outside, outside)
        if binary:
            names = ANSWER_COLUMNS if sd is None else ANSWER_COLUMNS_SD
            return 200, encode_binary(tensor, inside, sd), [
                (b"content-type", BINARY_TYPE), (b"x-grainheat-items", str(n).encode()),
                (b"x-grainheat-columns", ",".join(names).encode()),
                (b"x-grainheat-model", surrogate.sha256.encode())], n
        return 200, json_answer(tensor, inside, surrogate.sha256, sd), JSON_TYPE, n


def json_answer(tensor: np.ndarray, inside: np.ndarray, sha256: str,
                sd: np.ndarray | None = None) -> bytes | list[bytes]:
    """``{"kxx": […], "kyy": […], "kxy": […], "inside": […], "model_sha256": …}`` by orjson,
    straight from the numpy columns, and ``"k_sd": [[σxx, σyy, σxy], …]`` where ``sd``
    [n, 3] is given. An answer of more than :data:`ENCODE_WHOLE` items comes as pieces (their
    concatenation is the same bytes: orjson writes each value alike), column by column,
    :data:`ENCODE_CHUNK` values (rows of k_sd) each: no one call holds the GIL for long, and
    the answer is never joined."""
    columns = np.ascontiguousarray(tensor.T)
    n = inside.size
    if n <= ENCODE_WHOLE:
        body = {"kxx": columns[0], "kyy": columns[1], "kxy": columns[2], "inside": inside,
                "model_sha256": sha256}
        if sd is not None:
            body["k_sd"] = np.ascontiguousarray(sd)
        return orjson.dumps(body, option=orjson.OPT_SERIALIZE_NUMPY)
    parts = []
    for name, column in (("kxx", columns[0]), ("kyy", columns[1]), ("kxy", columns[2]),
                         ("inside", inside)):
        for i in range(0, n, ENCODE_CHUNK):
            lead = (b"{" if name == "kxx" else b"],") + b'"' + name.encode() + b'":[' \
                if i == 0 else b","
            piece = orjson.dumps(column[i:i + ENCODE_CHUNK], option=orjson.OPT_SERIALIZE_NUMPY)
            parts.append(lead + piece[1:-1])
    parts.append(b'],"model_sha256":' + orjson.dumps(sha256))
    if sd is not None:
        rows = np.ascontiguousarray(sd)
        for i in range(0, n, ENCODE_CHUNK):
            piece = orjson.dumps(rows[i:i + ENCODE_CHUNK], option=orjson.OPT_SERIALIZE_NUMPY)
            parts.append((b',"k_sd":[' if i == 0 else b",") + piece[1:-1])
        parts.append(b"]")
    parts.append(b"}")
    return parts


class ArrayCounter:
    """The commas of a body fed chunk by chunk (C-speed byte scans, no parse), each counted
    once: ``commas`` all of them, and per array those between each ``[`` and the next ``]``;
    ``over`` is the offset of the first array with more than ``max_items`` items, None while
    there is none, and for good once the body has more than :data:`MOST_ARRAYS` ``[`` (it
    is no request then, which the parser says)."""

    MOST_ARRAYS = 9  # porosity, 3 fabric, k, 3 stress and the coordination columns

    def __init__(self, max_items: int):
        self.max_items = max_items
        self.over: int | None = None
        self.opens = self.offset = self.commas = self.in_array = self.start = 0
        self.inside = False

    def feed(self, chunk: bytes) -> None:
        offset, self.offset = self.offset, self.offset + len(chunk)
        if chunk.find(b"[") >= 0:  # memchr: the inside of an array costs next to nothing
            self.opens += chunk.count(b"[")
        if self.opens > self.MOST_ARRAYS:
            self.over = None
            self.commas += chunk.count(b",")
            return
        pos, size = 0, len(chunk)
        while True:
            if self.inside:
                end = chunk.find(b"]", pos)
                found = chunk.count(b",", pos, size if end < 0 else end)
                self.commas += found
                self.in_array += found
                if self.in_array >= self.max_items and self.over is None:
                    self.over = self.start
                if end < 0:
                    return
                self.inside, pos = False, end + 1
            else:
                begin = chunk.find(b"[", pos)
                self.commas += chunk.count(b",", pos, size if begin < 0 else begin)
                if begin < 0:
                    return
                self.inside, self.in_array, self.start = True, 0, offset + begin
                pos = begin + 1


def column_over(chunks: bytes | list[bytes], max_items: int) -> int | None:
    """:class:`ArrayCounter` over a body, or over its chunks one by one."""
    counter = ArrayCounter(max_items)
    for chunk in [chunks] if isinstance(chunks, bytes) else chunks:
        counter.feed(chunk)
    return counter.over


def _detail(message: str) -> bytes:
    return orjson.dumps({"detail": message})
