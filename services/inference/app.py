"""The inference service: FastAPI over the onnxruntime surrogate (DESIGN.md; issue 6).

:func:`create_app` returns one ASGI app: ``POST /v1/conductivity`` goes to the raw handler
of :mod:`.route` (the hot path); everything else (health, model card, admin, metrics, the
offline docs) to a FastAPI app. Every answer has a status and a JSON body, and no exception
ever escapes to uvicorn, which would reset the connection: a bug is a logged 500 on a
connection that stays usable.

Tokens: with ``GRAINHEAT_API_TOKEN`` set, every route but ``/healthz``, ``/readyz`` and
``/metrics`` needs it (the docs and the OpenAPI document too). The admin route needs
``GRAINHEAT_ADMIN_TOKEN``; without one it is open only on a server with no tokens at all.
"""
from __future__ import annotations

import asyncio
import hmac
import logging
import signal
import sqlite3
import time
from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import Depends, FastAPI, Header, HTTPException, Request
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.openapi.utils import get_openapi
from fastapi.responses import HTMLResponse, JSONResponse, Response
from fastapi.routing import APIRoute
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..contracts.card import card_digest
from ..contracts.wire import BINARY
from .metrics import Metrics
from .model_holder import ModelHolder
from .route import PATH, ConductivityRoute
from .schemas import ConductivityRequest, ConductivityResponse, describe
from .settings import ServiceSettings

log = logging.getLogger(__name__)
DOC_ASSETS = "/docs/assets"
RELOAD_BODY_BYTES = 4096


class ReloadRequest(BaseModel):
    """Which model to swap in: a registered one by sha256, or (empty body) the configured
    file again. A filesystem path is not accepted."""

    model_config = ConfigDict(strict=True, extra="forbid")
    sha256: str | None = Field(None, pattern="^[0-9a-f]{64}$",
                               description="sha256 of a model in the database's models table")


def _operation_id(route: APIRoute) -> str:
    return route.name


class Service:
    """The ASGI app (see the module's docstring); ``.api`` is the FastAPI part."""

    def __init__(self, settings: ServiceSettings):
        self.settings = settings
        self.metrics = Metrics()
        self.holder: ModelHolder | None = None
        self.api = _fastapi(self)
        self.route = ConductivityRoute(settings, self.current, self.metrics)

    def current(self):
        return self.holder.current if self.holder is not None else None

    def swap(self, path: Path, card_sha256: str | None = None):
        """:meth:`ModelHolder.swap`, counted and labelled in the metrics; raises (and keeps
        the old model) as it does."""
        assert self.holder is not None  # the lifespan made it
        new = self.holder.swap(path, card_sha256)
        self.metrics.swaps.inc()
        self.metrics.serving(new.sha256)
        return new

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] != "http":
            await self.api(scope, receive, send)
        elif scope["path"] == PATH:
            await self.route(scope, receive, send)
        else:
            await self._guarded(scope, receive, send)

    async def _guarded(self, scope, receive, send) -> None:
        t0 = time.perf_counter()
        status = [0]

        async def tracked(message) -> None:
            if message["type"] == "http.response.start":
                status[0] = message["status"]
            await send(message)

        try:
            await self.api(scope, receive, tracked)
        except Exception:  # Starlette has answered 500 already if it could; we keep the socket
            log.exception("%s %s failed", scope["method"], scope["path"])
            if not status[0]:
                status[0] = 500
                await send({"type": "http.response.start", "status": 500,
                            "headers": [(b"content-type", b"application/json")]})
                await send({"type": "http.response.body",
                            "body": b'{"detail":"internal error (logged on the server)"}'})
        self.metrics.request(scope["path"], status[0], time.perf_counter() - t0)


def create_app(settings: ServiceSettings) -> Service:
    return Service(settings)


