"""The DEM heat solution of the validation scene: the pipe model (Eq. 10–11) on the frozen
contact network of the relaxed packing.

Why freezing is valid: the packing is relaxed and its walls are fixed, so no disk moves while
it heats (thermal expansion is not modelled, docs/method.md §2). The pipe conductances G = k a_p/l_p
depend only on the geometry, so they are constants, and the explicit coupled DEM of the
source — which re-evaluates the same constant G at every mechanical step of ~2·10⁻⁵ s — solves
the same linear system ``C dT/dt = −L T + b`` as the frozen network, only with forward Euler
at a step 10⁵ times smaller than the heat physics needs. Implicit BDF2 on the frozen graph is
L-stable at any step; the steps used (:data:`DEFAULT_STEPS`) are fine at the singular start
and 2 s once the field is smooth, and their error is measured against steps four times finer
(``benchmarks/validation_heat_steps.py``); :func:`explicit_check` runs the explicit pipe model of
the coupled DEM over a window and compares.

Set-up (docs/method.md §6): T(0) = 0 K everywhere, the bottom wall held at 100 K, the other walls
insulated. Energy balance: with implicit Euler, Σ C ΔT equals the heat let in by the bottom
wall at the new time level, step by step; with BDF2 the same holds for its multistep
combination. :attr:`HeatSolution.energy_residual` is that identity's relative residual.
"""
from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from grainheat.services.dem.driver import DemSimulation
from grainheat.services.dem.params import Material, RunSettings
from grainheat.services.dem.state import Particles, Walls
from grainheat.services.dem.thermal import (
    ConductanceGraph,
    FrozenNetwork,
    contact_graph,
    explicit_stable_step,
    integrate_explicit_heat,
)

from .packing import Packing

BOTTOM_WALL = 2  # y_lo


@dataclass
class HeatSolution:
    """The DEM temperatures at every step of the frozen-network run.

    Attributes:
        times: s, [m + 1] (every step, from 0). mean: volume-weighted mean over the active
        disks, K, [m + 1]. cells: means over the requested cells (or groups), K, [m + 1, c].
        snapshots: {time (s): disk temperatures K [n]}. active: bool [n], disks with a
        contact. energy_residual: relative residual of the discrete energy balance.
        heat_in_j: heat let in by the bottom wall over the run, J (per metre).
        steps: the (until, dt) stages, s (empty for an adaptive run). scheme. wall_time: s.
        counts: what an adaptive run did (steps, rejections, solves, factorizations).
    """

    times: np.ndarray
    mean: np.ndarray
    cells: np.ndarray
    snapshots: dict
    active: np.ndarray
    energy_residual: float
    heat_in_j: float
    steps: tuple
    scheme: str
    wall_time: float
    counts: dict | None = None  # adaptive runs: steps, rejected, solves, factorizations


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


DEFAULT_STEPS = ((4.0, 1.0 / 32.0), (40.0, 0.25), (400.0, 1.0), (5000.0, 5.0))
"""(until t (s), dt (s)) stages of the DEM heat run: fine steps while the front is within
the first disk layers (the sudden 100 K at the bottom makes the start singular), 5 s once the
field is smooth. BDF2 restarts with one implicit Euler step at each stage. Against the
explicit pipe model over the whole 5000 s these stages are within 0.011 % of 100 K at A, B
and the mean, as the former 2 s after 400 s were, in 40 % of the time (docs/benchmarks.md,
the DEM reference's front)."""


def _averages(graph: ConductanceGraph, weight: np.ndarray, cell_of_disk: np.ndarray, cells):
    """(active disks, f(T) -> (area-weighted mean over the active disks, the same over each
    cell or group of cells)), K."""
    active = active_disks(graph)
    w = np.where(active, weight, 0.0)
    w_total = w.sum()
    masks = [np.nonzero(np.isin(cell_of_disk, np.atleast_1d(c)) & active)[0] for c in cells]

    def averages(state: np.ndarray) -> tuple[float, list[float]]:
        return (float(w @ state / w_total),
                [float(w[m] @ state[m] / w[m].sum()) for m in masks])

    return active, averages


