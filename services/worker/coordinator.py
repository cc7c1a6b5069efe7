"""The coordinator: it leases runnable jobs from the database, submits them to an executor,
stores each result as it arrives (arrays file, then row) while it still holds the job's lease,
records failures with their error, and retries them up to ``max_attempts``. Re-running a
campaign is a no-op for finished specs and finishes exactly the missing ones (DESIGN.md,
Contracts).

Several coordinators may run on one database (docs/reliability.md): each job is leased to one
of them (token, heartbeat, expiry); the others leave a live lease alone and take the job over
only once its lease has expired. A coordinator whose executor breaks, or that is interrupted,
puts its own jobs back without counting an attempt; attempts count only the failures the job
itself raised.
"""
from __future__ import annotations

import logging
import os
import socket
import sqlite3
import statistics
import threading
import time
import traceback
import uuid
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from concurrent.futures.process import BrokenProcessPool

from grainheat.db.store import LEASE_S, Store
from grainheat.services.contracts.limits import MAX_RVE_STEPS

from .run import execute

log = logging.getLogger(__name__)


class WorkerLost(RuntimeError):
    """A worker process died; its jobs are pending again and a re-run resumes."""


def coordinator_id() -> str:
    """``host:pid:nonce``: the lease owner, unique even if a pid is reused."""
    return f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:8]}"


class Heartbeat(threading.Thread):
    """Renews every lease of ``worker`` each ``lease_s / 4`` s on its own connection."""

    def __init__(self, store: Store, worker: str, lease_s: float):
        super().__init__(daemon=True, name="lease-heartbeat")
        self.path, self.worker, self.lease_s = store.path, worker, lease_s
        self.halt = threading.Event()

    def run(self) -> None:
        try:
            with Store(self.path, create=False) as store:
                while not self.halt.wait(self.lease_s / 4):
                    try:
                        store.heartbeat(self.worker, self.lease_s)
                    except sqlite3.OperationalError as err:  # busy or full: the next beat
                        log.warning("lease heartbeat failed: %s", err)
        except (sqlite3.Error, OSError, RuntimeError, ValueError) as err:  # cannot even open
            log.warning("lease heartbeat stopped: %s; the leases expire unless renewed", err)


def _release(store: Store, worker: str, lease_s: float) -> None:
    """Put this coordinator's jobs back (no attempt counted). If the database cannot take
    the write (a full disk, a lock held past the timeout), say so and go on: the leases
    expire within ``lease_s`` and the next run takes the jobs over, so nothing is lost."""
    try:
        store.release_owned(worker, "lost")
    except sqlite3.Error as err:
        log.warning("could not put the running jobs back (%s): their leases expire within "
                    "%g s and the next run takes them over", err, lease_s)


def run_campaign(store: Store, executor: Executor, max_attempts: int = 3, where: str = "",
                 progress=None, slots: int | None = None, lease_s: float = LEASE_S,
                 worker: str | None = None, max_steps: int = MAX_RVE_STEPS) -> dict:
    """Run every runnable job; returns counts, failures and timings.

    Args:
        slots: jobs leased and submitted at a time (default: all runnable ones); the rest
            stay pending for this or another coordinator.
        lease_s: lease of each running job, s, renewed every lease_s / 4 while it runs.
        worker: the lease owner's id (default :func:`coordinator_id`).
        max_steps: the step budget of each RVE; a job past it fails by itself (an attempt).
    """
    t0 = time.perf_counter()
    worker = worker or coordinator_id()
    slots = slots or 1 << 30
    poll_s = min(1.0, lease_s / 4)
    released = store.release_expired()
    futures: dict[Future, tuple[str, str]] = {}
    times: list[float] = []
    submitted = superseded = 0
    beat = Heartbeat(store, worker, lease_s)
    beat.start()
    try:
        while True:
            while len(futures) < slots:  # lease what is runnable, up to the free slots
                rows = store.runnable(max_attempts, slots - len(futures))
                if not rows:
                    break
                for key, spec_json in rows:  # a row another coordinator took is skipped
                    token = store.claim(key, worker, max_attempts, lease_s)
                    if token is not None:
                        futures[executor.submit(execute, spec_json, max_steps)] = (key, token)
                        submitted += 1
            if not futures:
                if store.counts()["running"] == 0:
                    break
                time.sleep(poll_s)  # live leases of another coordinator: wait, take over
                released += store.release_expired()  # those that expire
                continue
            done, _ = wait(list(futures), timeout=poll_s, return_when=FIRST_COMPLETED)
            for future in done:
                key, token = futures.pop(future)
                try:
                    result = future.result()
                except BrokenProcessPool:
                    raise
                except Exception as err:  # noqa: BLE001 - the job's own failure
                    message = "".join(traceback.format_exception_only(err)).strip()
                    if store.mark_failed(key, message, token) and progress is not None \
                            and store.attempts(key) >= max_attempts:
                        progress(1, failed=True)
                    continue
                if not store.put_result(result, token):
                    superseded += 1
                    log.warning("job %s: the lease was taken over meanwhile; result dropped",
                                key)
                    continue
                times.append(result.wall_time["total"])
                if progress is not None:
                    progress(1, failed=False)
            if not done:
                released += store.release_expired()
    except BrokenProcessPool as err:
        for f in futures:
            f.cancel()
        _release(store, worker, lease_s)
        raise WorkerLost(f"a worker process died ({err}); nothing is lost: run the campaign "
                         "again to finish the missing jobs") from None
    except BaseException:
        for f in futures:
            f.cancel()
        _release(store, worker, lease_s)
        raise
    finally:
        beat.halt.set()
        beat.join()
    counts = store.counts()
    return {"submitted": submitted, "released_from_a_dead_run": released,
            "superseded": superseded, "counts": counts, "failures": store.failures(),
            "wall_time_s": time.perf_counter() - t0,
            "median_rve_wall_time_s": statistics.median(times) if times else None,
            "where": where, "coordinator": worker}
