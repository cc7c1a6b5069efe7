"""The RVE's HDF5 layout, as the storage layer uses it (the format lives with the RVE,
:mod:`grainheat.services.rve.h5`, so that the RVE layer can write its own files)."""
from grainheat.services.rve.h5 import read_rve_arrays, save_rve, write_rve, write_rve_file  # noqa: F401
