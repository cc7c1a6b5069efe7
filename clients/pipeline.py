"""grainheat from Python: the pipeline of the command line as a few functions.

    from grainheat.clients import pipeline as gh

    packing = gh.read_packing("bed.csv")                 # any packing, lengths in metres
    maps = gh.homogenize(packing, grid=(10, 2))          # η, F, K̃ per rectangle of its box
    files = gh.write_subregions("out", packing, maps)    # subregions.npz, .csv, scene.toml
    scene = gh.load_scene(files["scene"])                # or gh.scene({...}) from a dict
    result = gh.run_scene(scene, base="out")             # probes, means, the K used
    rve = gh.run_rve(particles=500, porosity=0.13)       # a new RVE by DEM, its η, F, K̃
    with gh.service() as url, gh.client(url) as c:       # the surrogate behind HTTP
        answer = c.conductivity(porosity, f, k)          # .conductivity: K [n, 3], W/(m·K)

Units are SI throughout: lengths in m, conductivities in W/(m·K), temperatures in K, times
in s. K̃ = K/k is the dimensionless conductivity (Eq. 17 of the method, docs/method.md §3), k
the particles' own conductivity. Arrays of a sub-region map are [rows, columns], row 0 at the
bottom, column 0 at the left. docs/tutorial.md walks through all of it; docs/formats.md
describes the files. The command line (``grainheat --help``) calls the same functions.

Each function is a thin shell over the library module named in its docstring; the objects it
returns are those of the library (documented there).
"""
from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from grainheat.clients.fvm.scene import Scene, SceneError
from grainheat.clients.fvm.scene import load_scene as _load_scene
from grainheat.clients.fvm.simulation import run_scene as _run_scene
from grainheat.services.dem.params import Material, SizeDistribution
from grainheat.services.rve.importers import FORMATS, PackingFileError
from grainheat.services.rve.importers import read_packing as _read_packing
from grainheat.services.rve.packing import Packing
from grainheat.services.rve.packing_maps import packing_maps, write_maps
from grainheat.services.rve.protocol import ProtocolSettings, RveResult, RveSpec
from grainheat.services.rve.protocol import run_rve as _run_rve
from grainheat.services.rve.subregions import SubregionMaps

if TYPE_CHECKING:  # the serve extra (httpx): imported when a function needs it
    from grainheat.clients.api.client import ConductivityClient

__all__ = ["FORMATS", "Material", "Packing", "PackingFileError", "ProtocolSettings",
           "RveResult", "RveSpec", "Scene", "SceneError", "SizeDistribution", "SubregionMaps",
           "client", "homogenize", "load_scene", "read_packing", "run_rve", "run_scene",
           "scene", "service", "write_subregions"]


def read_packing(path: str | Path, format: str = "auto", units: str | None = None,
                 box: Sequence[float] | None = None, material: Material | None = None,
                 frame: int = -1) -> Packing:
    """A 2-D packing of disks from a file (``grainheat homogenize PACKING``'s reader).

    Args:
        path: our HDF5, a LAMMPS data or dump file, a LIGGGHTS dump or a CSV with columns
            x, y, r (docs/formats.md, Packings).
        format: one of :data:`FORMATS`; ``"auto"`` tells them apart by their first bytes.
        units: the file's length unit (``"mm"``, ``"cgs"``, a LAMMPS style, ...); None: what
            the file states, else metres.
        box: the walls (x0, x1, y0, y1) in the file's unit, instead of the file's box (a
            CSV without one gets the disks' bounding box).
        material: the particles' material; None: an HDF5 file's own, else the reference
            material (k = 100 W/(m·K), E = 600 MPa, ρs = 2650 kg/m³, cp = 100 J/(kg·K)).
        frame: a dump's snapshot (-1: the last).

    Returns:
        The :class:`Packing`: ``position`` [n, 2] m, ``radius`` [n] m, ``walls`` [4] m
        (x_lo, x_hi, y_lo, y_hi; any origin), ``pairs`` [m, 2] (the overlapping disks),
        ``spec.material``. A malformed file raises :class:`PackingFileError` naming the line.
    """
    return _read_packing(Path(path), format, units, box, material, frame)


def homogenize(packing: Packing, grid: tuple[int, int] = (10, 2),
               stress: bool = False) -> SubregionMaps:
    """η, Oda's fabric F and K̃ = K/k (Eq. 17) in each rectangle of an nx × ny grid over the
    packing's box, by the validation scene's rules (docs/method.md §6).

    Args:
        packing: from :func:`read_packing` (or a packing of the project's own).
        grid: (nx, ny), rectangles across and up.
        stress: also the Love–Weber stress from the material's Young's modulus (meaningful
            only where the material is known, not the reference default).

    Returns:
        :class:`SubregionMaps`, arrays [ny, nx]: ``porosity`` (η), ``fabric`` [ny, nx, 3]
        (Fxx, Fyy, Fxy), ``scalar_fabric`` (f = Fxx − Fyy), ``conductivity`` [ny, nx, 3]
        (K̃xx, K̃yy, K̃xy; K in W/(m·K) is ``packing.spec.material.conductivity`` times it),
        ``contacts`` per rectangle, ``x_edges`` [nx + 1] and ``y_edges`` [ny + 1] in m,
        ``stress`` [ny, nx, 3] in Pa or None. A rectangle without contacts has NaN fabric.
    """
    nx, ny = grid
    if nx < 1 or ny < 1:
        raise ValueError(f"grid: nx and ny must be >= 1, got {nx} {ny}")
    return packing_maps(packing, nx, ny, stress=stress)