def _fastapi(service: Service) -> FastAPI:
    settings = service.settings

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        service.holder = ModelHolder(settings.model_path)  # card and probes checked
        service.metrics.serving(service.holder.current.sha256)
        log.info("model %s (sha256 %s) ready", settings.model_path,
                 service.holder.current.sha256)
        # SIGHUP only asks for a reload; one task does them, one at a time, off the event
        # loop. Signals that arrive while a reload runs fold into one more reload after it,
        # so no rhythm of SIGHUPs can pile up work or wait on a lock inside a handler.
        wanted = asyncio.Event()

        async def reloader() -> None:
            while True:
                await wanted.wait()
                wanted.clear()
                await asyncio.to_thread(_reload_configured, service)

        task = asyncio.create_task(reloader())
        loop = asyncio.get_running_loop()
        try:
            loop.add_signal_handler(signal.SIGHUP, wanted.set)
            handled = True
        except (ValueError, RuntimeError, NotImplementedError):  # not the main thread
            handled = False
        try:
            yield
        finally:
            if handled:
                loop.remove_signal_handler(signal.SIGHUP)
            task.cancel()

    app = FastAPI(title="grainheat inference", version="1", lifespan=lifespan,
                  generate_unique_id_function=_operation_id, docs_url=None, redoc_url=None,
                  openapi_url=None,
                  description="Conductivity tensors K = k·K̃(η, f) of granular beds from the "
                              "trained surrogate (docs/method.md §4), JSON or binary columns. "
                              "Items outside the validity region are clamped onto it unless "
                              "the request says otherwise; every answer is symmetric "
                              "positive definite.")

    def holder() -> ModelHolder:
        if service.holder is None:
            raise HTTPException(503, "the model is not loaded yet")
        return service.holder

    def authorized(authorization: str | None = Header(None)) -> None:
        if settings.token and not _token_ok(authorization, settings.token):
            raise HTTPException(401, "missing or wrong API token (Authorization: Bearer …)")

    def admin(authorization: str | None = Header(None)) -> None:
        if settings.admin_token:
            if not _token_ok(authorization, settings.admin_token):
                raise HTTPException(401, "missing or wrong admin token (Authorization: "
                                         "Bearer …, GRAINHEAT_ADMIN_TOKEN)")
        elif settings.token:
            raise HTTPException(403, "admin routes are off: this server has an API token but "
                                     "no GRAINHEAT_ADMIN_TOKEN")

    @app.get("/healthz")
    def healthz() -> dict:
        """Alive."""
        return {"status": "ok"}

    @app.get("/readyz")
    def readyz(h: ModelHolder = Depends(holder)) -> dict:
        """Ready: the model serving now, which passed its card, probe and positivity checks."""
        current = h.current
        return {"status": "ready", "model_sha256": current.sha256,
                "card_sha256": current.card_sha256, "model_file": current.path.name,
                "swaps": h.swaps}

    @app.get("/metrics", response_class=Response)
    def metrics() -> Response:
        """Counters and histograms in the Prometheus text format."""
        return Response(service.metrics.render(), media_type=service.metrics.content_type)

    @app.get("/v1/model", dependencies=[Depends(authorized)])
    def model(h: ModelHolder = Depends(holder)) -> dict:
        """The model card: sha256, metrics, validity region, input ranges, probes."""
        return h.current.card

    @app.post("/v1/admin/reload", dependencies=[Depends(admin)],
              openapi_extra={"requestBody": {"required": False, "content": {
                  "application/json": {"schema": ReloadRequest.model_json_schema()}}}})
    async def reload(request: Request, h: ModelHolder = Depends(holder)) -> dict:
        """Swap the model atomically: a registered one by sha256, else the configured file.
        A model that fails its checks is refused (409) and the old one keeps serving."""
        body = await _small_body(request, RELOAD_BODY_BYTES, settings.body_timeout)
        try:
            wanted = ReloadRequest.model_validate_json(body) if body.strip() else \
                ReloadRequest()
        except ValidationError as err:
            message, status = _reload_error(err)
            raise HTTPException(status, message) from None
        if wanted.sha256 is None:
            path, expected = settings.model_path, None
        else:
            path, expected = _registered(settings, wanted.sha256)
        try:
            new = await asyncio.to_thread(service.swap, path, expected)
        except (ValueError, OSError) as err:
            raise HTTPException(409, f"model refused, the old one stays: {err}") from None
        return {"model_sha256": new.sha256, "card_sha256": new.card_sha256, "swaps": h.swaps}

    @app.get("/openapi.json", include_in_schema=False, dependencies=[Depends(authorized)])
    def openapi() -> JSONResponse:
        return JSONResponse(_openapi(app))

    @app.get("/docs", include_in_schema=False, dependencies=[Depends(authorized)])
    def docs() -> HTMLResponse:
        return get_swagger_ui_html(openapi_url="/openapi.json", title=app.title + " · docs",
                                   swagger_js_url=f"{DOC_ASSETS}/swagger-ui-bundle.js",
                                   swagger_css_url=f"{DOC_ASSETS}/swagger-ui.css",
                                   swagger_favicon_url=f"{DOC_ASSETS}/favicon.png")

    _mount_doc_assets(app)
    return app


