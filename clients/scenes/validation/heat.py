"""The DEM heat solution of the validation scene: the pipe model (Eq. 10–11) on the frozen
contact network of the relaxed packing.

Why freezing is valid: the packing is relaxed and its walls are fixed, so no disk moves while
it heats (thermal expansion is not modelled, SPEC.md §2). The pipe conductances G = k a_p/l_p
depend only on the geometry, so they are constants, and the explicit coupled DEM of the
source — which re-evaluates the same constant G at every mechanical step of ~2·10⁻⁵ s — solves
the same linear system ``C dT/dt = −L T + b`` as the frozen network, only with forward Euler
at a step 10⁵ times smaller than the heat physics needs. Implicit BDF2 on the frozen graph is
L-stable at any step, and its error at the step used here is stated (and measured against a
step eight times finer in the report); :func:`explicit_check` runs the explicit pipe model of
the coupled DEM over a window and compares.

Set-up (SPEC.md §6): T(0) = 0 K everywhere, the bottom wall held at 100 K, the other walls
insulated. Energy balance: with implicit Euler, Σ C ΔT equals the heat let in by the bottom
wall at the new time level, step by step; with BDF2 the same holds for its multistep
combination. :attr:`HeatSolution.energy_residual` is that identity's relative residual.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from grainheat.services.dem.params import Material
from grainheat.services.dem.thermal import (ConductanceGraph, FrozenNetwork, contact_graph,
                                            explicit_stable_step, integrate_explicit_heat)

from .packing import Packing

BOTTOM_WALL = 2  # y_lo


@dataclass
class HeatSolution:
    """The DEM temperatures at every step of the frozen-network run.

    Attributes:
        times: s, [m + 1] (every step, from 0). mean: volume-weighted mean over the active
        disks, K, [m + 1]. cells: cell means at the requested cells, K, [m + 1, c].
        snapshots: {time (s): disk temperatures K [n]}. active: bool [n], disks with a
        contact. energy_residual: relative residual of the discrete energy balance.
        heat_in_j: heat let in by the bottom wall over the run, J (per metre).
        dt: s. scheme. wall_time: s.
    """

    times: np.ndarray
    mean: np.ndarray
    cells: np.ndarray
    snapshots: dict
    active: np.ndarray
    energy_residual: float
    heat_in_j: float
    dt: float
    scheme: str
    wall_time: float


def heated_graph(packing: Packing, material: Material,
                 bottom_temperature: float = 100.0) -> ConductanceGraph:
    """The frozen conductance graph (Eq. 11) with the bottom wall held at
    ``bottom_temperature`` (K) and the other walls insulated."""
    mass = material.density * np.pi * packing.radius**2
    wall_temperature = np.zeros(4)
    wall_temperature[BOTTOM_WALL] = bottom_temperature
    fixed = np.zeros(4, bool)
    fixed[BOTTOM_WALL] = True
    return contact_graph(packing.position, packing.radius, mass, packing.walls,
                         wall_temperature, fixed, material.conductivity,
                         material.heat_capacity, packing.pairs)


def active_disks(graph: ConductanceGraph) -> np.ndarray:
    """Bool [n]: the disk has at least one contact (with a disk or the heated wall)."""
    active = np.zeros(graph.n, bool)
    active[graph.pairs.ravel()] = True
    active[graph.wall_links[:, 0]] = True
    return active


def solve_heat(graph: ConductanceGraph, weight: np.ndarray, cell_of_disk: np.ndarray,
               cells: np.ndarray, t_end: float = 5000.0, dt: float = 2.0,
               scheme: str = "bdf2", snapshot_times=(500.0, 1000.0, 2000.0, 5000.0),
               progress=None) -> HeatSolution:
    """Integrate the frozen network from 0 K to ``t_end`` (s) at step ``dt`` (s).

    weight: disk areas (m², [n]) for the mean and the cell means; cell_of_disk: the FVM cell
    of each disk centre, [n]; cells: the cells to record at every step (the probes).
    """
    t0 = time.perf_counter()
    net = FrozenNetwork(graph)
    active = active_disks(graph)
    w = np.where(active, weight, 0.0)
    w_total = w.sum()
    masks = [np.nonzero((cell_of_disk == c) & active)[0] for c in cells]
    n_steps = int(round(t_end / dt))
    mean = np.zeros(n_steps + 1)
    cell_series = np.zeros((n_steps + 1, len(cells)))
    energy = np.zeros(n_steps + 1)
    heat_flow = np.zeros(n_steps + 1)
    capacity = graph.heat_capacity

    def observe(step: int, temperature: np.ndarray) -> None:
        mean[step] = w @ temperature / w_total
        for k, m in enumerate(masks):
            cell_series[step, k] = w[m] @ temperature[m] / w[m].sum()
        energy[step] = capacity @ temperature
        heat_flow[step] = net.wall_heat_flow(temperature)

    temperature0 = np.zeros(graph.n)
    observe(0, temperature0)
    out_times, states = net.integrate(temperature0, t_end, dt, scheme,
                                      output_times=np.asarray(snapshot_times, float),
                                      progress=progress, observe=observe)
    heat_in = dt * float(np.sum(heat_flow[1:]))
    if scheme == "euler" or n_steps < 2:
        stored = energy[-1] - energy[0]
    else:  # BDF2 after one Euler step: (E¹ − E⁰) + 1.5 (Eᴺ − E¹) − 0.5 (Eᴺ⁻¹ − E⁰)
        stored = ((energy[1] - energy[0]) + 1.5 * (energy[-1] - energy[1])
                  - 0.5 * (energy[-2] - energy[0]))
    residual = abs(stored - heat_in) / max(abs(energy[-1] - energy[0]), 1e-300)
    return HeatSolution(times=np.arange(n_steps + 1) * dt, mean=mean, cells=cell_series,
                        snapshots={float(t): s for t, s in zip(out_times, states)},
                        active=active, energy_residual=float(residual), heat_in_j=heat_in,
                        dt=dt, scheme=scheme, wall_time=time.perf_counter() - t0)


def explicit_check(packing: Packing, material: Material, graph: ConductanceGraph,
                   window: float = 100.0, dt: float = 2.0, scheme: str = "bdf2") -> dict:
    """The explicit pipe model of the coupled DEM (forward Euler at its stable step, the same
    kernel the DEM step calls) against the frozen network over ``window`` s.

    Returns the largest and mean |ΔT| over the disks at the end of the window (K), both runs'
    wall times and the steps.
    """
    x, r = packing.position, packing.radius
    n = packing.n
    pairs = graph.pairs[np.lexsort((graph.pairs[:, 1], graph.pairs[:, 0]))]
    start = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(pairs[:, 0], minlength=n), out=start[1:])
    nbr = np.ascontiguousarray(pairs[:, 1])
    sums = np.bincount(graph.pairs[:, 0], graph.pair_conductance, n) + np.bincount(
        graph.pairs[:, 1], graph.pair_conductance, n) + np.bincount(
        graph.wall_links[:, 0], graph.wall_conductance, n)
    dt_explicit = 0.5 * explicit_stable_step(graph.heat_capacity, sums)
    steps = int(np.ceil(window / dt_explicit))
    dt_explicit = window / steps
    fixed = np.zeros(4, np.int64)
    fixed[BOTTOM_WALL] = 1
    mass = material.density * np.pi * r**2
    temperature = np.zeros(n)
    t0 = time.perf_counter()
    integrate_explicit_heat(steps, dt_explicit, x, r, mass, material.heat_capacity, start, nbr,
                            temperature, material.conductivity, packing.walls,
                            graph.wall_temperature, fixed, np.zeros(n))
    t_explicit = time.perf_counter() - t0
    t0 = time.perf_counter()
    _, frozen = FrozenNetwork(graph).integrate(np.zeros(n), window, dt, scheme,
                                               output_times=np.array([window]))
    t_frozen = time.perf_counter() - t0
    diff = np.abs(frozen[-1] - temperature)
    return {"window_s": window, "explicit_steps": steps, "explicit_dt_s": dt_explicit,
            "frozen_dt_s": dt, "max_abs_difference_k": float(diff.max()),
            "mean_abs_difference_k": float(diff.mean()),
            "mean_temperature_k": float(np.mean(temperature)),
            "wall_time_s": {"explicit": t_explicit, "frozen": t_frozen}}


def coupled_step_time(packing: Packing, material: Material, steps: int = 400) -> dict:
    """Wall time of the explicit *coupled* DEM (mechanics + pipe model every step, the
    source's method) over a window of ``steps`` mechanical steps on this packing, and its
    extrapolation to the 5000 s of heating at our critical-step-bound time step."""
    from grainheat.services.dem.driver import DemSimulation
    from grainheat.services.dem.params import RunSettings
    from grainheat.services.dem.state import Particles, Walls

    w = packing.walls
    walls = Walls.box(*w, temperature=(0.0, 0.0, 100.0, 0.0),
                      fixed_temperature=(False, False, True, False))
    sim = DemSimulation(Particles.at_rest(packing.position, packing.radius, material.density),
                        walls, material, RunSettings(thermal=True, chunk_steps=steps))
    sim.run(10)  # compile-free warm-up: the kernel is cached, this loads it and builds lists
    t0 = time.perf_counter()
    sim.run(steps)
    per_step = (time.perf_counter() - t0) / steps
    return {"steps_timed": steps, "time_step_s": sim.dt, "seconds_per_step": per_step,
            "extrapolated_5000_s_heating_s": per_step * 5000.0 / sim.dt}
