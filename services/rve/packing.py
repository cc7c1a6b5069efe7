"""The reference packing of the validation scene (docs/method.md §6): disks of the docs/method.md §1
material compressed by four flat frictionless walls into a W × H box, then relaxed.

Protocol (every number a field of :class:`PackingSpec`):

1. **Place** the disks at random without overlap (seeded) in a box that has a margin d₀ on
   every side of the final W × H box, d₀ chosen so that the box porosity is
   ``initial_porosity`` (55 %).
2. **Compress** with all four walls moving inward at the *same* speed — the isotropic
   compression (equal wall speeds) of docs/method.md §3 — so the walls reach the final box
   together. In a 5 : 1 box equal speeds mean a vertical strain five times the horizontal
   one, and while the disks are loose the lateral walls compact only the material next to
   them: the packing comes out denser, with more vertically oriented contacts (f < 0), near
   the lateral walls, and looser and more isotropic in the middle. The walls move at
   ``approach_speed`` while the box porosity is above ``approach_porosity`` (the disks are
   far from jamming, which is near 20 % box porosity for this material) and at
   ``wall_speed`` from there to the final box. They stop exactly on the final box: the last
   stretch's speed is adjusted to land there in a whole number of steps.
3. **Relax** with the walls fixed until mechanical equilibrium: kinetic/elastic energy below
   ``kinetic_ratio`` and mean |Σf| / mean normal contact force below ``unbalanced_ratio``
   (:func:`grainheat.services.rve.protocol.relax`), checked every ``relax_check_steps``, for
   at most ``max_relax_steps``; whether it converged is recorded.

The porosity reported is the nominal one of docs/method.md §3 (disk areas clipped to the measured
region, overlaps not subtracted), as everywhere else in grainheat. Coordinates: the final box
is [0, W] × [0, H] (m), the frame of the FVM grid.

The packing is stored as one HDF5 file (:func:`save_packing`, atomic) with the positions,
radii, walls, contacts, the spec, the provenance (steps, equilibrium, time step, command, wall
times) and the code version.
"""
from __future__ import annotations

import json
import math
import os
import platform
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np
from pydantic import Field

from ..dem.driver import DemSimulation
from ..dem.params import Material, RunSettings, SizeDistribution
from ..dem.state import Particles, Walls
from .homogenize import contact_pairs
from .placement import random_placement
from .protocol import RelaxationSettings, relax, spec_key

CODE_VERSION = "validation-packing-1"
FORMAT = "grainheat-validation-packing-1"


class PackingSpec(RelaxationSettings):
    """Everything that determines the reference packing (docs/method.md §6; defaults: the
    paper's); the relaxation's criterion and budget are the RVE protocol's fields."""

    particles: int = Field(13_500, ge=10, le=200_000, description="number of disks")
    width: float = Field(2.5384, gt=0, description="final box width W, m")
    height: float = Field(0.5077, gt=0, description="final box height H, m")
    seed: int = Field(1, ge=0, description="seed of the radii and of the layout")
    initial_porosity: float = Field(0.55, gt=0.3, lt=0.9,
                                    description="box porosity of the random layout")
    approach_porosity: float = Field(
        0.25, gt=0, lt=0.9,
        description="box porosity down to which the walls move at approach_speed")
    approach_speed: float = Field(0.25, gt=0, le=5.0,
                                  description="wall speed while the disks are loose, m/s")
    wall_speed: float = Field(0.02, gt=0, le=5.0,
                              description="wall speed from approach_porosity to the final "
                                          "box, m/s (docs/method.md §3: the mean radius per "
                                          "second, 0.005)")
    material: Material = Material()
    sizes: SizeDistribution = SizeDistribution()
    run: RunSettings = RunSettings()

    def key(self) -> str:
        """sha256 of the canonical spec and the code version."""
        return spec_key(self, CODE_VERSION)

    @property
    def box(self) -> tuple[float, float, float, float]:
        """The final box (x_lo, x_hi, y_lo, y_hi), m."""
        return (0.0, self.width, 0.0, self.height)


