"""What the service answers from: its settings, its metrics and the served model (a
:class:`.model_holder.ModelHolder`, made by the app's lifespan), with the one way to swap that
model. :mod:`.app` builds the ASGI app on it; :mod:`.deps` hands it to the FastAPI routes.
"""
from __future__ import annotations

from pathlib import Path

from .metrics import Metrics
from .model_holder import ModelHolder
from .settings import ServiceSettings
from .surrogate import Surrogate


class Service:
    """Settings, metrics and the model holder of one app (``holder`` is None until the
    lifespan has loaded the model)."""

    def __init__(self, settings: ServiceSettings):
        self.settings = settings
        self.metrics = Metrics()
        self.holder: ModelHolder | None = None

    def current(self) -> Surrogate | None:
        return self.holder.current if self.holder is not None else None

    def swap(self, path: Path, card_sha256: str | None = None) -> Surrogate:
        """:meth:`ModelHolder.swap`, counted and labelled in the metrics; raises (and keeps
        the old model) as it does."""
        assert self.holder is not None  # the lifespan made it
        new = self.holder.swap(path, card_sha256)
        self.metrics.swaps.inc()
        self.metrics.serving(new.sha256)
        return new
