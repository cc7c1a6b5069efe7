"""The coordinator: the single writer to the database. It submits the runnable jobs to an
executor, stores each result as it arrives (arrays file, then row), records failures with
their error, and retries them up to ``max_attempts``. Re-running a campaign is a no-op for
finished specs and finishes exactly the missing ones (DESIGN.md, Contracts).
"""
from __future__ import annotations

import statistics
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, Executor, wait
from concurrent.futures.process import BrokenProcessPool

from grainheat.db.store import Store

from .run import execute


class WorkerLost(RuntimeError):
    """A worker process died; its jobs are pending again and a re-run resumes."""


def run_campaign(store: Store, executor: Executor, max_attempts: int = 3, where: str = "",
                 progress=None) -> dict:
    """Run every runnable job; returns counts, failures and timings."""
    t0 = time.perf_counter()
    released = store.release_running()
    todo = store.runnable(max_attempts)
    futures = {}
    times = []

    def submit(key: str, spec_json: str) -> None:
        store.mark_running(key, where)
        futures[executor.submit(execute, spec_json)] = (key, spec_json)

    for key, spec_json in todo:
        submit(key, spec_json)
    try:
        while futures:
            done, _ = wait(list(futures), return_when=FIRST_COMPLETED)
            for future in done:
                key, spec_json = futures.pop(future)
                try:
                    result = future.result()
                except BrokenProcessPool:
                    raise
                except Exception as err:  # noqa: BLE001 - the job's own failure
                    store.mark_failed(key, "".join(traceback.format_exception_only(err)).strip())
                    if store.attempts(key) < max_attempts:
                        submit(key, spec_json)
                    elif progress is not None:
                        progress(1, failed=True)
                    continue
                store.put_result(result)
                times.append(result.wall_time["total"])
                if progress is not None:
                    progress(1, failed=False)
    except BrokenProcessPool as err:
        for f in futures:
            f.cancel()
        store.release_running()
        raise WorkerLost(f"a worker process died ({err}); nothing is lost: run the campaign "
                         "again to finish the missing jobs") from None
    counts = store.counts()
    return {"submitted": len(todo), "released_from_a_dead_run": released, "counts": counts,
            "failures": store.failures(), "wall_time_s": time.perf_counter() - t0,
            "median_rve_wall_time_s": statistics.median(times) if times else None,
            "where": where}
