"""The service's FastAPI routes, one module per access rule, gathered on one router as the
FastAPI full-stack template's ``api/main.py`` gathers ``api/routes/*``:

* :mod:`.health`: ``/healthz``, ``/readyz``, ``/metrics``, open (what supervisors poll);
* :mod:`.model`: ``/v1/model``, the model card, under the API token;
* :mod:`.admin`: ``/v1/admin/reload``, under the admin token;
* :mod:`.docs`: ``/openapi.json`` and ``/docs``, under the API token.

``POST /v1/conductivity`` is not among them: it is the raw ASGI route of :mod:`..route`,
which :mod:`..app` puts in front of FastAPI.
"""
from __future__ import annotations

from fastapi import APIRouter

from . import admin, docs, health, model

router = APIRouter()
for part in (health, model, admin, docs):  # in the OpenAPI document's order
    router.include_router(part.router)
