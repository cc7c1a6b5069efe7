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
   stretch's speed is adjusted to land there in a whole number of steps. With
   ``preparation = "equal_strain_rates"`` the margins are in proportion to the box sides
   instead, so every wall's travel is too: equal strain rates, another strain path that
   leaves another stress anisotropy (the state (η, f) cannot see; :mod:`.stress`).
3. **Relax** with the walls fixed until mechanical equilibrium: kinetic/elastic energy below
   ``kinetic_ratio`` and mean |Σf| / mean normal contact force below ``unbalanced_ratio``
   (:func:`grainheat.services.rve.protocol.relax`), and (``stable_contacts``) the set of
   touching pairs unchanged over the last interval — the mean ratios hold while a few disks
   still fall off their last contact, and each such change moves the heat reference (0.5 K
   in the mean of a 300-disk box) — checked every ``relax_check_steps``, for at most
   ``max_relax_steps``; whether it converged is recorded.

The porosity reported is the nominal one of docs/method.md §3 (disk areas clipped to the measured
region, overlaps not subtracted), as everywhere else in grainheat. Coordinates: the final box
is [0, W] × [0, H] (m), the frame of the FVM grid.

The packing is stored as one HDF5 file (:func:`save_packing`, atomic) with the positions,
radii, walls, contacts, the spec, the provenance (steps, equilibrium, time step, command, wall
times) and the code version, and the mechanical state the equilibrium rests on (velocities,
spins, every contact's tangential spring, the wall springs and loads): :func:`restart` resumes
the DEM from it, so the equilibrium can be re-checked or continued instead of being rebuilt
with every spring at zero, which moves the disks (:func:`mechanical_summary` reports the wall
stresses, the coordination, the rattlers and the disks held by one contact).
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import platform
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import h5py
import numpy as np
from pydantic import Field

from ..dem.driver import DemSimulation
from ..dem.params import Material, RunSettings, SizeDistribution
from ..dem.state import Particles, Walls
from ..dem.walls import wall_distances
from .homogenize import contact_pairs, overlap_pairs
from .placement import random_placement
from .protocol import RelaxationSettings, relax, spec_key

CODE_VERSION = "validation-packing-2"  # 2: the mechanical state kept, stable contacts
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
    stable_contacts: bool = Field(True, description="equilibrium also needs the touching "
                                                    "pairs unchanged over a check interval")
    preparation: Literal["equal_speeds", "equal_strain_rates"] = Field(
        "equal_speeds", description="the strain path: equal wall speeds (equal margins; the "
                                    "5 : 1 box strained five times more vertically) or wall "
                                    "speeds in proportion to the box sides (equal strain "
                                    "rates: another stress anisotropy)")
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


class DescribedSpec(PackingSpec):
    """The box, disks and material of a packing made elsewhere (another DEM code, a CSV, an
    HDF5 file without a spec): not a recipe, a description. ``width``/``height`` are the
    box's sides (its lower-left corner is ``Packing.origin``), ``sizes`` the radii's range,
    ``material`` the reference one unless stated; the protocol's fields keep their defaults
    and mean nothing here. ``content_sha256`` (of the positions, radii and walls, m) makes
    :meth:`key` name this packing, not only its box."""

    particles: int = Field(ge=1, description="number of disks")
    content_sha256: str = Field(description="sha256 of the float64 positions, radii and "
                                            "walls (m), in that order")


def described_spec(position: np.ndarray, radius: np.ndarray, walls: np.ndarray,
                   material: Material | None = None) -> DescribedSpec:
    """The :class:`DescribedSpec` of a packing that came without one (``material``: the
    reference material of docs/method.md §1 when None)."""
    digest = hashlib.sha256()
    for a in (position, radius, walls):
        digest.update(np.ascontiguousarray(a, dtype="<f8").tobytes())
    return DescribedSpec(particles=len(radius), width=float(walls[1] - walls[0]),
                         height=float(walls[3] - walls[2]),
                         sizes=SizeDistribution(r_min=float(np.min(radius)),
                                                r_max=float(np.max(radius))),
                         material=material or Material(), content_sha256=digest.hexdigest())


@dataclass(frozen=True)
class MechanicalState:
    """What a DEM restart needs beyond the positions and radii (the leapfrog's state).

    Attributes:
        velocity: m/s, [n, 2] (at the half step). spin: rad/s, [n].
        tangential: the tangential spring of each contact of ``Packing.pairs``, N per metre of
        rod, [m] (Eq. 6). wall_tangential: N, [n, 4]. wall_load: the normal force on each
        wall (x_lo, x_hi, y_lo, y_hi), N per metre of rod, [4].
    """

    velocity: np.ndarray
    spin: np.ndarray
    tangential: np.ndarray
    wall_tangential: np.ndarray
    wall_load: np.ndarray


@dataclass
class Packing:
    """A relaxed packing in the box ``walls`` ([0, W] × [0, H] for one made here; a packing
    made elsewhere may sit anywhere: :attr:`origin`, :meth:`shifted_to_origin`).

    Attributes:
        position: centres, m, [n, 2]. radius: m, [n]. walls: (x_lo, x_hi, y_lo, y_hi), m, [4].
        pairs: disk–disk contacts (overlapping pairs), int64 [m, 2].
        spec: the spec it was made from, or for a packing made elsewhere its
        :class:`DescribedSpec` (box sides, radii, material). provenance: steps, equilibrium,
        time step, wall times, command, code version (JSON-able); ``source`` for an import.
        state: the mechanical state (None for a file written before it was kept, or made
        elsewhere).
    """

    position: np.ndarray
    radius: np.ndarray
    walls: np.ndarray
    pairs: np.ndarray
    spec: PackingSpec
    provenance: dict = field(default_factory=dict)
    state: MechanicalState | None = None

    @property
    def n(self) -> int:
        return self.radius.shape[0]

    @property
    def origin(self) -> tuple[float, float]:
        """The box's lower-left corner (x_lo, y_lo), m."""
        return float(self.walls[0]), float(self.walls[2])

    def shifted_to_origin(self) -> Packing:
        """The same packing moved so that its box is [0, W] × [0, H] (the frame of the FVM
        grid and of the validation scene's probes); itself when it is there already. The
        shift is kept in ``provenance["shifted_by_m"]`` (what was subtracted, m)."""
        x0, y0 = self.origin
        if x0 == 0.0 and y0 == 0.0:
            return self
        shift = np.array([x0, y0])
        provenance = {**self.provenance, "shifted_by_m": [x0, y0]}
        return Packing(position=self.position - shift, radius=self.radius,
                       walls=self.walls - np.repeat(shift, 2), pairs=self.pairs, spec=self.spec,
                       provenance=provenance, state=self.state)

    def wall_contacts(self) -> np.ndarray:
        """Disks overlapping each wall (x_lo, x_hi, y_lo, y_hi): centre-to-wall distance
        h < r, the contacts that conduct heat from a wall (Eq. 11), int [4]."""
        return np.sum(wall_distances(self.position, self.walls) < self.radius[:, None], axis=0)

    def box_porosity(self) -> float:
        """1 − Σ π r² / box area (disks overlapping a wall counted whole)."""
        w = self.walls
        return 1.0 - float(np.sum(np.pi * self.radius**2)) / ((w[1] - w[0]) * (w[3] - w[2]))


Progress = Callable[[str, int], None]


def margins(width: float, height: float, solid_area: float, porosity: float,
            preparation: str) -> np.ndarray:
    """Margins (d_x, d_y), m, of the box (W + 2 d_x) × (H + 2 d_y) of box porosity
    ``porosity``: equal for "equal_speeds" (the walls travel alike), in proportion to the
    sides for "equal_strain_rates" (d = α (W, H): the walls travel in proportion)."""
    if preparation == "equal_speeds":
        return np.full(2, margin_for_porosity(width, height, solid_area, porosity))
    alpha = (math.sqrt(solid_area / (1.0 - porosity) / (width * height)) - 1.0) / 2.0
    return alpha * np.array([width, height])


def _margin_record(d: np.ndarray) -> float | list[float]:
    """One number for equal margins (as the provenance always had it), else (d_x, d_y)."""
    return float(d[0]) if d[0] == d[1] else [float(d[0]), float(d[1])]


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
    d0 = margins(w, h, solid, spec.initial_porosity, spec.preparation)
    d1 = margins(w, h, solid, spec.approach_porosity, spec.preparation)
    centre = np.array([0.5 * w, 0.5 * h])
    position = random_placement(radius, w + 2 * d0[0], spec.seed, height=h + 2 * d0[1]) + centre
    walls = Walls.box(-d0[0], w + d0[0], -d0[1], h + d0[1])
    sim = DemSimulation(Particles.at_rest(position, radius, spec.material.density), walls,
                        spec.material, spec.run.model_copy(update={"thermal": False}))
    final = np.array([0.0, w, 0.0, h])
    approach_steps = _move_walls(sim, final + np.repeat(d1, 2) * np.array([-1.0, 1.0, -1.0, 1.0]),
                                 spec.approach_speed, progress, "approach")
    t1 = time.perf_counter()
    compression_steps = _move_walls(sim, final, spec.wall_speed, progress, "compress")
    t2 = time.perf_counter()
    relax_steps, converged, kinetic, unbalanced = relax(
        sim, spec, stable_contacts=spec.stable_contacts, progress=None if progress is None else
        (lambda phase, k, _eta: progress("relax", k)))
    t3 = time.perf_counter()
    pairs, _ = sim.contacts()
    provenance = {
        "key": spec.key(), "code_version": CODE_VERSION,
        "steps": {"approach": approach_steps, "compression": compression_steps,
                  "relaxation": relax_steps},
        "time_step_s": sim.dt, "critical_time_step_s": sim.critical_time_step,
        "initial_margin_m": _margin_record(d0), "approach_margin_m": _margin_record(d1),
        "equilibrium": {"converged": bool(converged), "kinetic_ratio": kinetic,
                        "unbalanced_ratio": unbalanced,
                        "criterion": f"kinetic/elastic < {spec.kinetic_ratio} and mean |Σf| / "
                                     f"mean normal force < {spec.unbalanced_ratio}"
                                     + (f" and the touching pairs unchanged over "
                                        f"{spec.relax_check_steps} steps"
                                        if spec.stable_contacts else "")},
        "max_overlap_fraction": _max_overlap_fraction(sim.particles.position, radius, pairs),
        "wall_time_s": {"approach": t1 - t0, "compression": t2 - t1, "relaxation": t3 - t2,
                        "total": t3 - t0},
        "command": command or "", "python": platform.python_version(),
        "machine": platform.machine(), "created": time.strftime("%Y-%m-%dT%H:%M:%SZ",
                                                                time.gmtime()),
    }
    packing = packing_of(sim, spec, provenance)
    provenance["mechanics"] = mechanical_summary(packing)
    return packing


def packing_of(sim: DemSimulation, spec: PackingSpec, provenance: dict | None = None) -> Packing:
    """The packing of a run's current state, with the mechanical state a restart needs."""
    pairs, tangential = sim.contacts()
    q = sim.particles
    state = MechanicalState(velocity=q.velocity.copy(), spin=q.spin.copy(),
                            tangential=tangential.copy(),
                            wall_tangential=sim.lists.wall_ft.copy(),
                            wall_load=sim.wall_load.copy())
    return Packing(position=q.position.copy(), radius=q.radius.copy(),
                   walls=sim.walls.position.copy(), pairs=pairs, spec=spec,
                   provenance=provenance if provenance is not None else {}, state=state)


def restart(packing: Packing) -> DemSimulation:
    """The DEM run of ``packing`` resumed from its saved state (walls fixed): positions,
    half-step velocities, spins and every tangential spring as they were, so stepping it
    continues the run that made the packing. A packing without a state is refused."""
    if packing.state is None:
        raise ValueError("this packing file keeps no mechanical state (it was written before "
                         "grainheat kept one): remake it with 'grainheat validate "
                         "--regenerate' to restart it")
    spec, state = packing.spec, packing.state
    particles = Particles.at_rest(packing.position, packing.radius, spec.material.density)
    particles.velocity[:] = state.velocity
    particles.spin[:] = state.spin
    sim = DemSimulation(particles, Walls.box(*packing.walls), spec.material,
                        spec.run.model_copy(update={"thermal": False}))
    found = sim.restore_contact_history(packing.pairs, state.tangential,
                                        state.wall_tangential)
    if found != len(packing.pairs):
        raise ValueError(f"{len(packing.pairs) - found} saved contacts are not neighbours of "
                         "the saved positions: the state is damaged")
    return sim


def mechanical_summary(packing: Packing) -> dict:
    """The state the equilibrium rests on: wall stresses σ = load / wall length (Pa, per
    metre of rod) and their ratio σyy/σxx, the mean coordination (contacts per disk, disk
    and wall contacts, over all disks and over the disks that touch anything), the rattlers
    (no contact) and the disks held by a single contact (which cannot carry load in
    equilibrium)."""
    n = packing.n
    w = packing.walls
    x, r = packing.position, packing.radius
    gaps = np.column_stack([x[:, 0] - w[0], w[1] - x[:, 0], x[:, 1] - w[2], w[3] - x[:, 1]])
    wall_contacts = np.sum(gaps < r[:, None], axis=1)
    per_disk = np.bincount(packing.pairs.ravel(), minlength=n) + wall_contacts
    touching = per_disk > 0
    out: dict = {
        "coordination": float(per_disk.mean()),
        "coordination_of_touching_disks": float(per_disk[touching].mean()) if touching.any()
        else 0.0,
        "rattlers": int(np.count_nonzero(~touching)),
        "single_contact_disks": int(np.count_nonzero(per_disk == 1)),
    }
    if packing.state is not None:
        load = packing.state.wall_load
        sigma_xx = 0.5 * (load[0] + load[1]) / (w[3] - w[2])
        sigma_yy = 0.5 * (load[2] + load[3]) / (w[1] - w[0])
        out.update(wall_stress_xx_pa=float(sigma_xx), wall_stress_yy_pa=float(sigma_yy),
                   wall_stress_ratio_yy_xx=float(sigma_yy / sigma_xx) if sigma_xx > 0
                   else None)
    return out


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
        contacts/pairs [m, 2]   contacts/tangential [m] N
        state/velocity [n, 2] m/s   state/spin [n] rad/s   state/wall_tangential [n, 4] N
        state/wall_load [4] N  (forces per metre of rod; every dataset has a ``units`` attr)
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
        arrays = {"position": (packing.position, "m"), "radius": (packing.radius, "m"),
                  "walls": (packing.walls, "m"), "contacts/pairs": (packing.pairs, "1")}
        if packing.state is not None:
            st = packing.state
            arrays.update({"contacts/tangential": (st.tangential, "N/m"),
                           "state/velocity": (st.velocity, "m/s"),
                           "state/spin": (st.spin, "rad/s"),
                           "state/wall_tangential": (st.wall_tangential, "N/m"),
                           "state/wall_load": (st.wall_load, "N/m")})
        for name, (data, units) in arrays.items():
            dataset = f.create_dataset(name, data=data, **(gz if np.size(data) > 4 else {}))
            dataset.attrs["units"] = units
    os.replace(partial, path)
    return path


def load_packing(path: Path, material: Material | None = None) -> Packing:
    """Read a packing written by :func:`save_packing`; a missing, foreign or damaged file is
    a :class:`ValueError` that names it. The contacts are checked against the positions.

    Only the format attribute, ``position``, ``radius`` and ``walls`` are required: a file
    written by other code without a ``spec`` gets a :class:`DescribedSpec` (``material``, else
    the reference material), without ``provenance`` an empty one, without
    ``contacts/pairs`` the overlapping pairs. ``material`` replaces a stored spec's."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"no packing file at {path} (remake it with 'grainheat validate "
                         "--regenerate')")
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("format") != FORMAT:
                raise ValueError(f"{path} is not a validation packing (format "
                                 f"{f.attrs.get('format')!r}, expected {FORMAT!r})")
            spec_json = f.attrs.get("spec")
            provenance = json.loads(f.attrs.get("provenance", "{}"))
            position, radius = f["position"][()], f["radius"][()]
            walls = f["walls"][()]
            pairs = f["contacts/pairs"][()] if "contacts/pairs" in f else None
            state = MechanicalState(
                velocity=f["state/velocity"][()], spin=f["state/spin"][()],
                tangential=f["contacts/tangential"][()],
                wall_tangential=f["state/wall_tangential"][()],
                wall_load=f["state/wall_load"][()]) if "state" in f else None
    except (OSError, KeyError) as err:
        raise ValueError(f"cannot read the packing {path}: {err}") from None
    n = radius.shape[0] if radius.ndim == 1 else -1
    if pairs is None and position.shape == (n, 2):
        pairs = overlap_pairs(position, radius)
        provenance.setdefault("contacts", "found from the overlaps (the file stores none)")
    pairs = np.zeros((0, 2), np.int64) if pairs is None else pairs
    if position.shape != (n, 2) or walls.shape != (4,) or pairs.ndim != 2 or (
            len(pairs) and (pairs.min() < 0 or pairs.max() >= n)):
        raise ValueError(f"{path}: inconsistent array shapes (position {position.shape}, "
                         f"radius {radius.shape}, walls {walls.shape}, pairs {pairs.shape})")
    if not (np.all(np.isfinite(position)) and np.all(radius > 0)):
        raise ValueError(f"{path}: positions must be finite and radii > 0")
    if len(contact_pairs(position, radius, pairs)) != len(pairs):
        raise ValueError(f"{path}: some stored contacts do not overlap: the file is damaged")
    if state is not None and (state.velocity.shape != (n, 2) or state.spin.shape != (n,)
                              or state.tangential.shape != (len(pairs),)
                              or state.wall_tangential.shape != (n, 4)
                              or state.wall_load.shape != (4,)):
        raise ValueError(f"{path}: the mechanical state's shapes do not match the disks and "
                         "contacts: the file is damaged")
    if spec_json is None:
        spec: PackingSpec = described_spec(position, radius, walls, material)
    else:
        try:
            data = json.loads(spec_json)
            spec = (DescribedSpec if "content_sha256" in data else PackingSpec).model_validate(
                data)
        except ValueError as err:  # JSON or pydantic
            raise ValueError(f"{path}: its spec attribute is not a packing spec: "
                             f"{str(err).splitlines()[0]}") from None
        if material is not None:
            spec = spec.model_copy(update={"material": material})
    return Packing(position=position, radius=radius, walls=walls, pairs=pairs, spec=spec,
                   provenance=provenance, state=state)


def command_line() -> str:
    """How this process was started, for the provenance."""
    return " ".join(["grainheat", *sys.argv[1:]]) if sys.argv else ""