def write_subregions(out: str | Path, packing: Packing, maps: SubregionMaps) -> dict[str, str]:
    """Write the maps as ``grainheat homogenize --out`` does: ``subregions.npz`` (an FVM
    ``kind = "file"`` microstructure and ``provider = "field"`` conductivity),
    ``subregions.csv`` and a runnable ``scene.toml`` over the box, one FVM cell per
    rectangle (docs/formats.md). Returns {what: path}, with ``"scene"`` among them."""
    return write_maps(Path(out), packing, maps)


def run_rve(particles: int = 500, porosity: float = 0.13, ratio: float = 1.0, seed: int = 1,
            material: Material | None = None, **protocol: Any) -> RveResult:
    """Make one RVE by DEM (``grainheat rve``; docs/method.md §3): place ``particles`` disks,
    compress until the porosity in the hull of the considered contacts reaches ``porosity``
    (``ratio`` = horizontal/vertical wall speed: 1 isotropic, 0 horizontal only), relax,
    homogenize. ``protocol``: fields of :class:`ProtocolSettings` (``wall_speed`` in m/s,
    ...). The same arguments and seed give the same RVE.

    Returns:
        :class:`RveResult`: ``position`` [n, 2] m, ``radius`` [n] m, ``walls`` [4] m,
        ``homogenized`` (``porosity``, ``fabric`` [2, 2], ``conductivity`` K̃ [2, 2],
        ``scalar_fabric``), ``summary()`` (what ``grainheat rve --json`` prints).
    """
    fields: dict[str, Any] = {"particles": particles, "porosity": porosity, "ratio": ratio,
                              "seed": seed, "protocol": ProtocolSettings(**protocol)}
    if material is not None:
        fields["material"] = material
    return _run_rve(RveSpec(**fields))


def scene(data: dict) -> Scene:
    """A scene from a dict of the scene file's tables (docs/formats.md, Scenes), validated:
    ``Scene.model_validate``. A wrong key or value raises pydantic's ``ValidationError``
    naming the field."""
    return Scene.model_validate(data)


def load_scene(path: str | Path) -> Scene:
    """A scene file (TOML, docs/formats.md), validated; paths in it are relative to its
    folder (pass that folder as ``base`` to :func:`run_scene`). Errors: :class:`SceneError`."""
    return _load_scene(Path(path))[0]


def run_scene(scene: Scene, base: str | Path = ".", out: str | Path | None = None,
              keep_arrays: bool = False) -> dict:
    """Run a macroscale FVM scene (``grainheat fvm run``).

    Args:
        scene: from :func:`scene` or :func:`load_scene`.
        base: the folder that the scene's relative paths (npz maps, models) start from.
        out: a folder for series.csv, profiles.json, maps (PNG) and the VTK series
            (``temperature_<t>s.vtu`` and ``temperature.pvd``); None writes nothing.
        keep_arrays: also ``result["arrays"]``: ``times`` (s), ``mean`` (K) and ``probes``
            ({name: K}) at every step, ``snapshots`` ({output time: T per cell, K}).

    Returns:
        What ``grainheat fvm run --json`` prints: ``probes_k`` ({probe: {time: K}}),
        ``mean_temperature_k`` ({time: K}), ``conductivity_w_per_m_k`` (min, mean, max of
        the cells' Kxx, Kyy, Kxy), ``steps``, ``coupling``, ``solver``, ``warnings``.
    """
    return _run_scene(scene, Path(base), Path(out) if out is not None else None,
                      keep_arrays=keep_arrays)


@contextmanager
def service(model: str | Path | None = None, *flags: str) -> Iterator[str]:
    """The inference service (``grainheat serve``) on a free port of 127.0.0.1 for the
    ``with`` block; yields its base URL once it is ready and stops it after. ``model``: the
    .onnx (default: the shipped surrogate of the method, (η, f) → K̃); ``flags``: more
    ``serve`` flags. Needs the serve extra (``pip install 'grainheat[serve]'``)."""
    from grainheat.services.inference.launch import (  # noqa: PLC0415 (the serve extra)
        start_service,
        stop_service,
    )
    from grainheat.services.inference.registry import (  # noqa: PLC0415 (the serve extra)
        default_model_path,
    )

    proc, url = start_service(Path(model) if model else default_model_path(), *flags)
    try:
        yield url
    finally:
        stop_service(proc)


def client(url: str, token: str | None = None, timeout: float = 30.0) -> ConductivityClient:
    """A typed client of the service at ``url`` (a context manager; ``token``: the API
    token, if the service has one). ``client(url).conductivity(porosity, fabric, k)`` takes
    η [n], f [n] (or (Fxx, Fyy, Fxy) [n, 3]) and the particles' k (W/(m·K), scalar or [n]),
    and answers ``.conductivity`` [n, 3] (Kxx, Kyy, Kxy in W/(m·K)) and ``.inside`` [n]
    (inside the model's validity region; docs/inference.md)."""
    from grainheat.clients.api.client import (  # noqa: PLC0415 (the serve extra: httpx)
        ConductivityClient,
    )

    return ConductivityClient(url, token=token, timeout=timeout)
