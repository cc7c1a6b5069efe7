"""uvicorn's httptools protocol with the deadlines and limits a public socket needs (issues 14
and 25). uvicorn itself times out only idle keep-alive connections after an answer (and any
byte resets that timer), has no cap on a request's head, and counts every open connection
against ``--limit-concurrency``: 512 sockets that connect and say nothing, or that are
answered and then trickle body bytes, locked every client out. Here:

* **Deadlines on every phase but work.** A connection must send a request's head within
  ``header_timeout`` seconds of opening (a silent socket) or of the head's first byte (later
  bytes, and bytes between requests, do not reset it), and the body within ``body_timeout``
  (+1 s: the route answers 408 first) of the head; else it is closed. An idle keep-alive
  connection is closed by uvicorn's ``timeout_keep_alive``. A request being worked on has no
  deadline here; a request that arrives in one piece arms none.
* **The head is capped** at ``max_header_bytes``: beyond, 431 and the connection is closed.
* **An answer ends an unread body.** When a request is answered before its body has arrived
  (a route that does not read it, an early 401 or 413), the answer says ``connection: close``
  and the connection is half-closed after it; what still arrives is discarded for at most
  2 s or 1 MiB, then it is closed (closing at once, with bytes unread, would reset the socket
  and could lose the answer): a client trickling body bytes no longer holds it, and a client
  that sent a body in vain knows not to reuse the connection.
* **``limit_concurrency`` counts work**: requests whose body has arrived and whose answer is
  not yet sent. Idle, silent and still-sending connections do not count (beyond the limit a
  new request gets a JSON 503).
* **``limit_connections`` caps open connections**: a new connection beyond it closes the
  oldest one that has no request being worked on (idle, silent, mid-head or mid-body), so a
  flood of cheap sockets cannot keep a legitimate client out, and the process stays below its
  open-file limit.
"""
from __future__ import annotations

import asyncio
import logging
import time
from typing import Any

import orjson
from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol

log = logging.getLogger(__name__)

LINGER_S = 2.0  # how long an answered connection's unread body is discarded, s
LINGER_BYTES = 1 << 20  # and how much of it
BODY_GRACE_S = 1.0  # the protocol's body deadline is the route's plus this


class _Lingering:
    """The transport as a request's cycle sees it while the request's body is still coming:
    its ``close`` (uvicorn's, after an answer that says ``connection: close``) lingers."""

    def __init__(self, transport, protocol) -> None:
        self._transport, self._protocol = transport, protocol

    def close(self) -> None:
        if self._protocol._message_done:
            self._transport.close()
        else:
            self._protocol._linger()

    def __getattr__(self, name: str):
        return getattr(self._transport, name)


class Load:
    """What the connections of one server share: how many requests are being worked on, and
    the connections with none, oldest first (a dict keeps insertion order)."""

    def __init__(self) -> None:
        self.working = 0
        self.idle: dict[Any, None] = {}  # protocol → None
        self.evicted = 0


