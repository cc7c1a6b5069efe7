"""``POST /v1/admin/reload``: swap the served model, under the admin token.

The body names a registered model by sha256 (the database's ``models`` table), or is empty
for the configured file again; a filesystem path is not accepted. It is read here, within a
small size limit and the body deadline, before pydantic sees it.
"""
from __future__ import annotations

import asyncio
import sqlite3
from pathlib import Path

from fastapi import APIRouter, Depends, HTTPException, Request
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from grainheat.db.store import default_db_path

from ...contracts.card import card_digest
from ..deps import ModelDep, ServiceDep, require_admin
from ..registry import registered_models
from ..schemas import describe
from ..settings import ServiceSettings

RELOAD_BODY_BYTES = 4096
REGISTRY_LOCK_S = 2.0  # how long a reload by sha256 waits for another program's lock, s

router = APIRouter(dependencies=[Depends(require_admin)])


class ReloadRequest(BaseModel):
    """Which model to swap in: a registered one by sha256, or (empty body) the configured
    file again. A filesystem path is not accepted."""

    model_config = ConfigDict(strict=True, extra="forbid")
    sha256: str | None = Field(None, pattern="^[0-9a-f]{64}$",
                               description="sha256 of a model in the database's models table")


@router.post("/v1/admin/reload",
             openapi_extra={"requestBody": {"required": False, "content": {
                 "application/json": {"schema": ReloadRequest.model_json_schema()}}}})
async def reload(request: Request, service: ServiceDep, holder: ModelDep) -> dict:
    """Swap the model atomically: a registered one by sha256, else the configured file.
    A model that fails its checks is refused (409) and the old one keeps serving."""
    settings = service.settings
    body = await _small_body(request, RELOAD_BODY_BYTES, settings.body_timeout)
    try:
        wanted = ReloadRequest.model_validate_json(body) if body.strip() else \
            ReloadRequest()
    except ValidationError as err:
        message, status = _reload_error(err)
        raise HTTPException(status, message) from None
    if wanted.sha256 is None:
        path, expected = settings.model_path, None
    else:  # SQLite waits for another program's lock: never on the event loop
        path, expected = await asyncio.to_thread(_registered, settings, wanted.sha256)
    try:
        new = await asyncio.to_thread(service.swap, path, expected)
    except (ValueError, OSError) as err:  # Surrogate raises nothing else for a bad file
        raise HTTPException(409, f"model refused, the old one stays: {err}") from None
    return {"model_sha256": new.sha256, "card_sha256": new.card_sha256,
            "swaps": holder.swaps}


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
    """:func:`..schemas.describe`, with a hint for a body that names a file."""
    if any(e["loc"][:1] == ("path",) for e in err.errors(include_url=False)):
        return ("path: a reload takes a registered model by sha256, or an empty body for "
                "the configured file; filesystem paths are not accepted"), 422
    return describe(err)


def _registered(settings: ServiceSettings, sha256: str) -> tuple[Path, str]:
    """(file, the card digest on record) of a model in the registry; 404 if not there."""
    db = Path(settings.db_path or default_db_path())
    try:
        rows = registered_models(db, timeout=REGISTRY_LOCK_S)
    except sqlite3.Error as err:
        locked = "locked" in str(err)
        raise HTTPException(409, f"the model registry {db.name} cannot be read: {err}"
                                 + (f" (another program held it for over {REGISTRY_LOCK_S:g} "
                                    "s; retry)" if locked else "")) from None
    row = next((r for r in rows if r["sha256"] == sha256), None)
    if row is None:
        raise HTTPException(404, f"no model with sha256 {sha256[:12]}… in the registry")
    try:
        digest = card_digest(row["card"]) if row["card"] is not None else None
    except (ValueError, TypeError, RecursionError):
        digest = None
    if digest is None:
        raise HTTPException(409, f"the registry's card of {sha256[:12]}… is not a readable "
                                 "card; the old model stays")
    return row["file"], digest
