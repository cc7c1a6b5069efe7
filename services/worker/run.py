"""One job, spec in, result out: what a worker process executes (no database here)."""
from __future__ import annotations

import os
import socket

from ..rve.protocol import RveResult, RveSpec, run_rve


def execute(spec_json: str) -> RveResult:
    """Run the RVE of a spec given as JSON (docs/method.md §3); the coordinator stores the
    result."""
    return run_rve(RveSpec.model_validate_json(spec_json))


def worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"