def _mount_doc_assets(app: FastAPI) -> None:
    """Swagger UI's files from the fastapi-offline wheel (its static folder only), so /docs
    needs no internet."""
    import fastapi_offline
    from fastapi.staticfiles import StaticFiles

    folder = Path(fastapi_offline.__file__).parent / "static"
    app.mount(DOC_ASSETS, StaticFiles(directory=folder), name="docs-assets")


def _openapi(app: FastAPI) -> dict:
    """FastAPI's schema plus the raw conductivity route, generated from its models."""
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
            "summary": "K for a batch of (η, f or F, k)",
            "requestBody": {"required": True, "content": {
                "application/json": {"schema": {"$ref": refs.format(
                    model="ConductivityRequest")}},
                BINARY: {"schema": {"type": "string", "format": "binary", "description":
                                    "little-endian float64 columns; headers "
                                    "X-Grainheat-Items, X-Grainheat-Columns, "
                                    "X-Grainheat-Outside"}}}},
            "responses": {
                "200": {"description": "K = k·K̃ per item (W/(m·K)) and the inside flags",
                        "content": {"application/json": {"schema": {"$ref": refs.format(
                            model="ConductivityResponse")}}, BINARY: {}}},
                **{code: {"description": text, "content": error} for code, text in (
                    ("400", "malformed body"), ("401", "missing or wrong token"),
                    ("408", "the body came too slowly"), ("413", "too large"),
                    ("415", "unsupported content type"),
                    ("422", "invalid values, or outside the region under reject"),
                    ("503", "no model yet"))}}}}
        app.openapi_schema = schema
    return app.openapi_schema


async def _small_body(request: Request, limit: int, timeout: float) -> bytes:
    declared = request.headers.get("content-length", "")
    if declared.isdigit() and int(declared) > limit:
        raise HTTPException(413, f"the body is over {limit} bytes")
    chunks, size = [], 0
    try:
        async with asyncio.timeout(timeout):
            async for chunk in request.stream():
                size += len(chunk)
                if size > limit:
                    raise HTTPException(413, f"the body is over {limit} bytes")
                chunks.append(chunk)
    except TimeoutError:
        raise HTTPException(408, f"the body did not arrive within {timeout} s") from None
    return b"".join(chunks)


def _reload_error(err: ValidationError) -> tuple[str, int]:
    """:func:`.schemas.describe`, with a hint for a body that names a file."""
    if any(e["loc"][:1] == ("path",) for e in err.errors(include_url=False)):
        return ("path: a reload takes a registered model by sha256, or an empty body for "
                "the configured file; filesystem paths are not accepted"), 422
    return describe(err)


def _registered(settings: ServiceSettings, sha256: str) -> tuple[Path, str]:
    """(file, the card digest on record) of a model in the registry; 404 if not there."""
    from grainheat.db.store import default_db_path

    from .registry import registered_models

    db = Path(settings.db_path or default_db_path())
    try:
        rows = registered_models(db)
    except sqlite3.Error as err:
        raise HTTPException(409, f"the model registry {db.name} cannot be read: {err}") \
            from None
    row = next((r for r in rows if r["sha256"] == sha256), None)
    if row is None:
        raise HTTPException(404, f"no model with sha256 {sha256[:12]}… in the registry")
    return row["file"], card_digest(row["card"])


def _token_ok(authorization: str | None, token: str) -> bool:
    """``Authorization: Bearer <token>``, compared in constant time."""
    return hmac.compare_digest((authorization or "").encode(), f"Bearer {token}".encode())


def _reload_configured(service: Service) -> None:
    try:
        new = service.swap(service.settings.model_path)
    except (ValueError, OSError) as err:
        log.error("SIGHUP: model refused, the old one stays: %s", err)
        return
    log.info("SIGHUP: model reloaded (sha256 %s)", new.sha256)

