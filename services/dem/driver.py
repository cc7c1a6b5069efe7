"""The DEM driver: owns the loop, the chunks, the buffers, the guards and the progress.

The compiled kernel :func:`.integrate.advance` runs a chunk of steps (``RunSettings.chunk_steps``)
per call; between chunks the driver regrows the contact list on overflow, sets the explicit
heat cadence, checks the energy guard and asks the caller's ``stop`` test.
"""
from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from . import integrate as ig
from .contact_laws import pair_stiffness, wall_stiffness
from .forces import STATUS_LIST_OVERFLOW, STATUS_NAMES, STATUS_NOT_FINITE, STATUS_OK, STATUS_OVERLAP
from .neighbors import build_verlet_list, transfer_history
from .params import Material, ParameterError, RunSettings
from .state import Contacts, Particles, Walls
from .thermal import conductance_sums, contact_graph, explicit_stable_step
from .walls import WALL_NAMES, wall_distances

log = logging.getLogger(__name__)


class SimulationError(RuntimeError):
    """The run blew up; the message names the step and the disk."""


@dataclass
class RunReport:
    """What one :meth:`DemSimulation.run` did."""

    steps: int = 0
    stopped_early: bool = False
    rebuilds: int = 0
    regrows: int = 0
    wall_time: float = 0.0


