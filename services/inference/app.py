"""The inference service: FastAPI over the onnxruntime surrogate (DESIGN.md; issue 6).

Routes are thin: parse (JSON or binary, :mod:`.schemas`), take the current model once
(:mod:`.model_holder`), evaluate, encode in the request's format. Bad input is a 4xx with a
message that says what and where; nothing reaches a 500 but a bug.
"""
from __future__ import annotations

import asyncio
import hmac
import json
import logging
import signal
from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import Depends, FastAPI, Header, HTTPException, Request
from fastapi.responses import JSONResponse, Response
from fastapi.routing import APIRoute

from .model_holder import ModelHolder
from .schemas import BINARY, InputError, encode_binary, parse_binary, parse_json
from .settings import ServiceSettings
from .surrogate import OutsideValidityError

log = logging.getLogger(__name__)

CONDUCTIVITY_DOC = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {"schema": {
                "type": "object", "required": ["porosity", "conductivity"],
                "properties": {
                    "porosity": {"type": "array", "items": {"type": "number"},
                                 "description": "η in (0, 1)"},
                    "fabric": {"type": "array", "items": {"type": "number"},
                               "description": "f = Fxx − Fyy (or the three fabric_* columns)"},
                    "fabric_xx": {"type": "array", "items": {"type": "number"}},
                    "fabric_yy": {"type": "array", "items": {"type": "number"}},
                    "fabric_xy": {"type": "array", "items": {"type": "number"}},
                    "conductivity": {"oneOf": [{"type": "number"}, {"type": "array",
                                                                    "items": {"type": "number"}}],
                                     "description": "material k, W/(m·K), > 0"},
                    "outside": {"type": "string", "enum": ["extrapolate", "clamp", "reject"]},
                }}},
            BINARY: {"schema": {"type": "string", "format": "binary",
                                "description": "little-endian float64 columns; headers "
                                               "X-Grainheat-Items, X-Grainheat-Columns "
                                               "(see services/inference/schemas.py)"}},
        },
    },
    "responses": {"200": {"description": "K = k·K̃ per item (Kxx, Kyy, Kxy in W/(m·K)) and "
                                         "whether (η, f) lies in the validity region",
                          "content": {"application/json": {}, BINARY: {}}}},
}


def _operation_id(route: APIRoute) -> str:
    return route.name


