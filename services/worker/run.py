"""One job, spec in, result out: what a worker process executes (no database here)."""
from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys

from ..contracts.limits import MAX_RVE_STEPS
from ..rve.protocol import RveResult, RveSpec, run_rve

PR_SET_PDEATHSIG = 1  # linux/prctl.h
_watching = False


def execute(spec_json: str, max_steps: int = MAX_RVE_STEPS) -> RveResult:
    """Run the RVE of a spec given as JSON (docs/method.md §3) within the step budget
    ``max_steps`` (past it: ``StepBudgetError``, the job's own failure); the coordinator
    stores the result."""
    die_with_parent()
    return run_rve(RveSpec.model_validate_json(spec_json), max_steps=max_steps)


def die_with_parent() -> bool:
    """In a child process on Linux, ask the kernel for SIGKILL when the parent (the
    coordinator, or a Dask nanny) dies: ``prctl(PR_SET_PDEATHSIG)``, so a killed coordinator
    leaves no worker computing a job nobody will store. Once per process; a parent already
    gone exits at once. Returns whether the watch is set (False elsewhere: the pool's own
    pipe ends an idle worker, a busy one finishes its job)."""
    global _watching
    parent = multiprocessing.parent_process()
    if _watching or parent is None or not sys.platform.startswith("linux"):
        return _watching
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) != 0:
        return False
    _watching = True
    if os.getppid() != parent.pid:  # the parent died before the watch was set
        os._exit(1)
    return True