class DemSimulation:
    """A DEM run of disks between four walls (docs/method.md §2).

    Args:
        particles: the disks (updated in place as the run advances).
        walls: the walls (updated in place).
        material: docs/method.md §1 material.
        settings: numerical settings; ``settings.time_step`` above the critical step
            (:func:`.integrate.critical_time_step`) is refused with :class:`ParameterError`.
    """

    def __init__(self, particles: Particles, walls: Walls, material: Material | None = None,
                 settings: RunSettings | None = None):
        self.particles = particles
        self.walls = walls
        self.material = material or Material()
        self.settings = settings or RunSettings()
        n = particles.n
        if n == 0:
            raise ParameterError("a DEM run needs at least one disk")
        self.critical_time_step = ig.critical_time_step(
            self.material, float(particles.radius.min()), float(particles.radius.max()),
            self.settings.wall_stiffness_factor)
        if self.settings.time_step is None:
            self.dt = self.settings.safety_factor * self.critical_time_step
        elif self.settings.time_step > self.critical_time_step:
            raise ParameterError(
                f"RunSettings.time_step: {self.settings.time_step:.4g} s is above the critical "
                f"step {self.critical_time_step:.4g} s of this material and these radii; "
                f"allowed: <= {self.critical_time_step:.4g} s (default "
                f"{self.settings.safety_factor} × critical)")
        else:
            self.dt = self.settings.time_step
        self._check_inside_walls()
        self.lists = Contacts.empty(n, 8 * n)  # unbuilt: the first step builds it
        self.force = np.zeros((n, 2))
        self.torque = np.zeros(n)
        self.wall_load = np.zeros(4)
        self._heat_flow = np.zeros(n)
        self._wall_fixed = walls.fixed_temperature.astype(np.int64)
        self.info = np.zeros(ig.N_INFO, np.int64)
        self.steps = 0
        self.time = 0.0
        self._energy_reference: float | None = None

    # ------------------------------------------------------------------ parameters
    def _kernel_params(self, thermal_every: int) -> ig.KernelParams:
        m, s = self.material, self.settings
        return ig.KernelParams(
            dt=float(self.dt), young_modulus=m.young_modulus, stiffness_ratio=m.stiffness_ratio,
            friction=m.friction_coefficient, wall_friction=m.wall_friction, damping=m.damping,
            damp_rotation=bool(s.damp_rotation), wall_factor=s.wall_stiffness_factor,
            max_overlap=s.max_overlap_fraction, skin=s.skin, conductivity=m.conductivity,
            heat_capacity=m.heat_capacity, thermal_every=int(thermal_every))

    def _kernel_state(self) -> ig.KernelState:
        q, w, c = self.particles, self.walls, self.lists
        return ig.KernelState(
            x=q.position, v=q.velocity, omega=q.spin, radius=q.radius, mass=q.mass,
            inertia=q.inertia, temperature=q.temperature, force=self.force, torque=self.torque,
            heat_flow=self._heat_flow, start=c.start, nbr=c.nbr, ft=c.ft,
            start_new=c.start_new, nbr_new=c.nbr_new, ft_new=c.ft_new, x_build=c.x_build,
            wall_ft=c.wall_ft, wall_pos=w.position, wall_vel=w.velocity,
            wall_temp=w.temperature, wall_fixed=self._wall_fixed, wall_load=self.wall_load)

    def _check_inside_walls(self) -> None:
        x, r, w = self.particles.position, self.particles.radius, self.walls.position
        h = wall_distances(x, w)
        bad = np.argwhere(r[:, None] - h > self.settings.max_overlap_fraction * r[:, None])
        if bad.size:
            i, wall = bad[0]
            raise ParameterError(
                f"disk {i} at {x[i].tolist()} m overlaps wall {WALL_NAMES[wall]} by more than "
                f"max_overlap_fraction={self.settings.max_overlap_fraction} of its radius")

    # ------------------------------------------------------------------ the loop
    def run(self, n_steps: int, stop: Callable[[DemSimulation], bool] | None = None,
            progress: Callable[[int], None] | None = None) -> RunReport:
        """Advance ``n_steps`` steps, or fewer if ``stop(self)`` turns true between chunks.

        ``progress(k)`` is called after each chunk with the k steps it did.
        """
        if n_steps < 0:
            raise ValueError(f"n_steps must be >= 0, got {n_steps}")
        report = RunReport()
        rebuilds_before = int(self.info[ig.I_REBUILDS])
        t0 = time.perf_counter()
        done = 0
        closed = self.material.damping == 0.0 and not np.any(self.walls.velocity)
        if closed and self._energy_reference is None:
            self._energy_reference = self.energy()["total"]
        while done < n_steps:
            chunk = min(self.settings.chunk_steps, n_steps - done)
            p = self._kernel_params(self.thermal_every() if self.settings.thermal else 0)
            status = ig.advance(chunk, self._kernel_state(), p, self.info)
            did = int(self.info[ig.I_STEPS])
            done += did
            self.steps += did
            self.time += did * self.dt
            if progress is not None:
                progress(did)
            if status == STATUS_LIST_OVERFLOW:
                needed = int(self.info[ig.I_NEEDED])
                log.debug("contact list overflow: %d entries needed, regrow", needed)
                self.lists.regrow(needed)
                report.regrows += 1
                continue
            if status != STATUS_OK:
                raise SimulationError(self._describe_failure(status))
            if closed:
                self._check_energy()
            if stop is not None and stop(self):
                report.stopped_early = done < n_steps
                break
        report.steps = done
        report.rebuilds = int(self.info[ig.I_REBUILDS]) - rebuilds_before
        report.wall_time = time.perf_counter() - t0
        return report

    def thermal_every(self) -> int:
        """Mechanical steps per explicit heat step: thermal_safety × stable heat step / dt."""
        q = self.particles
        if not self.lists.built:
            self.rebuild_list()
        sums = np.zeros(q.n)
        conductance_sums(q.position, q.radius, self.lists.start, self.lists.nbr,
                         self.material.conductivity,
                         self.walls.position, self._wall_fixed, sums)
        stable = explicit_stable_step(q.mass * self.material.heat_capacity, sums)
        if not np.isfinite(stable):
            return self.settings.chunk_steps
        return max(1, int(self.settings.thermal_safety_factor * stable / self.dt))

    def rebuild_list(self) -> None:
        """Build the Verlet list now (zero steps advanced), regrowing until it fits."""
        c = self.lists
        while True:
            needed = build_verlet_list(self.particles.position, self.particles.radius,
                                       self.settings.skin, c.start_new, c.nbr_new)
            if needed <= c.capacity:
                break
            c.regrow(needed)
        transfer_history(c.start, c.nbr, c.ft, c.start_new, c.nbr_new, c.ft_new)
        c.start[:] = c.start_new
        c.nbr[:needed], c.ft[:needed] = c.nbr_new[:needed], c.ft_new[:needed]
        c.x_build[:] = self.particles.position

    def restore_contact_history(self, pairs: np.ndarray, tangential: np.ndarray,
                                wall_tangential: np.ndarray) -> int:
        """Set the tangential springs of a saved state (:meth:`contacts` and
        ``lists.wall_ft`` of the run that saved it), so a restart continues that run instead
        of starting every spring at zero (Eq. 6). pairs: int64 [m, 2] (i < j); tangential: N,
        [m]; wall_tangential: N, [n, 4]. Rebuilds the Verlet list first; returns how many
        saved pairs are in it (a saved contact missing from the list is a damaged state)."""
        n = self.particles.n
        pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        tangential = np.asarray(tangential, dtype=float)
        if tangential.shape != (len(pairs),) or np.shape(wall_tangential) != (n, 4):
            raise ValueError(f"a saved contact history needs one spring per pair "
                             f"({len(pairs)}) and [n, 4] wall springs, got {tangential.shape} "
                             f"and {np.shape(wall_tangential)}")
        self.rebuild_list()
        listed = self.list_pairs()
        listed_keys = listed[:, 0] * n + listed[:, 1]
        saved_keys = pairs[:, 0] * n + pairs[:, 1]
        order = np.argsort(listed_keys)
        at = np.searchsorted(listed_keys[order], saved_keys)
        found = (at < len(order)) & (listed_keys[order][np.minimum(at, len(order) - 1)]
                                     == saved_keys)
        ft = self.lists.ft[: self.lists.start[-1]]
        ft[:] = 0.0
        ft[order[at[found]]] = tangential[found]
        self.lists.wall_ft[:] = wall_tangential
        return int(found.sum())

    # ------------------------------------------------------------------ guards
    def _describe_failure(self, status: int) -> str:
        step = self.steps  # the failing step: run() has counted the ones done before it
        i, other = int(self.info[ig.I_PARTICLE]), int(self.info[ig.I_OTHER])
        at = f"at step {step} (t = {step * self.dt:.6g} s), disk {i}"
        if status == STATUS_NOT_FINITE:
            return f"non-finite position or spin {at}"
        if status == STATUS_OVERLAP:
            what = "a wall" if other < 0 else f"disk {other}"
            return (f"overlap with {what} above max_overlap_fraction="
                    f"{self.settings.max_overlap_fraction} of the smaller radius {at}: the "
                    "time step may be too large or the compression too fast")
        return f"kernel status {STATUS_NAMES.get(status, status)} {at}"

    def _check_energy(self) -> None:
        energy = self.energy()["total"]
        ref = self._energy_reference
        assert ref is not None  # taken at the start of the run (closed systems only)
        if energy > ref * (1.0 + self.settings.energy_growth_tolerance) + 1e-300:
            q = self.particles
            ke = 0.5 * q.mass * np.sum(q.velocity**2, axis=1) + 0.5 * q.inertia * q.spin**2
            i = int(np.argmax(ke))
            raise SimulationError(
                f"mechanical energy of the undamped closed system grew from {ref:.6g} J to "
                f"{energy:.6g} J (more than energy_growth_tolerance="
                f"{self.settings.energy_growth_tolerance}) by step {self.steps}; disk {i} has "
                f"the most kinetic energy ({ke[i]:.3g} J)")

    # ------------------------------------------------------------------ views
    def list_pairs(self) -> np.ndarray:
        """Candidate pairs of the current Verlet list, int64 [m, 2] (i < j)."""
        return self.lists.pairs()

    def contacts(self) -> tuple[np.ndarray, np.ndarray]:
        """Disk pairs in contact (int64 [m, 2]) and their tangential forces (N, [m])."""
        if not self.lists.built:
            self.rebuild_list()
        pairs = self.list_pairs()
        x, r = self.particles.position, self.particles.radius
        d = np.hypot(*(x[pairs[:, 1]] - x[pairs[:, 0]]).T)
        touching = d < r[pairs[:, 0]] + r[pairs[:, 1]]
        return pairs[touching], self.lists.ft[: self.lists.start[-1]][touching]

    def conductance_graph(self):
        """The frozen conductance graph of the current state (Eq. 11), for
        :class:`.thermal.FrozenNetwork`; rebuilds the Verlet list first."""
        q, w, m = self.particles, self.walls, self.material
        self.rebuild_list()
        return contact_graph(q.position, q.radius, q.mass, w.position, w.temperature,
                             w.fixed_temperature, m.conductivity, m.heat_capacity,
                             self.list_pairs())

    def energy(self) -> dict:
        """Kinetic, rotational and elastic (normal + tangential spring) energy, J (per metre).

        Velocities are at half steps, so the sum oscillates by O(dt) around the invariant.
        """
        q, m = self.particles, self.material
        pairs, ft = self.contacts()
        x, r = q.position, q.radius
        i, j = pairs[:, 0], pairs[:, 1]
        d = np.hypot(*(x[j] - x[i]).T)
        sn = pair_stiffness(m.young_modulus, r[i], r[j])
        elastic = 0.5 * np.sum(sn * (r[i] + r[j] - d) ** 2)
        if m.stiffness_ratio > 0:
            elastic += 0.5 * np.sum(ft**2 / (m.stiffness_ratio * sn))
        w = self.walls.position
        h = wall_distances(x, w)
        overlap = np.maximum(r[:, None] - h, 0.0)
        s_wall = wall_stiffness(m.young_modulus, r[:, None], self.settings.wall_stiffness_factor)
        elastic += 0.5 * np.sum(s_wall * overlap**2)
        kinetic = 0.5 * float(np.sum(q.mass * np.sum(q.velocity**2, axis=1)))
        rotational = 0.5 * float(np.sum(q.inertia * q.spin**2))
        return {"kinetic": kinetic, "rotational": rotational, "elastic": float(elastic),
                "total": kinetic + rotational + float(elastic)}

    def box_porosity(self) -> float:
        """1 − Σ π r² / box area (the anchor scene's measure; docs/method.md §3 uses the hull)."""
        w = self.walls.position
        return 1.0 - float(np.sum(np.pi * self.particles.radius**2)) / (
            (w[1] - w[0]) * (w[3] - w[2]))

