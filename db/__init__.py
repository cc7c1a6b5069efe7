"""The durable record (SQLite rows + HDF5 arrays): ``store.Store`` (jobs, leases, results,
models), ``schema`` (versioned migrations), ``export`` (``dataset`` with the 90° twins),
``h5``, and the shipped data in ``data/``."""
