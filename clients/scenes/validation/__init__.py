"""The validation scene (method §6, docs/validation.md): a 13 500-disk DEM reference box heated
from below, against the FVM fed its 10 × 2 sub-region microstructure with directly homogenized
K ("without ML") and with K from the inference service ("with ML"). ``scene``
(``ValidationSettings``, ``run_validation`` and its stages), ``sampling`` (DEM disks onto the
FVM grid), ``report`` (figures and docs/validation.md), ``cli`` (``grainheat validate``). The
packing and its heating are the RVE layer's (``services.rve.packing``, ``services.rve.heating``)."""
