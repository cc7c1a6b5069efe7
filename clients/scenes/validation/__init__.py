"""The validation scene (docs/method.md §6 and docs/validation.md): a 13 500-disk DEM reference
box heated from below, against the FVM fed the box's 10 × 2 sub-region microstructure with
directly homogenized K ("without ML") and with K from the inference service ("with ML").

Modules: :mod:`.packing` (the reference packing and its HDF5 file), :mod:`.heat` (the DEM heat
solution on the frozen contact network), :mod:`.sampling` (DEM disks onto the FVM grid: probes,
profiles, maps), :mod:`.scene` (the whole comparison), :mod:`.report` (figures and
docs/validation.md), :mod:`.cli` (``grainheat validate``).
"""
