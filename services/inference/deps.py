"""The FastAPI routes' dependencies (:mod:`.routes`), as ``Annotated`` aliases in the manner
of the FastAPI full-stack template's ``api/deps.py``: the app's :class:`.service.Service`, its
served model, and the token checks.

Tokens: with ``GRAINHEAT_API_TOKEN`` set, every route but ``/healthz``, ``/readyz`` and
``/metrics`` needs it (the docs and the OpenAPI document too; the raw conductivity route
checks it itself). The admin route needs ``GRAINHEAT_ADMIN_TOKEN``; without one it is open
only on a server with no tokens at all.
"""
from __future__ import annotations

import hmac
from typing import Annotated

from fastapi import Depends, Header, HTTPException, Request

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
Authorization = Annotated[str | None, Header()]


def require_token(service: ServiceDep, authorization: Authorization = None) -> None:
    """The API token, where the server has one."""
    token = service.settings.token
    if token and not _token_ok(authorization, token):
        raise HTTPException(401, "missing or wrong API token (Authorization: Bearer …)")


def require_admin(service: ServiceDep, authorization: Authorization = None) -> None:
    """The admin token; with an API token but no admin token the admin routes are off."""
    settings = service.settings
    if settings.admin_token:
        if not _token_ok(authorization, settings.admin_token):
            raise HTTPException(401, "missing or wrong admin token (Authorization: "
                                     "Bearer …, GRAINHEAT_ADMIN_TOKEN)")
    elif settings.token:
        raise HTTPException(403, "admin routes are off: this server has an API token but "
                                 "no GRAINHEAT_ADMIN_TOKEN")


def _token_ok(authorization: str | None, token: str) -> bool:
    """``Authorization: Bearer <token>``, compared in constant time."""
    return hmac.compare_digest((authorization or "").encode(), f"Bearer {token}".encode())
