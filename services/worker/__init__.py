"""RVE campaigns: ``campaign`` (``Campaign``, ``load_campaign``: specs from a grid or a file),
``coordinator.run_campaign`` (the single database writer over an executor) and ``run.execute``
(one spec in, one result out, in a worker process)."""
