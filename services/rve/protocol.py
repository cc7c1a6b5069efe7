"""The RVE generation protocol of docs/method.md §3: place, compress to a hull porosity, relax,
homogenize. No heat is integrated anywhere (Eq. 17 is geometric).

Compression stop. The walls move until the porosity η in the hull of the considered contacts
(:mod:`.hull`) reaches the target. η is evaluated between chunks of steps, not every step:
the stop test is armed once ``arm_fraction`` of the disks are in considered contacts (before
that a handful of contacts can span a hull of tiny porosity, docs/method.md §3 step 3); then the
next check is placed by extrapolating the measured rate dη/dstep, aiming at the target, and
never more than ``max_check_steps`` ahead. The walls stop at the first check with
η ≤ target + ``porosity_tolerance``; as the extrapolated approach lands short of the target and
one step changes η by ~10⁻⁶, the stop lies within the tolerance (tested); a check that finds
η already below target − tolerance (a target too close to jamming for the arming rule) is an
error, never a silent miss.

Fast approach (the default; ``approach_speed = None`` is the method's protocol). While the
packing is loose no disk carries a load, so the walls may move faster: at ``approach_speed``
(0.05 m/s, 10× the method's) until the box porosity reaches max(``approach_porosity``,
target + :data:`APPROACH_MARGIN`), well above jamming (the compression stops at a box
porosity of about target + 0.01); then every disk is brought to rest (``approach_quench``:
without it, the disks the fast walls set moving keep the packing stirred and K̃ came out
1–38 % low) and the walls go on at the method's speed. For η = 0.10, 0.13, 0.18 and 10 seeds
each, the means of (K̃xx + K̃yy)/2 and f agree within 2 standard errors and their spreads
within the 95 % F bounds (BENCHMARKS.md, ``benchmarks/rve_fast_approach.py``).

Relaxation. Walls fixed, the run continues until the packing is in mechanical equilibrium:
the kinetic energy (translation + rotation) is below ``kinetic_ratio`` of the elastic energy
*and* the unbalanced-force ratio — mean |Σ f| over the disks over the mean normal contact
force — is below ``unbalanced_ratio``, at ``relax_check_steps`` intervals, for at most
``max_relax_steps`` steps. Whether it converged is recorded with the result.

Step budget. An RVE runs at most ``max_steps`` DEM steps in all (approach, compression and
relaxation; ``contracts.limits.MAX_RVE_STEPS`` by default, ``--max-steps`` of the
commands). Before any work, :func:`estimated_steps` predicts them from the geometry (the
walls' travel to the target box porosity at their speeds, over the time step of the
material) and
:func:`check_step_budget` refuses a spec above the budget (a wall speed of 10⁻¹² m/s or a
Young's modulus of 10³⁰⁰ Pa would run for ever), naming the fields; a run that still goes
past it stops with :class:`StepBudgetError`.
"""
from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from ..contracts.errors import ParameterError
from ..contracts.limits import MAX_RVE_STEPS
from ..dem.contact_laws import pair_stiffness
from ..dem.driver import DemSimulation
from ..dem.integrate import critical_time_step
from ..dem.params import Material, RunSettings, SizeDistribution
from ..dem.thermal import overlap_chords
from .classify import considered, touches_wall
from .compression import compression_scene, steps_to_box_porosity, wall_velocities
from .homogenize import Homogenized, homogenize
from .hull import HullError

CODE_VERSION = "rve-1"
APPROACH_MARGIN = 0.1  # the fast approach ends at least this far above the target porosity
MAX_SEED = 2**63 - 1   # the layout's seed is a 64-bit integer in the compiled placement
BAND_FACTOR = 10       # a target porosity needs at least this many stop tolerances


class StepBudgetError(RuntimeError):
    """An RVE ran out of its step budget (``max_steps``) before it was done."""


