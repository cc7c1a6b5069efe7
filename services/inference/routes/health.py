"""The open routes (no token): liveness, readiness and the Prometheus metrics."""
from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import JSONResponse, Response

from ..deps import ModelDep, ServiceDep

router = APIRouter()


@router.get("/healthz")
def healthz() -> dict:
    """Alive."""
    return {"status": "ok"}


@router.get("/readyz", responses={503: {"description": "no model yet, or the model serving "
                                                      "has given answers it must not give"}})
def readyz(holder: ModelDep) -> JSONResponse:
    """Ready: the model serving now, which passed its card, probe and positivity checks; 503
    ``degraded`` once it has answered K̃ ≤ 0 inside its validity region (answers withheld,
    ``grainheat_withheld_items_total``) until another model is swapped in. It also says what
    the model takes and gives: ``inputs`` (the network's columns), ``request_fields`` (what a
    request must give: ``stress`` too for a model of the stress, ``coordination`` for one of the
    coordination) and ``k_sd`` (whether answers
    carry σ of K)."""
    current = holder.current
    body = {"status": "degraded" if current.faults else "ready",
            "model_sha256": current.sha256, "card_sha256": current.card_sha256,
            "model_file": current.path.name, "swaps": holder.swaps,
            "withheld_answers": current.faults, "inputs": list(current.columns),
            "request_fields": current.request_fields, "k_sd": bool(current.uncertainty)}
    return JSONResponse(body, status_code=503 if current.faults else 200)


@router.get("/metrics", response_class=Response)
def metrics(service: ServiceDep) -> Response:
    """Counters and histograms in the Prometheus text format."""
    return Response(service.metrics.render(), media_type=service.metrics.content_type)
