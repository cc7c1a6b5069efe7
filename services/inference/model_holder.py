"""The model the service answers with, swappable without a restart.

A request takes ``holder.current`` once and uses that object to the end, and a swap builds
the new :class:`Surrogate` completely (card checked) before one reference assignment replaces
the old: no request ever sees half a model. A model that fails its card is refused and the
old one stays.
"""
from __future__ import annotations

import threading
from pathlib import Path

from .surrogate import Surrogate


class ModelHolder:
    def __init__(self, path: Path):
        self._lock = threading.Lock()
        self.current: Surrogate = Surrogate(path)
        self.swaps = 0

    def swap(self, path: Path) -> Surrogate:
        """Load ``path`` and make it current; raises (and keeps the old) if it fails its card."""
        with self._lock:
            new = Surrogate(path)
            self.current = new
            self.swaps += 1
            return new
