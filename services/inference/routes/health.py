"""The open routes (no token): liveness, readiness and the Prometheus metrics."""
from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import Response

from ..deps import ModelDep, ServiceDep

router = APIRouter()


@router.get("/healthz")
def healthz() -> dict:
    """Alive."""
    return {"status": "ok"}


@router.get("/readyz")
def readyz(holder: ModelDep) -> dict:
    """Ready: the model serving now, which passed its card, probe and positivity checks."""
    current = holder.current
    return {"status": "ready", "model_sha256": current.sha256,
            "card_sha256": current.card_sha256, "model_file": current.path.name,
            "swaps": holder.swaps}


@router.get("/metrics", response_class=Response)
def metrics(service: ServiceDep) -> Response:
    """Counters and histograms in the Prometheus text format."""
    return Response(service.metrics.render(), media_type=service.metrics.content_type)