def spec_key(spec: BaseModel, code_version: str, omit_unset: tuple[str, ...] = ()) -> str:
    """sha256 of a spec's canonical JSON and the code version (DESIGN.md, Contracts): the key of
    an RVE in the database and of a packing's file. Fields in ``omit_unset`` are left out
    while they are None: a field added to a spec later keeps the keys of every spec made
    before it (and so the databases that hold them)."""
    data = spec.model_dump(mode="json")
    for name in omit_unset:
        if data.get(name) is None:
            data.pop(name, None)
    canonical = json.dumps({"spec": data, "code": code_version}, sort_keys=True,
                           separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()


class RelaxationSettings(BaseModel):
    """The equilibrium criterion and budget of a relaxation with the walls fixed
    (docs/method.md §3 step 4), shared by the RVE protocol and the reference packing."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    kinetic_ratio: float = Field(1e-5, gt=0, description="equilibrium: kinetic/elastic energy")
    unbalanced_ratio: float = Field(1e-2, gt=0,
                                    description="equilibrium: mean |Σf| / mean normal force")
    relax_check_steps: int = Field(2000, ge=1, description="steps between equilibrium checks")
    max_relax_steps: int = Field(300_000, ge=0, description="cap on the relaxation, steps")


class ProtocolSettings(RelaxationSettings):
    """Settings of the compression stop and the relaxation (docs/method.md §3 steps 3–4)."""

    initial_porosity: float = Field(0.55, gt=0, lt=1,
                                    description="box porosity of the random layout (55–65 %)")
    wall_speed: float | None = Field(None, gt=0,
                                     description="vertical-wall speed, m/s; None: mean radius/s")
    approach_speed: float | None = Field(0.05, gt=0, le=5.0,
                                         description="vertical-wall speed while the packing is "
                                                     "loose, m/s (10× the method's); None: the "
                                                     "method's speed all the way")
    approach_porosity: float = Field(0.23, gt=0, lt=1,
                                     description="box porosity where the fast approach ends "
                                                 "(at least target + 0.1)")
    approach_quench: bool = Field(True, description="bring every disk to rest when the fast "
                                                    "approach ends")
    porosity_tolerance: float = Field(1e-3, gt=0, lt=0.1,
                                      description="the walls stop with η in [target, target + tol]")
    arm_fraction: float = Field(0.5, ge=0, le=1,
                                description="share of disks in considered contacts that arms "
                                            "the stop test")
    max_check_steps: int = Field(5000, ge=1, description="most steps between two η checks")
    max_check_porosity_change: float = Field(
        2e-3, gt=0, lt=0.1,
        description="most change of the box porosity between two η checks (bounds the step of "
                    "η at the moment the stop test arms)")
    overlap_corrected: bool = Field(False, description="porosity with overlaps subtracted")


class RveSpec(BaseModel):
    """One RVE: everything that determines its result (docs/method.md §3)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    particles: int = Field(500, ge=10, description="number of disks")
    porosity: float = Field(0.13, gt=0, lt=0.5, description="target porosity in the hull")
    ratio: float = Field(1.0, ge=0, le=1,
                         description="horizontal/vertical wall speed: 1 isotropic, 0 horizontal")
    turn: float | None = Field(
        None, gt=0, lt=0.2,
        description="a turning strain path: compress at `ratio` to the porosity target + turn, "
                    "then with the axes swapped (horizontal walls at full speed, vertical ones "
                    "at ratio × speed) to the target; the last strain sets the stress, the "
                    "whole path the fabric (None: one stretch, the method's)")
    seed: int = Field(1, ge=0, le=MAX_SEED, description="seed of the radii and of the layout")
    material: Material = Material()
    sizes: SizeDistribution = SizeDistribution()
    run: RunSettings = RunSettings()
    protocol: ProtocolSettings = ProtocolSettings()

    @model_validator(mode="after")
    def _resolvable(self):
        """The walls stop anywhere in [target, target + porosity_tolerance]: a target below a
        few tolerances could not be told from 0 (``--porosity 1e-300`` stopped at 0.0009)."""
        floor = BAND_FACTOR * self.protocol.porosity_tolerance
        if self.porosity < floor:
            raise ValueError(f"porosity: {self.porosity:g} is below {BAND_FACTOR} × "
                             f"protocol.porosity_tolerance = {floor:g}: the walls stop anywhere "
                             f"in [target, target + {self.protocol.porosity_tolerance:g}], "
                             "which cannot tell this target from 0 (a smaller "
                             "protocol.porosity_tolerance for a smaller target)")
        return self

    def key(self) -> str:
        """sha256 of the canonical spec and the code version (DESIGN.md, Contracts); without a
        ``turn``, the key it had before the field existed."""
        return spec_key(self, CODE_VERSION, omit_unset=("turn",))


@dataclass
class RveResult:
    """Measured state of one RVE (the target is in ``spec``; everything here is measured)."""

    spec: RveSpec
    homogenized: Homogenized
    position: np.ndarray
    radius: np.ndarray
    walls: np.ndarray
    porosity_at_stop: float
    compression_steps: int
    relaxation_steps: int
    converged: bool
    kinetic_ratio: float
    unbalanced_ratio: float
    time_step: float
    wall_time: dict = field(default_factory=dict)
    approach_steps: int = 0  # of compression_steps, at the approach speed

    def contact_geometry(self) -> dict:
        """Per contact: pairs [m, 2], widths a_p/1 m (m), lengths l_p (m), normals [m, 2]."""
        pairs = self.homogenized.contacts
        d = self.position[pairs[:, 1]] - self.position[pairs[:, 0]]
        lengths = np.hypot(d[:, 0], d[:, 1])
        return {"pairs": pairs, "considered": self.homogenized.considered,
                "widths": overlap_chords(self.radius[pairs[:, 0]], self.radius[pairs[:, 1]],
                                         lengths),
                "lengths": lengths, "normals": d / lengths[:, None]}

    def summary(self) -> dict:
        """The JSON-able figures of this RVE."""
        h = self.homogenized
        return {
            "key": self.spec.key(),
            "particles": self.spec.particles, "target_porosity": self.spec.porosity,
            "ratio": self.spec.ratio, "seed": self.spec.seed,
            "porosity": h.porosity, "porosity_at_stop": self.porosity_at_stop,
            "fabric": {"xx": h.fabric[0, 0], "yy": h.fabric[1, 1], "xy": h.fabric[0, 1]},
            "f": h.scalar_fabric,
            "conductivity_dimensionless": {"xx": h.conductivity[0, 0],
                                           "yy": h.conductivity[1, 1],
                                           "xy": h.conductivity[0, 1]},
            "counts": h.counts, "hull_area_m2": h.hull_area,
            "steps": {"compression": self.compression_steps,
                      "approach": self.approach_steps,
                      "relaxation": self.relaxation_steps},
            "converged": self.converged,
            "equilibrium": {"kinetic_ratio": self.kinetic_ratio,
                            "unbalanced_ratio": self.unbalanced_ratio},
            "time_step_s": self.time_step,
            "wall_time_s": self.wall_time,
        }


def measure(sim: DemSimulation, overlap_corrected: bool = False) -> Homogenized:
    """Homogenize the simulation's current state (docs/method.md §3 step 5)."""
    pairs, _ = sim.contacts()
    return homogenize(sim.particles.position, sim.particles.radius, sim.walls.position, pairs,
                      overlap_corrected)


def _hull_porosity(sim: DemSimulation, settings: ProtocolSettings) -> float | None:
    """η in the hull, or None while the stop test is not armed (fewer than
    ``arm_fraction`` of the disks in considered contacts)."""
    q = sim.particles
    pairs, _ = sim.contacts()
    internal = ~touches_wall(q.position, q.radius, sim.walls.position)
    if np.unique(pairs[considered(pairs, internal)]).size < settings.arm_fraction * q.n:
        return None
    try:
        return homogenize(q.position, q.radius, sim.walls.position, pairs,
                          settings.overlap_corrected).porosity
    except (HullError, ValueError):
        return None


def equilibrium_ratios(sim: DemSimulation) -> tuple[float, float]:
    """(kinetic/elastic energy, mean |Σ f| / mean normal contact force) of the last step."""
    energy = sim.energy()
    elastic = energy["elastic"]
    kinetic = energy["kinetic"] + energy["rotational"]
    pairs, _ = sim.contacts()
    q, m = sim.particles, sim.material
    if len(pairs) == 0 or elastic <= 0:
        return math.inf, math.inf
    i, j = pairs[:, 0], pairs[:, 1]
    d = np.hypot(*(q.position[j] - q.position[i]).T)
    sn = pair_stiffness(m.young_modulus, q.radius[i], q.radius[j])
    mean_normal = float(np.mean(sn * (q.radius[i] + q.radius[j] - d)))
    unbalanced = float(np.mean(np.hypot(sim.force[:, 0], sim.force[:, 1])))
    return kinetic / elastic, unbalanced / mean_normal


Progress = Callable[[str, int, float | None], None]


def _time_to_area(width: float, height: float, speed: float, ratio: float,
                  area: float) -> float:
    """Time (s) for walls closing at ``speed`` (vertical) and ``ratio × speed`` (horizontal)
    to bring a width × height box to ``area`` (inf if they never do)."""
    if width * height <= area:
        return 0.0
    rate_w, rate_h = 2.0 * speed, 2.0 * ratio * speed
    a, b, c = rate_w * rate_h, -(width * rate_h + height * rate_w), width * height - area
    if b == 0:
        return math.inf
    if a == 0:
        return -c / b
    disc = b * b - 4.0 * a * c
    if disc < 0:
        return math.inf
    return (-b - math.sqrt(disc)) / (2.0 * a)  # the smaller root: the box shrinks to area


def estimated_steps(spec: RveSpec) -> dict:
    """The DEM steps an RVE will take, predicted before any work from its geometry: the
    walls' travel from the initial box to the end of the fast approach and then to a box
    porosity equal to the target (the hull's porosity reaches the target a little earlier),
    over the time step of the material and radii, plus the relaxation's cap.

    A turning path (``spec.turn``) is estimated as one stretch at ``ratio``: its last stretch,
    a few % of porosity, is short against the budget.

    Returns {"approach", "compression", "relaxation", "total"} (steps, floats: a hopeless
    spec gives inf) and "time_step_s"."""
    p, m, sizes = spec.protocol, spec.material, spec.sizes
    if spec.run.time_step is not None:
        dt = spec.run.time_step
    else:
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            dt = spec.run.safety_factor * critical_time_step(m, sizes.r_min, sizes.r_max,
                                                             spec.run.wall_stiffness_factor)
    mean_r2 = (sizes.r_min**2 + sizes.r_min * sizes.r_max + sizes.r_max**2) / 3.0
    solid = spec.particles * math.pi * mean_r2
    side = math.sqrt(solid / (1.0 - p.initial_porosity))
    width = height = side
    speed = sizes.r_mean if p.wall_speed is None else p.wall_speed
    t_approach = 0.0
    if p.approach_speed is not None:
        until = max(p.approach_porosity, spec.porosity + APPROACH_MARGIN)
        t_approach = _time_to_area(width, height, p.approach_speed, spec.ratio,
                                   solid / (1.0 - until))
        if math.isfinite(t_approach):
            width -= 2.0 * p.approach_speed * t_approach
            height -= 2.0 * spec.ratio * p.approach_speed * t_approach
    t_compress = _time_to_area(width, height, speed, spec.ratio,
                               solid / (1.0 - spec.porosity))

    def steps(t: float) -> float:
        return t / dt if dt > 0 and math.isfinite(dt) else math.inf

    out = {"approach": steps(t_approach), "compression": steps(t_compress),
           "relaxation": float(p.max_relax_steps)}
    out["total"] = out["approach"] + out["compression"] + out["relaxation"]
    out["time_step_s"] = dt
    return out


def check_step_budget(spec: RveSpec, max_steps: int = MAX_RVE_STEPS, flag: str = "--max-steps",
                      what: str = "the RVE") -> dict:
    """Refuse (:class:`ParameterError`, before any work) a spec whose
    :func:`estimated_steps` exceed ``max_steps``, naming the fields that set them; returns
    the estimate."""
    est = estimated_steps(spec)
    if not est["total"] <= max_steps:
        p, m = spec.protocol, spec.material
        speed = spec.sizes.r_mean if p.wall_speed is None else p.wall_speed
        raise ParameterError(
            f"{what}: about {est['total']:.3g} DEM steps (approach {est['approach']:.3g}, "
            f"compression {est['compression']:.3g}, relaxation cap "
            f"protocol.max_relax_steps = {p.max_relax_steps}), more than the step budget "
            f"{max_steps:g} (raise {flag} if you mean it): the walls close at "
            f"protocol.wall_speed = {speed:g} m/s with a time step of "
            f"{est['time_step_s']:.3g} s, set by material.young_modulus = "
            f"{m.young_modulus:g} Pa, material.density = {m.density:g} kg/m³, "
            f"sizes.r_min = {spec.sizes.r_min:g} m and run.safety_factor or run.time_step")
    return est


def _over_budget(phase: str, steps: int, max_steps: int, eta: float | None = None) -> None:
    """:class:`StepBudgetError` if the RVE would reach ``steps`` DEM steps, beyond the
    budget."""
    if steps > max_steps:
        now = "" if eta is None else f", η = {eta:.4f} in the hull"
        raise StepBudgetError(f"the RVE would go past its step budget of {max_steps} DEM "
                              f"steps in the {phase} (to {steps} steps{now}): raise "
                              "--max-steps if you mean it")


def compress(sim: DemSimulation, target: float, settings: ProtocolSettings,
             progress: Progress | None = None, max_steps: int | None = None,
             done: int = 0) -> tuple[int, float]:
    """Move the walls until η in the hull reaches ``target``; returns (steps, η at stop).
    ``max_steps``: the budget of the whole RVE, of which ``done`` steps are spent
    (:class:`StepBudgetError` past it)."""
    steps = 0
    last: tuple[int, float] | None = None
    tol = settings.porosity_tolerance
    interval = _check_cap(sim, settings)
    eta: float | None = None
    while True:
        if max_steps is not None:  # a chunk runs whole or not at all: the same RVE either way
            _over_budget("compression", done + steps + interval, max_steps, eta)
        report = sim.run(interval)
        steps += report.steps
        eta = _hull_porosity(sim, settings)
        if progress is not None:
            progress("compress", report.steps, eta)
        if eta is not None and eta < target - tol:
            raise RuntimeError(
                f"the compression passed the target porosity {target} (η = {eta:.4f} at the "
                f"{'first armed ' if last is None else ''}check after {steps} steps); lower "
                "ProtocolSettings.max_check_porosity_change or arm_fraction")
        if eta is not None and eta <= target + tol:
            sim.walls.velocity[:] = 0.0
            return steps, eta
        if not np.all(sim.walls.position[[1, 3]] - sim.walls.position[[0, 2]] > 0):
            raise RuntimeError("the walls met before the target porosity was reached")
        interval = _check_cap(sim, settings)
        if eta is not None:
            if last is not None and eta < last[1]:
                rate = (last[1] - eta) / (steps - last[0])
                # aim at the middle of the tolerance band, land short rather than past it
                ahead = int(0.8 * (eta - target - 0.5 * tol) / rate)
                interval = int(min(max(ahead, 1), interval))
            last = (steps, eta)


def approach(sim: DemSimulation, speed: float, box_porosity: float,
             progress: Progress | None = None, max_steps: int | None = None) -> int:
    """Run the walls ``speed / (their speed)`` times faster until the box porosity is
    ``box_porosity`` (nothing if it is already below), then back at their own speed;
    returns the steps (:class:`StepBudgetError` before any if they exceed ``max_steps``)."""
    velocity = sim.walls.velocity.copy()
    try:
        steps = steps_to_box_porosity(sim, box_porosity)
    except ValueError:
        return 0
    if steps == 0:
        return 0
    sim.walls.velocity[:] = velocity * (speed / float(np.max(np.abs(velocity))))
    steps = steps_to_box_porosity(sim, box_porosity)
    if max_steps is not None:
        _over_budget("fast approach", steps, max_steps)
    report = sim.run(steps)
    sim.walls.velocity[:] = velocity
    if progress is not None:
        progress("approach", report.steps, None)
    return report.steps


def _check_cap(sim: DemSimulation, settings: ProtocolSettings) -> int:
    """Steps until the box porosity falls by ``max_check_porosity_change`` (≤ max_check_steps)."""
    box = sim.box_porosity()
    try:
        ahead = steps_to_box_porosity(sim, box - settings.max_check_porosity_change)
    except ValueError:
        ahead = settings.max_check_steps
    return int(min(max(ahead, 1), settings.max_check_steps))


def relax(sim: DemSimulation, settings: RelaxationSettings,
          progress: Progress | None = None,
          stable_contacts: bool = False, max_steps: int | None = None,
          done: int = 0) -> tuple[int, bool, float, float]:
    """Run with the walls fixed to equilibrium; returns (steps, converged, ratios...).

    Equilibrium: kinetic/elastic energy below ``kinetic_ratio`` and mean |Σf| / mean normal
    force below ``unbalanced_ratio``, checked every ``relax_check_steps``. With
    ``stable_contacts`` also the set of touching pairs unchanged over the last check interval:
    the two ratios are means and hold while a few disks are still falling off their last
    contact or closing one, which changes the conductance network a heat run rests on.
    ``max_steps``: the budget of the whole RVE, of which ``done`` steps are spent
    (:class:`StepBudgetError` if it would end before the relaxation's own cap)."""
    steps = 0
    kinetic, unbalanced = equilibrium_ratios(sim)
    contacts = _touching(sim) if stable_contacts else None
    stable = not stable_contacts

    def met() -> bool:
        return kinetic < settings.kinetic_ratio and unbalanced < settings.unbalanced_ratio \
            and stable

    while steps < settings.max_relax_steps:
        if met():
            return steps, True, kinetic, unbalanced
        chunk = min(settings.relax_check_steps, settings.max_relax_steps - steps)
        if max_steps is not None:  # a chunk runs whole or not at all: the same RVE either way
            _over_budget("relaxation", done + steps + chunk, max_steps)
        report = sim.run(chunk)
        steps += report.steps
        kinetic, unbalanced = equilibrium_ratios(sim)
        if contacts is not None:
            now = _touching(sim)
            stable, contacts = np.array_equal(now, contacts), now
        if progress is not None:
            progress("relax", report.steps, None)
    return steps, met(), kinetic, unbalanced


def _touching(sim: DemSimulation) -> np.ndarray:
    """The touching pairs as sorted keys i·n + j (i < j)."""
    pairs, _ = sim.contacts()
    return np.sort(pairs[:, 0] * sim.particles.n + pairs[:, 1])


def run_rve(spec: RveSpec, progress: Progress | None = None,
            max_steps: int | None = MAX_RVE_STEPS) -> RveResult:
    """Make one RVE (docs/method.md §3 steps 1–5). Mechanics only: temperature is never touched.

    ``max_steps``: the budget of DEM steps in all (None: none); past it the run stops with
    :class:`StepBudgetError` (:func:`check_step_budget` refuses a spec before it starts)."""
    p = spec.protocol
    t0 = time.perf_counter()
    sim = compression_scene(n=spec.particles, initial_porosity=p.initial_porosity,
                            seed=spec.seed, ratio=spec.ratio, speed=p.wall_speed,
                            material=spec.material, sizes=spec.sizes,
                            settings=spec.run.model_copy(update={"thermal": False}))
    approach_steps = 0
    first_target = spec.porosity + (spec.turn or 0.0)
    if p.approach_speed is not None:
        until = max(p.approach_porosity, first_target + APPROACH_MARGIN)
        approach_steps = approach(sim, p.approach_speed, until, progress, max_steps)
        if p.approach_quench:
            sim.particles.velocity[:] = 0.0
            sim.particles.spin[:] = 0.0
    compression_steps, eta_stop = compress(sim, first_target, p, progress, max_steps,
                                           approach_steps)
    if spec.turn is not None:  # the axes swapped for the last stretch
        x_speed, _, y_speed, _ = wall_velocities(
            spec.sizes.r_mean if p.wall_speed is None else p.wall_speed, spec.ratio)
        sim.walls.velocity[:] = (y_speed, -y_speed, x_speed, -x_speed)
        turned, eta_stop = compress(sim, spec.porosity, p, progress, max_steps,
                                    approach_steps + compression_steps)
        compression_steps += turned
    compression_steps += approach_steps
    t1 = time.perf_counter()
    relax_steps, converged, kinetic, unbalanced = relax(sim, p, progress,
                                                        max_steps=max_steps,
                                                        done=compression_steps)
    t2 = time.perf_counter()
    h = measure(sim, p.overlap_corrected)
    t3 = time.perf_counter()
    return RveResult(spec=spec, homogenized=h, position=sim.particles.position.copy(),
                     radius=sim.particles.radius.copy(), walls=sim.walls.position.copy(),
                     porosity_at_stop=eta_stop, compression_steps=compression_steps,
                     approach_steps=approach_steps,
                     relaxation_steps=relax_steps, converged=converged,
                     kinetic_ratio=kinetic, unbalanced_ratio=unbalanced, time_step=sim.dt,
                     wall_time={"compression": t1 - t0, "relaxation": t2 - t1,
                                "homogenization": t3 - t2, "total": t3 - t0})
