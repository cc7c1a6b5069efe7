"""``GET /v1/model``: the served model's card, under the API token."""
from __future__ import annotations

from fastapi import APIRouter, Depends

from ..deps import ModelDep, require_token

router = APIRouter(dependencies=[Depends(require_token)])


@router.get("/v1/model")
def model(holder: ModelDep) -> dict:
    """The model card: sha256, metrics, validity region, input ranges, probes."""
    return holder.current.card
