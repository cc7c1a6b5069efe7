"""The numba DEM engine (method §2), arrays in and arrays out: ``driver.DemSimulation`` (the
loop, chunks and guards), ``params`` (``Material``, ``SizeDistribution``, ``RunSettings``),
``state`` (``Particles``, ``Walls``), ``thermal`` (Eq. 10–11: ``contact_graph``,
``FrozenNetwork``), and the kernels ``contact_laws``, ``forces``, ``walls``, ``neighbors``,
``integrate``. No files, no HTTP, no database."""