@dataclass
class Packing:
    """A relaxed packing in the box [0, W] × [0, H].

    Attributes:
        position: centres, m, [n, 2]. radius: m, [n]. walls: (x_lo, x_hi, y_lo, y_hi), m, [4].
        pairs: disk–disk contacts (overlapping pairs), int64 [m, 2].
        spec: the spec it was made from. provenance: steps, equilibrium, time step, wall
        times, command, code version (JSON-able).
    """

    position: np.ndarray
    radius: np.ndarray
    walls: np.ndarray
    pairs: np.ndarray
    spec: PackingSpec
    provenance: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return self.radius.shape[0]

    def box_porosity(self) -> float:
        """1 − Σ π r² / box area (disks overlapping a wall counted whole)."""
        w = self.walls
        return 1.0 - float(np.sum(np.pi * self.radius**2)) / ((w[1] - w[0]) * (w[3] - w[2]))


Progress = Callable[[str, int], None]


def margin_for_porosity(width: float, height: float, solid_area: float,
                        porosity: float) -> float:
    """Margin d (m) such that the box (W + 2d) × (H + 2d) has box porosity ``porosity``."""
    area = solid_area / (1.0 - porosity)
    # (W + 2d)(H + 2d) = area  ->  4 d² + 2 (W + H) d + W H − area = 0
    b, c = 2.0 * (width + height), width * height - area
    return (-b + math.sqrt(b * b - 16.0 * c)) / 8.0


def _move_walls(sim: DemSimulation, target: np.ndarray, speed: float,
                progress: Progress | None, phase: str) -> int:
    """Move the walls to ``target`` (m, [4]) with the largest travel at ``speed`` (m/s),
    landing exactly on it in a whole number of steps; returns the steps."""
    walls = sim.walls
    travel = target - walls.position
    steps = max(1, int(math.ceil(float(np.max(np.abs(travel))) / speed / sim.dt)))
    walls.velocity[:] = travel / (steps * sim.dt)
    report = sim.run(steps, progress=None if progress is None else
                     (lambda k: progress(phase, k)))
    walls.velocity[:] = 0.0
    walls.position[:] = target
    return report.steps


def make_packing(spec: PackingSpec, progress: Progress | None = None,
                 command: str | None = None) -> Packing:
    """Place, compress and relax (module docstring); mechanics only, no heat."""
    if spec.approach_porosity >= spec.initial_porosity:
        raise ValueError(f"PackingSpec.approach_porosity ({spec.approach_porosity}) must be "
                         f"below initial_porosity ({spec.initial_porosity})")
    t0 = time.perf_counter()
    radius = spec.sizes.sample(spec.particles, np.random.default_rng(spec.seed))
    solid = float(np.sum(np.pi * radius**2))
    final_porosity = 1.0 - solid / (spec.width * spec.height)
    if not 0.0 < final_porosity < spec.approach_porosity:
        raise ValueError(
            f"{spec.particles} disks give a final box porosity of {final_porosity:.4f} in "
            f"{spec.width} m × {spec.height} m; it must lie in (0, approach_porosity = "
            f"{spec.approach_porosity}): change particles, width or height")
    w, h = spec.width, spec.height
    d0 = margin_for_porosity(w, h, solid, spec.initial_porosity)
    d1 = margin_for_porosity(w, h, solid, spec.approach_porosity)
    centre = np.array([0.5 * w, 0.5 * h])
    position = random_placement(radius, w + 2 * d0, spec.seed, height=h + 2 * d0) + centre
    walls = Walls.box(-d0, w + d0, -d0, h + d0)
    sim = DemSimulation(Particles.at_rest(position, radius, spec.material.density), walls,
                        spec.material, spec.run.model_copy(update={"thermal": False}))
    final = np.array([0.0, w, 0.0, h])
    approach_steps = _move_walls(sim, final + d1 * np.array([-1.0, 1.0, -1.0, 1.0]),
                                 spec.approach_speed, progress, "approach")
    t1 = time.perf_counter()
    compression_steps = _move_walls(sim, final, spec.wall_speed, progress, "compress")
    t2 = time.perf_counter()
    relax_steps, converged, kinetic, unbalanced = relax(
        sim, spec, None if progress is None else
        (lambda phase, k, _eta: progress("relax", k)))
    t3 = time.perf_counter()
    pairs, _ = sim.contacts()
    provenance = {
        "key": spec.key(), "code_version": CODE_VERSION,
        "steps": {"approach": approach_steps, "compression": compression_steps,
                  "relaxation": relax_steps},
        "time_step_s": sim.dt, "critical_time_step_s": sim.critical_time_step,
        "initial_margin_m": d0, "approach_margin_m": d1,
        "equilibrium": {"converged": bool(converged), "kinetic_ratio": kinetic,
                        "unbalanced_ratio": unbalanced,
                        "criterion": f"kinetic/elastic < {spec.kinetic_ratio} and mean |Σf| / "
                                     f"mean normal force < {spec.unbalanced_ratio}"},
        "max_overlap_fraction": _max_overlap_fraction(sim.particles.position, radius, pairs),
        "wall_time_s": {"approach": t1 - t0, "compression": t2 - t1, "relaxation": t3 - t2,
                        "total": t3 - t0},
        "command": command or "", "python": platform.python_version(),
        "machine": platform.machine(), "created": time.strftime("%Y-%m-%dT%H:%M:%SZ",
                                                                time.gmtime()),
    }
    return Packing(position=sim.particles.position.copy(), radius=radius.copy(),
                   walls=sim.walls.position.copy(), pairs=pairs, spec=spec,
                   provenance=provenance)


