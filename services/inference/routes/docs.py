"""``GET /openapi.json`` and ``GET /docs`` (Swagger UI), under the API token and kept out of
the document itself. The document is FastAPI's plus the entry of the raw conductivity route
(:mod:`..route`), generated from its request and response models; Swagger UI's files are
served from :data:`DOC_ASSETS`, where :mod:`..app` mounts them, so /docs needs no internet.
"""
from __future__ import annotations

from fastapi import APIRouter, Depends, FastAPI, Request
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.openapi.utils import get_openapi
from fastapi.responses import HTMLResponse, JSONResponse

from ...contracts.wire import BINARY
from ..deps import require_token
from ..route import PATH
from ..schemas import ConductivityRequest, ConductivityResponse

DOC_ASSETS = "/docs/assets"

router = APIRouter(dependencies=[Depends(require_token)])


@router.get("/openapi.json", include_in_schema=False)
def openapi(request: Request) -> JSONResponse:
    return JSONResponse(openapi_document(request.app))


@router.get("/docs", include_in_schema=False)
def docs(request: Request) -> HTMLResponse:
    return get_swagger_ui_html(openapi_url="/openapi.json", title=request.app.title + " · docs",
                               swagger_js_url=f"{DOC_ASSETS}/swagger-ui-bundle.js",
                               swagger_css_url=f"{DOC_ASSETS}/swagger-ui.css",
                               swagger_favicon_url=f"{DOC_ASSETS}/favicon.png")


def openapi_document(app: FastAPI) -> dict:
    """FastAPI's schema plus the raw conductivity route, generated from its models (made
    once per app)."""
    if app.openapi_schema is None:
        schema = get_openapi(title=app.title, version=app.version,
                             description=app.description, routes=app.routes)
        components = schema.setdefault("components", {}).setdefault("schemas", {})
        refs = "#/components/schemas/{model}"
        for model in (ConductivityRequest, ConductivityResponse):
            body = model.model_json_schema(ref_template=refs)
            components.update(body.pop("$defs", {}))
            components[model.__name__] = body
        error = {"application/json": {"schema": {
            "type": "object", "properties": {"detail": {"type": "string"}}}}}
        schema["paths"][PATH] = {"post": {
            "operationId": "conductivity",
            "summary": "K for a batch of (η, f or F, k, and the stress and the coordination "
                       "where the model needs them)",
            "requestBody": {"required": True, "content": {
                "application/json": {"schema": {"$ref": refs.format(
                    model="ConductivityRequest")}},
                BINARY: {"schema": {"type": "string", "format": "binary", "description":
                                    "little-endian float64 columns porosity, fabric (or "
                                    "fabric_xx, fabric_yy, fabric_xy), optionally "
                                    "stress_xx, stress_yy, stress_xy (Pa), optionally "
                                    "coordination (contacts per disk), then "
                                    "conductivity; headers X-Grainheat-Items, "
                                    "X-Grainheat-Columns, X-Grainheat-Outside. The answer: "
                                    "kxx, kyy, kxy (float64), inside (bytes), then kxx_sd, "
                                    "kyy_sd, kxy_sd (float64) from a model with an "
                                    "uncertainty output"}}}},
            "responses": {
                "200": {"description": "K = k·K̃ per item (W/(m·K)) and the inside flags",
                        "content": {"application/json": {"schema": {"$ref": refs.format(
                            model="ConductivityResponse")}}, BINARY: {}}},
                **{code: {"description": text, "content": error} for code, text in (
                    ("400", "malformed body"), ("401", "missing or wrong token"),
                    ("408", "the body came too slowly"), ("413", "too large"),
                    ("415", "unsupported content type"),
                    ("422", "invalid values, a stress or coordination the model needs "
                            "missing, or outside the region under reject"),
                    ("503", "no model yet"))}}}}
        app.openapi_schema = schema
    return app.openapi_schema
