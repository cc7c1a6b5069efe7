"""Where RVE jobs run: an executor, local processes by default or a Dask cluster (a leaf
module: the worker's campaigns and the RVE representativeness study share it).

Both are ``concurrent.futures.Executor`` (Dask through ``Client.get_executor()``), so the
coordinator has one code path (STYLE.md practice 9). Each local process runs one job at a
time on one thread (numba and BLAS threads set to 1).
"""
from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from multiprocessing import get_context


def single_thread() -> None:
    """Process initializer: one thread for numba, OpenMP and BLAS."""
    for var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                "MKL_NUM_THREADS"):
        os.environ[var] = "1"


@contextmanager
def make_executor(workers: int | None = None, scheduler: str | None = None):
    """Yield (executor, description). ``scheduler``: a Dask address such as tcp://host:8786,
    or "local" for an in-process ``distributed.LocalCluster`` of ``workers`` processes."""
    workers = workers or os.cpu_count() or 1
    if scheduler is None:
        with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"),
                                 initializer=single_thread) as pool:
            yield pool, f"{workers} local processes"
        return
    from distributed import Client, LocalCluster  # noqa: PLC0415 (the cluster extra)

    if scheduler == "local":
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                          host="127.0.0.1", dashboard_address=None) as cluster, \
                Client(cluster) as client:
            yield client.get_executor(pure=False), f"dask LocalCluster of {workers} workers"
        return
    with Client(scheduler, timeout=30) as client:
        n = len(client.scheduler_info().get("workers", {}))
        yield client.get_executor(pure=False), f"dask cluster at {scheduler} ({n} workers)"