def guarded_protocol(header_timeout: float, body_timeout: float = 10.0,
                     max_header_bytes: int = 64 * 1024, limit_concurrency: int = 512,
                     limit_connections: int = 4096,
                     load: Load | None = None) -> type[asyncio.Protocol]:
    """The protocol class to give ``uvicorn.run(http=...)`` (with uvicorn's own
    ``limit_concurrency`` left unset: this class applies it)."""
    shared = load if load is not None else Load()
    busy_body = orjson.dumps({"detail": f"the server is working on {limit_concurrency} "
                                        "requests (--limit-concurrency); retry shortly"})
    too_large = orjson.dumps({"detail": f"the request head is over {max_header_bytes} bytes "
                                        "(--max-header-bytes)"})

    async def busy(scope, receive, send) -> None:
        await send({"type": "http.response.start", "status": 503, "headers": [
            (b"content-type", b"application/json"), (b"retry-after", b"1"),
            (b"content-length", str(len(busy_body)).encode())]})
        await send({"type": "http.response.body", "body": busy_body})

    class GuardedHttpToolsProtocol(HttpToolsProtocol):
        load = shared

        def __init__(self, *args, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            self.limit_concurrency = None  # uvicorn's check (every connection) is replaced
            self._timer: asyncio.TimerHandle | None = None
            self._body_timer = False  # the armed timer is the body's
            self._in_head = True  # bytes now are a request's head (or the gap before one)
            self._head = 0  # bytes of it so far
            self._message_done = True  # the current request's body has fully arrived
            self._working: list = []  # this connection's cycles being worked on
            self._keep = True  # the keep-alive of a request whose body is still coming
            self._discarding = -1  # ≥ 0: bytes discarded after an answer (lingering close)

        # timers ------------------------------------------------------------------------
        def _arm(self, seconds: float, body: bool = False) -> None:
            self._disarm()
            self._timer = self.loop.call_later(seconds, self._expire)
            self._body_timer = body

        def _disarm(self) -> None:
            if self._timer is not None:
                self._timer.cancel()
                self._timer = None

        def _expire(self) -> None:
            self._timer = None
            if self.transport is not None and not self.transport.is_closing():
                self.transport.close()

        # connections -------------------------------------------------------------------
        def connection_made(self, transport) -> None:
            super().connection_made(transport)
            self._arm(header_timeout)
            load = self.load
            load.idle[self] = None
            if len(self.connections) > limit_connections and load.idle:
                victim = next(iter(load.idle))  # the oldest without work (maybe this one)
                del load.idle[victim]
                load.evicted += 1
                victim.transport.close()

        def connection_lost(self, exc: Exception | None) -> None:
            self._disarm()
            self.load.idle.pop(self, None)
            self.load.working -= len(self._working)
            self._working = []
            super().connection_lost(exc)

        def data_received(self, data: bytes) -> None:
            if self._discarding >= 0:  # answered: the rest of its body is not read
                self._discarding += len(data)
                if self._discarding > LINGER_BYTES:
                    self.transport.close()
                return
            if self._in_head:
                self._head += len(data)
            super().data_received(data)
            # a deadline only for what did not arrive whole in this chunk (most requests do)
            if self._in_head and (not self._message_done or self._head):  # a head begun
                if self._head > max_header_bytes and not self.transport.is_closing():
                    self._refuse_head()
                elif self._timer is None:
                    self._arm(header_timeout)  # from its first byte; more bytes do not reset
            elif not self._message_done and not self._body_timer and self.cycle is not None \
                    and not self.cycle.response_complete:
                self._arm(body_timeout + BODY_GRACE_S, body=True)  # the body is still coming
                cycle = self.cycle  # an answer before it has all come closes the connection
                self._keep, cycle.keep_alive = cycle.keep_alive, False
                cycle.transport = _Lingering(cycle.transport, self)  # type: ignore[assignment]

        def _refuse_head(self) -> None:
            self.transport.write(b"HTTP/1.1 431 Request Header Fields Too Large\r\n"
                                 b"content-type: application/json\r\ncontent-length: "
                                 + str(len(too_large)).encode() + b"\r\nconnection: close\r\n"
                                 b"\r\n" + too_large)
            self._linger()

        # parser callbacks --------------------------------------------------------------
        def on_message_begin(self) -> None:
            super().on_message_begin()
            self._in_head, self._message_done = True, False

        def on_headers_complete(self) -> None:
            self._disarm()
            self._in_head, self._head = False, 0
            full = self.load.working >= limit_concurrency
            if full:
                app, self.app = self.app, busy
            try:
                super().on_headers_complete()
            finally:
                if full:
                    self.app = app

        def on_message_complete(self) -> None:
            self._message_done, self._in_head, self._head = True, True, 0
            cycle = self.cycle
            if self._body_timer:
                self._disarm()
                self._body_timer = False
                if cycle is not None and not cycle.response_started:  # all came in time
                    cycle.keep_alive = self._keep and time.monotonic() < self.deadline
            super().on_message_complete()
            if cycle is not None and not cycle.response_complete:
                self._working.append(cycle)
                self.load.working += 1
                self.load.idle.pop(self, None)

        def on_response_complete(self) -> None:
            if self._working:
                still = [c for c in self._working if not c.response_complete]
                self.load.working -= len(self._working) - len(still)
                self._working = still
            super().on_response_complete()
            if self.transport.is_closing():
                return
            if not self._working:
                self.load.idle.pop(self, None)
                self.load.idle[self] = None  # the newest idle connection now
            if not self._message_done and self.cycle is not None \
                    and self.cycle.response_complete:
                self._linger()

        def _linger(self) -> None:
            """Answered before its request had arrived (its body, or a head over the cap): no
            more requests on this connection; what still arrives is discarded for a while, so
            the client can read the answer (closing a socket with unread bytes resets it),
            then the connection is closed."""
            if self._discarding >= 0:
                return
            self._unset_keepalive_if_required()
            self._discarding = 0
            if self.transport.can_write_eof():
                self.transport.write_eof()
            self._arm(LINGER_S)

    return GuardedHttpToolsProtocol
