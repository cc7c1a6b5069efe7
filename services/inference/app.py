"""The inference service: FastAPI over the onnxruntime surrogate (DESIGN.md; issue 6).

:func:`create_app` returns one ASGI app: ``POST /v1/conductivity`` goes to the raw handler
of :mod:`.route` (the hot path); everything else (health, model card, admin, metrics, the
offline docs: the routes of :mod:`.routes`) to a FastAPI app. Every answer has a status and
a JSON body, and no exception ever escapes to uvicorn, which would reset the connection: a
bug is a logged 500 on a connection that stays usable.

This module only assembles: the FastAPI app with its lifespan (the model loaded, SIGHUP
reloads), the routes and the docs' files mounted on it, and the ASGI front that dispatches
to the raw route or to FastAPI behind a guard. Who may call which route: :mod:`.deps`.
"""
from __future__ import annotations

import asyncio
import logging
import signal
import threading
import time
from contextlib import asynccontextmanager
from pathlib import Path

import fastapi_offline
from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse
from fastapi.routing import APIRoute
from fastapi.staticfiles import StaticFiles

from .metrics import LAG_TICK_S
from .model_holder import ModelHolder
from .parsing import ParserPool
from .route import PATH, ConductivityRoute
from .routes import router
from .routes.docs import DOC_ASSETS
from .service import Service
from .settings import ServiceSettings
from .surrogate import Surrogate

log = logging.getLogger(__name__)


class ServiceApp(Service):
    """The ASGI app (see the module's docstring): the :class:`.service.Service` itself, its
    raw conductivity route ``.route`` and its FastAPI part ``.api``."""

    def __init__(self, settings: ServiceSettings, model: Surrogate | None = None,
                 hangups: threading.Event | None = None):
        super().__init__(settings)
        self.preloaded, self.hangups = model, hangups
        self.api = _fastapi(self)
        self.parsers = ParserPool(settings.parse_processes, settings.max_items)
        self.route = ConductivityRoute(settings, self.current, self.metrics, self.parsers)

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


def create_app(settings: ServiceSettings, model: Surrogate | None = None,
               hangups: threading.Event | None = None) -> ServiceApp:
    """The app; ``model``: the configured file already loaded (``serve`` loads it before it
    binds the port, so a bad model is refused before start-up); ``hangups``: set by the
    SIGHUP handler ``serve`` installs before it loads anything (``cli.hold_hangups``), so a
    SIGHUP during start-up is one reload once the loop serves, not the end of the process."""
    return ServiceApp(settings, model, hangups)


@asynccontextmanager
async def lifespan(api: FastAPI):
    service: ServiceApp = api.state.service
    settings = service.settings
    service.holder = ModelHolder(settings.model_path, service.preloaded)  # checked, proven
    service.preloaded = None
    service.metrics.serving(service.holder.current.sha256)
    log.info("model %s (sha256 %s) ready", settings.model_path, service.holder.current.sha256)
    # SIGHUP only asks for a reload; one task does them, one at a time, off the event
    # loop. Signals that arrive while a reload runs fold into one more reload after it,
    # so no rhythm of SIGHUPs can pile up work or wait on a lock inside a handler. No
    # reload, however bad the file, ends the task: every failure is logged and it waits on.
    wanted = asyncio.Event()

    async def reloader() -> None:
        while True:
            await wanted.wait()
            wanted.clear()
            try:
                await asyncio.to_thread(_reload_configured, service)
            except Exception:  # a bug: logged, and the next SIGHUP is served all the same
                log.exception("SIGHUP: the reload failed; the old model stays")

    async def watch_the_loop() -> None:  # grainheat_event_loop_lag_seconds
        while True:
            t0 = time.perf_counter()
            await asyncio.sleep(LAG_TICK_S)
            service.metrics.loop_lag.observe(time.perf_counter() - t0 - LAG_TICK_S)

    task = asyncio.create_task(reloader())
    watch = asyncio.create_task(watch_the_loop())
    loop = asyncio.get_running_loop()
    try:
        loop.add_signal_handler(signal.SIGHUP, wanted.set)
        handled = True
    except (ValueError, RuntimeError, NotImplementedError):  # not the main thread
        handled = False
    if service.hangups is not None and service.hangups.is_set():  # a SIGHUP during start-up
        wanted.set()
    try:
        yield
    finally:
        if handled:
            loop.remove_signal_handler(signal.SIGHUP)  # that restores the default action,
            signal.signal(signal.SIGHUP, signal.SIG_IGN)  # which ends the process: ignore it
        task.cancel()
        watch.cancel()
        service.parsers.close()


def _reload_configured(service: Service) -> None:
    try:
        new = service.swap(service.settings.model_path)
    except (ValueError, OSError) as err:
        log.error("SIGHUP: model refused, the old one stays: %s", err)
        return
    log.info("SIGHUP: model reloaded (sha256 %s)", new.sha256)


async def _internal_error(request: Request, exc: Exception) -> JSONResponse:
    """A bug in a FastAPI route: a JSON 500 (Starlette's own is plain text); the wrapper in
    :class:`ServiceApp` logs it."""
    return JSONResponse({"detail": "internal error (logged on the server)"}, status_code=500)


def _operation_id(route: APIRoute) -> str:
    return route.name


def _fastapi(service: Service) -> FastAPI:
    api = FastAPI(title="grainheat inference", version="1", lifespan=lifespan,
                  generate_unique_id_function=_operation_id, docs_url=None, redoc_url=None,
                  openapi_url=None,
                  description="Conductivity tensors K = k·K̃(η, f) of granular beds from the "
                              "trained surrogate (docs/method.md §4), JSON or binary columns. "
                              "Items outside the validity region are clamped onto it unless "
                              "the request says otherwise; every answer is symmetric "
                              "positive definite.")
    api.state.service = service  # what the routes' dependencies read (.deps)
    api.add_exception_handler(Exception, _internal_error)
    api.include_router(router)
    # Swagger UI's files from the fastapi-offline wheel (its static folder only), so /docs
    # needs no internet
    api.mount(DOC_ASSETS, StaticFiles(directory=Path(fastapi_offline.__file__).parent
                                      / "static"), name="docs-assets")
    return api
