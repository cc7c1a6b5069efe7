"""The model the service answers with, swappable without a restart.

A request takes ``holder.current`` once and uses that object to the end, and a swap builds
the new :class:`Surrogate` completely (card, probes and positivity checked) before one
reference assignment replaces the old: no request ever sees half a model. A model that fails
a check is refused and the old one stays.
"""
from __future__ import annotations

import threading
from pathlib import Path

from ..contracts.card import ModelFileError
from .surrogate import Surrogate


class ModelHolder:
    def __init__(self, path: Path, loaded: Surrogate | None = None):
        """The model of ``path``, or ``loaded`` (that file, already loaded and checked)."""
        self._lock = threading.Lock()
        self.current: Surrogate = loaded if loaded is not None else Surrogate(path)
        self.swaps = 0

    def swap(self, path: Path, card_sha256: str | None = None) -> Surrogate:
        """Load ``path`` and make it current; raises (and keeps the old) if it fails a check
        or, with ``card_sha256`` (the registry's record), if its card is not that one."""
        with self._lock:
            new = Surrogate(path)
            if card_sha256 is not None and new.card_sha256 != card_sha256:
                raise ModelFileError(f"{path}: its card is not the one registered for this "
                                     "model (the card or the registry was changed)")
            self.current = new
            self.swaps += 1
            return new
