"""SIGHUP held from a process's first import (a leaf of the standard library only): a serving
process re-reads its model on SIGHUP, and one that arrives while it starts must not end it."""
from __future__ import annotations

import signal
import threading

_HANGUPS = threading.Event()  # set by a SIGHUP once hold_hangups has been called


def _hangup(*_) -> None:
    _HANGUPS.set()


def hold_hangups() -> threading.Event:
    """From now on a SIGHUP sets the returned event instead of ending the process (its default
    action); the service's lifespan folds a set event into one reload once it serves, and
    takes SIGHUP over. Idempotent: the dispatcher calls it before it loads the commands,
    ``serve`` again."""
    if hasattr(signal, "SIGHUP") and signal.getsignal(signal.SIGHUP) is not _hangup:
        signal.signal(signal.SIGHUP, _hangup)
    return _HANGUPS