def create_app(settings: ServiceSettings) -> FastAPI:
    holder_box: dict = {}

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        holder_box["holder"] = ModelHolder(settings.model_path)  # card checked before serving
        log.info("model %s (sha256 %s) ready", settings.model_path,
                 holder_box["holder"].current.sha256)
        # SIGHUP only asks for a reload; one task does them, one at a time, off the event
        # loop. Signals that arrive while a reload runs fold into one more reload after it,
        # so no rhythm of SIGHUPs can pile up work or wait on a lock inside a handler.
        wanted = asyncio.Event()

        async def reloader() -> None:
            while True:
                await wanted.wait()
                wanted.clear()
                await asyncio.to_thread(_reload, holder_box["holder"], settings.model_path)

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
                  generate_unique_id_function=_operation_id,
                  description="Conductivity tensors K = k·K̃(η, f) of granular beds from the "
                              "trained surrogate (docs/method.md §4). JSON or binary columns.")

    def holder() -> ModelHolder:
        if "holder" not in holder_box:
            raise HTTPException(503, "the model is not loaded yet")
        return holder_box["holder"]

    def authorized(authorization: str | None = Header(None)) -> None:
        if settings.token and not _token_ok(authorization, settings.token):
            raise HTTPException(401, "missing or wrong API token (Authorization: Bearer …)")

    @app.exception_handler(InputError)
    async def _input_error(request: Request, err: InputError):
        return JSONResponse({"detail": str(err)}, status_code=err.status)

    @app.get("/healthz")
    def healthz() -> dict:
        """Alive."""
        return {"status": "ok"}

    @app.get("/readyz")
    def readyz(h: ModelHolder = Depends(holder)) -> dict:
        """Ready: the model is loaded and matched its card."""
        return {"status": "ready", "model_sha256": h.current.sha256}

    @app.get("/v1/model", dependencies=[Depends(authorized)])
    def model(h: ModelHolder = Depends(holder)) -> dict:
        """The model card: sha256, metrics, validity region, input ranges."""
        return h.current.card

    @app.post("/v1/admin/reload", dependencies=[Depends(authorized)])
    def reload(body: dict | None = None, h: ModelHolder = Depends(holder)) -> dict:
        """Swap the model atomically (default: re-read the configured file)."""
        given = body.get("path") if body else None
        if given is not None and (not isinstance(given, str) or not 0 < len(given) <= 4096):
            raise HTTPException(422, "path: a file path of 1 to 4096 characters")
        path = Path(given) if given else settings.model_path
        try:
            new = h.swap(path)
        except (ValueError, OSError) as err:
            raise HTTPException(409, f"model refused, the old one stays: {err}") from None
        return {"model_sha256": new.sha256, "swaps": h.swaps}

    @app.post("/v1/conductivity", openapi_extra=CONDUCTIVITY_DOC)
    async def conductivity(request: Request):
        """K for a batch of (η, f or F, k)."""
        # the hot path checks the token and the model inline (no dependency resolution)
        if settings.token and not _token_ok(request.headers.get("authorization"),
                                            settings.token):
            raise HTTPException(401, "missing or wrong API token (Authorization: Bearer …)")
        h = holder()
        kind = request.headers.get("content-type", "").split(";")[0].strip()
        if kind not in ("application/json", BINARY):
            raise InputError(f"content type must be application/json or {BINARY}, got "
                             f"{kind or 'none'}", 415)
        declared = request.headers.get("content-length")
        if declared and declared.isdigit() and int(declared) > settings.max_body_bytes:
            raise InputError(f"the body ({declared} bytes) is over the limit of "
                             f"{settings.max_body_bytes}", 413)
        body = await _read_limited(request, settings.max_body_bytes)
        if kind == BINARY:
            batch = parse_binary(body, request.headers, settings.max_items)
        else:
            try:
                data = json.loads(body)
            except (json.JSONDecodeError, UnicodeDecodeError) as err:
                raise InputError(f"malformed JSON: {err}", 400) from None
            batch = parse_json(data, settings.max_items)
        surrogate = h.current  # one model for the whole request
        try:
            tensor, inside = surrogate.conductivity(batch.porosity, batch.fabric,
                                                    batch.conductivity, batch.outside)
        except OutsideValidityError as err:
            raise InputError(f"reject: {err}", 422) from None
        if kind == BINARY:
            return Response(encode_binary(tensor, inside), media_type=BINARY,
                            headers={"X-Grainheat-Items": str(inside.size),
                                     "X-Grainheat-Columns": "kxx,kyy,kxy,inside",
                                     "X-Grainheat-Model": surrogate.sha256})
        return JSONResponse({"kxx": tensor[:, 0].tolist(), "kyy": tensor[:, 1].tolist(),
                             "kxy": tensor[:, 2].tolist(), "inside": inside.tolist(),
                             "model_sha256": surrogate.sha256})

    return app


async def _read_limited(request: Request, limit: int) -> bytes:
    chunks, size = [], 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > limit:
            raise InputError(f"the body is over the limit of {limit} bytes", 413)
        chunks.append(chunk)
    return b"".join(chunks)


def _token_ok(authorization: str | None, token: str) -> bool:
    """``Authorization: Bearer <token>``, compared in constant time."""
    return hmac.compare_digest((authorization or "").encode(), f"Bearer {token}".encode())


def _reload(holder: ModelHolder, path: Path) -> None:
    try:
        holder.swap(path)
        log.info("SIGHUP: model reloaded (sha256 %s)", holder.current.sha256)
    except ValueError as err:
        log.error("SIGHUP: model refused, the old one stays: %s", err)

