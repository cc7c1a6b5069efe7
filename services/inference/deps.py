"""The FastAPI routes' dependencies (:mod:`.routes`), as ``Annotated`` aliases in the manner
of the FastAPI full-stack template's ``api/deps.py``: the app's :class:`.service.Service`, its
served model, and the token checks.

Tokens: with ``GRAINHEAT_API_TOKEN`` set, every route but ``/healthz``, ``/readyz`` and
``/metrics`` needs it (the docs and the OpenAPI document too; the raw conductivity route
checks it itself, byte for byte as here); two ``Authorization`` headers are a 400 wherever a
token is checked. The admin route needs ``GRAINHEAT_ADMIN_TOKEN``; without one it is open only on a
server with no tokens at all (bound to loopback), and there only to a request that no web
page can make: its ``Host`` a loopback name, no foreign ``Origin``, no body other than JSON
(DNS rebinding and cross-site form posts).
"""
from __future__ import annotations

import hmac
from typing import Annotated

from fastapi import Depends, HTTPException, Request

from .model_holder import ModelHolder
from .service import Service


def get_service(request: Request) -> Service:
    """The service of the app that got the request (several apps may share a process)."""
    return request.app.state.service


ServiceDep = Annotated[Service, Depends(get_service)]


def get_model(service: ServiceDep) -> ModelHolder:
    """The holder of the served model; 503 until the lifespan has loaded it."""
    if service.holder is None:
        raise HTTPException(503, "the model is not loaded yet")
    return service.holder


ModelDep = Annotated[ModelHolder, Depends(get_model)]


def require_token(request: Request, service: ServiceDep) -> None:
    """The API token, where the server has one."""
    token = service.settings.token
    if token and not _token_ok(request, token):
        raise HTTPException(401, "missing or wrong API token (Authorization: Bearer …)")


def require_admin(request: Request, service: ServiceDep) -> None:
    """The admin token; with an API token but no admin token the admin routes are off; on a
    server with no token, only a request no web page can make (see the module's docstring)."""
    settings = service.settings
    if settings.admin_token:
        if not _token_ok(request, settings.admin_token):
            raise HTTPException(401, "missing or wrong admin token (Authorization: "
                                     "Bearer …, GRAINHEAT_ADMIN_TOKEN)")
    elif settings.token:
        raise HTTPException(403, "admin routes are off: this server has an API token but "
                                 "no GRAINHEAT_ADMIN_TOKEN")
    else:
        _only_from_this_machine(request)


def _token_ok(request: Request, token: str) -> bool:
    """``Authorization: Bearer <token>``, compared in constant time on the header's bytes (as
    the raw route does; tokens are ASCII, settings.TOKEN); two such headers are a 400."""
    given = request.headers.getlist("authorization")
    if len(given) > 1:
        raise HTTPException(400, "more than one authorization header: which one counts would "
                                 "be a guess")
    header = given[0].encode("latin-1") if given else b""
    return hmac.compare_digest(header, f"Bearer {token}".encode())


LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]", "::1")


def _only_from_this_machine(request: Request) -> None:
    """A token-less server's admin route: refuse what a browser tab could send it. A page of
    another site that rebinds its name to 127.0.0.1 still sends its own ``Host``, a
    cross-site ``fetch`` or form sends ``Origin``, and a form can post text/plain without a
    CORS preflight; a local client (curl, ``grainheat``) sends none of that."""
    host = _hostname(request.headers.get("host", ""))
    if host not in LOOPBACK_NAMES:
        raise HTTPException(403, f"the admin route of a server without tokens answers only "
                                 f"requests for a loopback host, not {host[:100]!r} (DNS "
                                 "rebinding); set GRAINHEAT_ADMIN_TOKEN to administer it "
                                 "from elsewhere")
    origin = request.headers.get("origin")
    if origin is not None and _hostname(origin.split("://", 1)[-1]) not in LOOPBACK_NAMES:
        raise HTTPException(403, f"the admin route of a server without tokens refuses "
                                 f"requests from web pages (Origin {origin[:100]!r})")
    kind = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if kind not in ("", "application/json"):
        raise HTTPException(415, f"the admin route takes an empty body or application/json, "
                                 f"not {kind[:100]!r}")


def _hostname(host: str) -> str:
    """``host[:port]`` (or ``[v6]:port``) → the name, lower case."""
    host = host.strip().lower()
    if host.startswith("["):
        return host[:host.find("]") + 1] if "]" in host else host
    return host.rsplit(":", 1)[0] if host.count(":") == 1 else host
