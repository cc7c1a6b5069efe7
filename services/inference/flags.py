"""The service's tunable settings as plain data: (type, default, description) per name.

:class:`.settings.ServiceSettings` takes its defaults and descriptions from here, and
``grainheat serve`` its flags, so registering the command imports neither pydantic-settings
nor the web stack (``grainheat --help`` stays fast) and the two cannot drift apart.
"""
from __future__ import annotations

from typing import Any

TUNABLE: dict[str, tuple[type, Any, str]] = {
    "host": (str, "127.0.0.1", "bind address"),
    "port": (int, 8000, "TCP port"),
    "max_items": (int, 1_000_000, "largest batch, items"),
    "max_body_bytes": (int, 64 * 1024 * 1024, "largest request body, bytes"),
    "body_timeout": (float, 10.0, "a request body must arrive within this many seconds "
                                  "(else 408)"),
    "header_timeout": (float, 10.0, "a connection must send a request's headers within this "
                                    "many seconds"),
    "max_header_bytes": (int, 64 * 1024, "largest request head (request line and headers), "
                                         "bytes (else 431 and the connection is closed)"),
    "keep_alive_timeout": (int, 5, "idle keep-alive connections are closed after this many "
                                   "seconds"),
    "limit_concurrency": (int, 512, "requests being worked on at once (their body received, "
                                    "their answer not yet sent); beyond, new requests get a "
                                    "503. Idle, silent and slow-sending connections do not "
                                    "count"),
    "limit_connections": (int, 4096, "open connections; beyond, a new one closes the oldest "
                                     "that has no request being worked on (must exceed "
                                     "--limit-concurrency)"),
    "graceful_timeout": (int, 10, "on SIGTERM, in-flight requests get this many seconds to "
                                  "finish"),
    "parse_processes": (int, 1, "processes that parse JSON bodies over 5 MiB (pydantic holds "
                                "the GIL for a whole parse, which would stall every other "
                                "request); started with the first such body"),
    "access_log": (bool, False, "one JSON line per request (logger grainheat.access)"),
}