def _max_overlap_fraction(x: np.ndarray, radius: np.ndarray, pairs: np.ndarray) -> float:
    """Largest disk–disk overlap as a fraction of the smaller radius."""
    if len(pairs) == 0:
        return 0.0
    i, j = pairs[:, 0], pairs[:, 1]
    overlap = radius[i] + radius[j] - np.hypot(*(x[j] - x[i]).T)
    return float(np.max(overlap / np.minimum(radius[i], radius[j])))


# ------------------------------------------------------------------------------ files

def save_packing(packing: Packing, path: Path) -> Path:
    """Write ``packing`` as one HDF5 file, atomically (temporary name, then rename)::

        /  attrs: format, key, spec (JSON), provenance (JSON)
        position [n, 2] m   radius [n] m   walls [4] m (x_lo, x_hi, y_lo, y_hi)
        contacts/pairs [m, 2]
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.name}.{os.getpid()}.partial")
    gz = {"compression": "gzip", "compression_opts": 4, "shuffle": True}
    with h5py.File(partial, "w") as f:
        f.attrs["format"] = FORMAT
        f.attrs["key"] = packing.spec.key()
        f.attrs["spec"] = packing.spec.model_dump_json()
        f.attrs["provenance"] = json.dumps(packing.provenance, default=float)
        f.create_dataset("position", data=packing.position, **gz)
        f.create_dataset("radius", data=packing.radius, **gz)
        f.create_dataset("walls", data=packing.walls)
        f.create_group("contacts").create_dataset("pairs", data=packing.pairs, **gz)
    os.replace(partial, path)
    return path


def load_packing(path: Path) -> Packing:
    """Read a packing written by :func:`save_packing`; a missing, foreign or damaged file is
    a :class:`ValueError` that names it. The contacts are checked against the positions."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"no packing file at {path} (remake it with 'grainheat validate "
                         "--regenerate')")
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("format") != FORMAT:
                raise ValueError(f"{path} is not a validation packing (format "
                                 f"{f.attrs.get('format')!r}, expected {FORMAT!r})")
            spec = PackingSpec.model_validate_json(f.attrs["spec"])
            provenance = json.loads(f.attrs["provenance"])
            position, radius = f["position"][()], f["radius"][()]
            walls, pairs = f["walls"][()], f["contacts/pairs"][()]
    except (OSError, KeyError) as err:
        raise ValueError(f"cannot read the packing {path}: {err}") from None
    n = radius.shape[0]
    if position.shape != (n, 2) or walls.shape != (4,) or pairs.ndim != 2 or (
            len(pairs) and (pairs.min() < 0 or pairs.max() >= n)):
        raise ValueError(f"{path}: inconsistent array shapes (position {position.shape}, "
                         f"radius {radius.shape}, walls {walls.shape}, pairs {pairs.shape})")
    if not (np.all(np.isfinite(position)) and np.all(radius > 0)):
        raise ValueError(f"{path}: positions must be finite and radii > 0")
    if len(contact_pairs(position, radius, pairs)) != len(pairs):
        raise ValueError(f"{path}: some stored contacts do not overlap: the file is damaged")
    return Packing(position=position, radius=radius, walls=walls, pairs=pairs, spec=spec,
                   provenance=provenance)


def command_line() -> str:
    """How this process was started, for the provenance."""
    return " ".join(["grainheat", *sys.argv[1:]]) if sys.argv else ""
