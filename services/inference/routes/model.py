"""``GET /v1/model``: the served model's card, under the API token."""
from __future__ import annotations

from fastapi import APIRouter, Depends

from ..deps import ModelDep, require_token

router = APIRouter(dependencies=[Depends(require_token)])


@router.get("/v1/model")
def model(holder: ModelDep) -> dict:
    """The model card: sha256, metrics, validity region, input ranges, probes; its
    ``inputs.columns`` are the network's inputs (η, f when absent; a model with stress columns
    needs ``stress`` per request item, one with the ``coordination`` column a
    ``coordination``) and ``uncertainty`` (where present) says the answers carry ``k_sd``.
    ``GET /readyz`` says the same as ``request_fields`` and ``k_sd``."""
    return holder.current.card
