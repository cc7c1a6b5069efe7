"""uvicorn's httptools protocol with a header deadline: a connection must finish a request's
headers within ``header_timeout`` seconds of opening (or of the request's first byte), else
it is closed. uvicorn itself times out only idle keep-alive connections after an answer, so
without this a socket that connects and sends nothing, or sends its headers a byte at a
time, is held for ever and enough of them exhaust the open-file limit. (A slow *body* is
the route's business: it reads with its own deadline and answers 408.)
"""
from __future__ import annotations

import asyncio

from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol


def guarded_protocol(header_timeout: float) -> type[asyncio.Protocol]:
    """The protocol class to give ``uvicorn.run(http=...)``."""

    class GuardedHttpToolsProtocol(HttpToolsProtocol):
        _header_timer: asyncio.TimerHandle | None = None

        def _arm(self) -> None:
            self._disarm()
            self._header_timer = self.loop.call_later(header_timeout, self._expire)

        def _disarm(self) -> None:
            if self._header_timer is not None:
                self._header_timer.cancel()
                self._header_timer = None

        def _expire(self) -> None:
            self._header_timer = None
            if not self.transport.is_closing():
                self.transport.close()

        def connection_made(self, transport) -> None:
            super().connection_made(transport)
            self._arm()

        def on_message_begin(self) -> None:
            super().on_message_begin()
            self._arm()

        def on_headers_complete(self) -> None:
            self._disarm()
            super().on_headers_complete()

        def connection_lost(self, exc: Exception | None) -> None:
            self._disarm()
            super().connection_lost(exc)

    return GuardedHttpToolsProtocol