def solve_heat(graph: ConductanceGraph, weight: np.ndarray, cell_of_disk: np.ndarray,
               cells: Sequence[np.ndarray] | np.ndarray, steps=DEFAULT_STEPS, scheme: str = "bdf2",
               snapshot_times=(500.0, 1000.0, 2000.0, 5000.0),
               progress=None) -> HeatSolution:
    """Integrate the frozen network from 0 K through the ``steps`` stages ((until, dt), s).

    weight: disk areas (m², [n]) for the mean and the cell means; cell_of_disk: the FVM cell
    of each disk centre, [n]; cells: the cells (or groups of cells, one array each) whose
    volume-weighted disk mean is recorded at every step (the probes). Snapshot times must fall
    on steps.
    """
    t0 = time.perf_counter()
    net = FrozenNetwork(graph)
    active, averages = _averages(graph, weight, cell_of_disk, cells)
    capacity = graph.heat_capacity
    total_steps = sum(int(round((until - before) / dt)) for (until, dt), before in
                      zip(steps, [0.0, *[u for u, _ in steps[:-1]]]))
    times, mean, cell_rows, snapshots = [0.0], [], [], {}
    stored, heat_in, done = 0.0, 0.0, 0

    def record(temperature: np.ndarray) -> None:
        m, c = averages(temperature)
        mean.append(m)
        cell_rows.append(c)

    temperature = np.zeros(graph.n)
    record(temperature)
    t_now = 0.0
    for until, dt in steps:
        n_steps = int(round((until - t_now) / dt))
        if n_steps < 1 or abs(t_now + n_steps * dt - until) > 1e-9 * max(until, 1.0):
            raise ValueError(f"heat stage (until {until} s, dt {dt} s) does not fit whole "
                             f"steps after t = {t_now} s")
        energy = np.zeros(n_steps + 1)
        flow = np.zeros(n_steps + 1)
        energy[0] = capacity @ temperature

        def observe(step: int, state: np.ndarray, base=t_now, dt=dt, energy=energy,
                    flow=flow, done=done) -> None:
            record(state)
            times.append(base + step * dt)
            energy[step] = capacity @ state
            flow[step] = net.wall_heat_flow(state)
            if progress is not None:
                progress(done + step, total_steps)

        wanted = [t - t_now for t in snapshot_times if t_now < t <= until + 1e-9]
        out, states = net.integrate(temperature, until - t_now, dt, scheme,
                                    output_times=np.array([*wanted, until - t_now]),
                                    observe=observe)
        for t_rel, state in zip(out, states):
            if any(abs(t_rel - x) < 1e-9 for x in wanted):
                snapshots[round(t_now + t_rel, 9)] = state.copy()
        temperature = states[-1].copy()
        heat_in += dt * float(np.sum(flow[1:]))
        if scheme == "euler" or n_steps < 2:
            stored += energy[-1] - energy[0]
        else:  # BDF2 after one Euler step: (E¹ − E⁰) + 1.5 (Eᴺ − E¹) − 0.5 (Eᴺ⁻¹ − E⁰)
            stored += ((energy[1] - energy[0]) + 1.5 * (energy[-1] - energy[1])
                       - 0.5 * (energy[-2] - energy[0]))
        done += n_steps
        t_now = until
    total = capacity @ temperature
    residual = abs(stored - heat_in) / max(abs(float(total)), 1e-300)
    missing = [t for t in snapshot_times if float(t) not in snapshots]
    if missing:
        raise ValueError(f"snapshot times {missing} s do not fall on heat steps")
    return HeatSolution(times=np.array(times), mean=np.array(mean), cells=np.array(cell_rows),
                        snapshots={float(t): s for t, s in snapshots.items()}, active=active,
                        energy_residual=float(residual), heat_in_j=heat_in,
                        steps=tuple(steps), scheme=scheme,
                        wall_time=time.perf_counter() - t0)


def solve_heat_adaptive(graph: ConductanceGraph, weight: np.ndarray, cell_of_disk: np.ndarray,
                        cells: Sequence[np.ndarray] | np.ndarray, tolerance: float,
                        t_end: float = 5000.0,
                        snapshot_times=(500.0, 1000.0, 2000.0, 5000.0),
                        first_step: float = 0.01) -> HeatSolution:
    """:func:`solve_heat` with error-controlled steps (``FrozenNetwork.integrate_adaptive``,
    local error ≤ ``tolerance`` K per step) instead of fixed stages; the snapshot times are
    hit exactly. The energy balance uses the trapezoidal rule for the wall's heat over the
    accepted steps, so its residual is a quadrature error, not round-off."""
    t0 = time.perf_counter()
    net = FrozenNetwork(graph)
    active, averages = _averages(graph, weight, cell_of_disk, cells)
    temperature = np.zeros(graph.n)
    times, mean, cell_rows, flows = [0.0], [], [], [net.wall_heat_flow(temperature)]

    def record(t: float, state: np.ndarray) -> None:
        m, c = averages(state)
        mean.append(m)
        cell_rows.append(c)
        if t > 0:
            times.append(t)
            flows.append(net.wall_heat_flow(state))

    record(0.0, temperature)
    result = net.integrate_adaptive(temperature, t_end, tolerance, snapshot_times,
                                    first_step=first_step, steady_stop=False, observe=record)
    snapshots = {float(t): state.copy() for t, state in zip(result.times, result.states)
                 if any(abs(t - x) < 1e-9 for x in snapshot_times)}
    heat_in = float(np.trapezoid(flows, times))
    total = float(graph.heat_capacity @ result.states[-1])
    residual = abs(total - heat_in) / max(abs(total), 1e-300)
    return HeatSolution(times=np.array(times), mean=np.array(mean), cells=np.array(cell_rows),
                        snapshots=snapshots, active=active, energy_residual=float(residual),
                        heat_in_j=heat_in, steps=(), scheme=f"adaptive, {tolerance:g} K",
                        wall_time=time.perf_counter() - t0, counts=result.counts())


def explicit_series(packing: Packing, material: Material, graph: ConductanceGraph,
                    times: Sequence[float] | np.ndarray) -> tuple[np.ndarray, dict]:
    """The explicit pipe model of the coupled DEM from 0 K (forward Euler at half its stable
    step, the kernel the DEM step calls), the disk temperatures (K, [len(times), n]) at
    ``times`` (s, increasing), and what it did (steps, dt s, wall time s). Each interval
    between two times is split into whole steps no longer than half the stable step."""
    x, r = packing.position, packing.radius
    n = packing.n
    pairs = graph.pairs[np.lexsort((graph.pairs[:, 1], graph.pairs[:, 0]))]
    start = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(pairs[:, 0], minlength=n), out=start[1:])
    nbr = np.ascontiguousarray(pairs[:, 1])
    sums = np.bincount(graph.pairs[:, 0], graph.pair_conductance, n) + np.bincount(
        graph.pairs[:, 1], graph.pair_conductance, n) + np.bincount(
        graph.wall_links[:, 0], graph.wall_conductance, n)
    dt_max = 0.5 * explicit_stable_step(graph.heat_capacity, sums)
    fixed = np.zeros(4, np.int64)
    fixed[BOTTOM_WALL] = 1
    mass = material.density * np.pi * r**2
    temperature = np.zeros(n)
    out = np.empty((len(times), n))
    t_now, total, dt = 0.0, 0, dt_max
    t0 = time.perf_counter()
    for k, t in enumerate(times):
        if t < t_now:
            raise ValueError(f"explicit_series: times must increase, {t} after {t_now}")
        steps = int(np.ceil((t - t_now) / dt_max))
        if steps:
            dt = (t - t_now) / steps
            integrate_explicit_heat(steps, dt, x, r, mass, material.heat_capacity, start, nbr,
                                    temperature, material.conductivity, packing.walls,
                                    graph.wall_temperature, fixed, np.zeros(n))
        out[k] = temperature
        t_now, total = t, total + steps
    return out, {"explicit_steps": total, "explicit_dt_s": dt,
                 "wall_time_s": time.perf_counter() - t0}


def explicit_check(packing: Packing, material: Material, graph: ConductanceGraph,
                   frozen: np.ndarray, window: float) -> dict:
    """The explicit pipe model (:func:`explicit_series`) over ``window`` s, against the
    frozen-network temperatures ``frozen`` (K, [n]) at the same time.

    Returns the largest and mean |ΔT| over the disks at the end of the window (K), the wall
    time and the steps.
    """
    states, run = explicit_series(packing, material, graph, [window])
    temperature = states[0]
    diff = np.abs(frozen - temperature)
    return {"window_s": window, "explicit_steps": run["explicit_steps"],
            "explicit_dt_s": run["explicit_dt_s"],
            "max_abs_difference_k": float(diff.max()),
            "mean_abs_difference_k": float(diff.mean()),
            "mean_temperature_k": float(np.mean(temperature)),
            "wall_time_s": run["wall_time_s"]}


def coupled_step_time(packing: Packing, material: Material, steps: int = 400) -> dict:
    """Wall time of the explicit *coupled* DEM (mechanics every step, the explicit pipe model
    at its own stable step, as the source ran it) over a window of ``steps`` mechanical steps
    on this packing, and its extrapolation to the 5000 s of heating at our mechanical step
    (0.1 × critical)."""
    w = packing.walls
    walls = Walls.box(w[0], w[1], w[2], w[3], temperature=(0.0, 0.0, 100.0, 0.0),
                      fixed_temperature=(False, False, True, False))
    sim = DemSimulation(Particles.at_rest(packing.position, packing.radius, material.density),
                        walls, material, RunSettings(thermal=True, chunk_steps=steps))
    sim.run(10)  # warm-up outside the timing: loads the compiled kernel, builds the lists
    t0 = time.perf_counter()
    sim.run(steps)
    per_step = (time.perf_counter() - t0) / steps
    return {"steps_timed": steps, "time_step_s": sim.dt, "seconds_per_step": per_step,
            "extrapolated_5000_s_heating_s": per_step * 5000.0 / sim.dt}
