"""The DEM heat solution of the validation scene: the pipe model (Eq. 10–11) on the frozen
contact network of the relaxed packing.

Why freezing is valid: the packing is relaxed and its walls are fixed, so no disk moves while
it heats (thermal expansion is not modelled, docs/method.md §2). The pipe conductances G = k a_p/l_p
depend only on the geometry, so they are constants, and the explicit coupled DEM of the
source — which re-evaluates the same constant G at every mechanical step of ~2·10⁻⁵ s — solves
the same linear system ``C dT/dt = −L T + b`` as the frozen network, only with forward Euler
at a step 10⁵ times smaller than the heat physics needs.

The default integrator (:func:`solve_heat` without stages): error-controlled BDF4 on a ladder
of steps (:func:`grainheat.services.stepping.integrate_bdf`: one solve per step, the local
error from the predictor, the step doubled where the error allows, one LDLᵀ refactorization
per rung), 1 ms at the singular start up to 100 s; BDF1–4 are stable at any step for this
system (C⁻¹L has real eigenvalues ≥ 0). Its error against a fine reference and against the
explicit pipe model is in docs/benchmarks.md and BENCHMARKS.md
(``benchmarks/validation_heat_steps.py``). The former staged BDF2 (:data:`STAGED_STEPS`,
L-stable, fine steps at the start and 5 s after 400 s) is kept as an option; and
:func:`explicit_check` runs the explicit pipe model of the coupled DEM over a window and
compares.

Set-up (docs/method.md §6): T(0) = 0 K everywhere, the bottom wall held at 100 K, the other walls
insulated. Energy balance: with implicit Euler, Σ C ΔT equals the heat let in by the bottom
wall at the new time level, step by step; with BDF2 (and BDF-q) the same holds for its
multistep combination, Σⱼ αⱼ Σ C T(t + h − jh) = h · (heat flow in at t + h).
:attr:`HeatSolution.energy_residual` is that identity's relative residual.

Recording: the mean, the probe cells' means, the stored heat Σ C T and the wall's heat flow
are the rows of one sparse matrix (:func:`record_matrix`) applied to the state once per step:
no per-cell Python loop and no small BLAS call per step; and the whole integration runs with
BLAS held to one thread (threadpoolctl), where its other thread only waits on a busy core.
"""
from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import scipy.sparse as sp
from threadpoolctl import threadpool_limits

from grainheat.services import stepping
from grainheat.services.dem.driver import DemSimulation
from grainheat.services.dem.params import Material, RunSettings
from grainheat.services.dem.state import Particles, Walls
from grainheat.services.dem.thermal import (
    ConductanceGraph,
    FrozenNetwork,
    contact_graph,
    explicit_stable_step,
    frozen_pipe_conductances,
    integrate_explicit_heat_frozen,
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

    @property
    def fixed_steps(self) -> bool:
        """The run took the given stages' steps (else its steps are the controller's)."""
        return bool(self.steps)

    def series_at(self, times: np.ndarray | Sequence[float]) -> np.ndarray:
        """The mean and the cell means at ``times`` (s), [len(times), 1 + c]: the cubic
        through the four nearest steps (:func:`cubic_at`)."""
        return cubic_at(np.asarray(times, dtype=float), self.times,
                        np.column_stack([self.mean, self.cells]))


def cubic_at(t: np.ndarray, times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Values ([m] or [m, k]) given at increasing ``times`` [m], at ``t`` [p]: the Lagrange
    cubic through the two steps on either side (clamped at the ends; linear where there are
    only two). The error-controlled BDF's late steps are tens of seconds long: a straight line
    between them would err by ~10⁻² K, the cubic errs at the integrator's own order."""
    values = np.asarray(values, dtype=float)
    if times.size < 4:
        cols = values.reshape(times.size, -1)
        out = np.column_stack([np.interp(t, times, c) for c in cols.T])
        return out.reshape((t.size, *values.shape[1:]))
    start = np.clip(np.searchsorted(times, t) - 2, 0, times.size - 4)
    out = np.zeros((t.size, *values.shape[1:]))
    for i in range(4):
        weight = np.ones_like(t)
        for k in range(4):
            if k != i:
                weight *= (t - times[start + k]) / (times[start + i] - times[start + k])
        out += (weight.reshape(-1, *([1] * (values.ndim - 1)))) * values[start + i]
    return out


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


STAGED_STEPS = ((4.0, 1.0 / 32.0), (40.0, 0.25), (400.0, 1.0), (5000.0, 5.0))
"""(until t (s), dt (s)) stages of the staged BDF2 (the default before the error-controlled
BDF4): fine steps while the front is within the first disk layers (the sudden 100 K at the
bottom makes the start singular), 5 s once the field is smooth. BDF2 restarts with one
implicit Euler step at each stage. Against the explicit pipe model over the whole 5000 s
these stages are within 0.011 % of 100 K at A, B and the mean (docs/benchmarks.md, the DEM
reference's front)."""

HEAT_ORDER = 4
HEAT_TOLERANCE = 3e-4
"""K, the local error per step (max over the disks) of the default error-controlled BDF4:
its answer at the probes, the mean (at any time, through :meth:`HeatSolution.series_at`)
and every disk at the output times is within 1e-3 K of a reference of 47 000 fine BDF2 steps
(BENCHMARKS.md, validation-heat-steps)."""
HEAT_FIRST_STEP = 0.001  # s: the ladder's smallest step, at the singular start
HEAT_MAX_STEP = 100.0  # s: the largest (the gcd of the scene's output times)


def record_matrix(graph: ConductanceGraph, weight: np.ndarray, cell_of_disk: np.ndarray,
                  cells) -> tuple[np.ndarray, sp.csr_matrix, float]:
    """(active disks, R, q₀): ``R @ T`` [c + 3] is, in one sparse product, the area-weighted
    mean over the active disks (row 0), the same over each cell or group of cells (rows
    1 … c), the stored heat Σ C T (J, row c + 1) and the wall's heat flow less ``q₀``
    (W, row c + 2: ``q₀ + (R @ T)[-1]`` is :meth:`FrozenNetwork.wall_heat_flow`)."""
    active = active_disks(graph)
    n = graph.n
    w = np.where(active, weight, 0.0)
    rows = [w / w.sum()]
    for c in cells:
        inside = np.where(np.isin(cell_of_disk, np.atleast_1d(c)) & active, w, 0.0)
        rows.append(inside / inside.sum())
    links = graph.wall_links
    rows.append(graph.heat_capacity)
    rows.append(-np.bincount(links[:, 0], graph.wall_conductance, n))
    q0 = float(np.sum(graph.wall_conductance * graph.wall_temperature[links[:, 1]]))
    return active, sp.csr_matrix(np.vstack(rows)), q0


def _averages(graph: ConductanceGraph, weight: np.ndarray, cell_of_disk: np.ndarray, cells):
    """(active disks, f(T) -> (area-weighted mean over the active disks, the same over each
    cell or group of cells)), K."""
    active, matrix, _ = record_matrix(graph, weight, cell_of_disk, cells)

    def averages(state: np.ndarray) -> tuple[float, list[float]]:
        row = matrix @ state
        return float(row[0]), row[1:-2].tolist()

    return active, averages


def _top_step(times: Sequence[float], cap: float) -> float:
    """The largest step ≤ ``cap`` of which every time (s) is a whole multiple: their greatest
    common divisor (as fractions), halved until it fits."""
    g = Fraction(0)
    for t in times:
        f = Fraction(float(t)).limit_denominator(2**20)
        g = Fraction(math.gcd(g.numerator * f.denominator, f.numerator * g.denominator),
                     g.denominator * f.denominator)
    top = float(g)
    if top <= 0:
        raise ValueError(f"no positive time among {list(times)}")
    while top > cap:
        top /= 2.0
    return top


def solve_heat(graph: ConductanceGraph, weight: np.ndarray, cell_of_disk: np.ndarray,
               cells: Sequence[np.ndarray] | np.ndarray, steps=None, scheme: str = "bdf2",
               snapshot_times=(500.0, 1000.0, 2000.0, 5000.0), progress=None, *,
               t_end: float | None = None, tolerance: float = HEAT_TOLERANCE,
               order: int = HEAT_ORDER) -> HeatSolution:
    """Integrate the frozen network from 0 K: by default error-controlled BDF of ``order``
    (local error ≤ ``tolerance`` K per step, to ``t_end``, default the last snapshot time;
    module docstring), or through the ``steps`` stages ((until, dt), s) with ``scheme``
    (bdf2, euler).

    weight: disk areas (m², [n]) for the mean and the cell means; cell_of_disk: the FVM cell
    of each disk centre, [n]; cells: the cells (or groups of cells, one array each) whose
    volume-weighted disk mean is recorded at every step (the probes). Snapshot times must fall
    on steps (with the controller: they and t_end are hit exactly). ``progress(done, total)``
    after each step: steps with stages, seconds of heating with the controller.
    """
    t0 = time.perf_counter()
    # every product in the loop is small: a second BLAS thread only waits on a busy core
    with threadpool_limits(limits=1, user_api="blas"):
        if steps is None:
            solution = _solve_controlled(graph, weight, cell_of_disk, cells, snapshot_times,
                                         progress, t_end, tolerance, order)
        else:
            solution = _solve_staged(graph, weight, cell_of_disk, cells, tuple(steps), scheme,
                                     snapshot_times, progress)
    solution.wall_time = time.perf_counter() - t0
    return solution


def _solve_controlled(graph: ConductanceGraph, weight: np.ndarray, cell_of_disk: np.ndarray,
                      cells, snapshot_times, progress, t_end: float | None, tolerance: float,
                      order: int) -> HeatSolution:
    """:func:`solve_heat` with :func:`.stepping.integrate_bdf`."""
    net = FrozenNetwork(graph)
    active, recorder, q0 = record_matrix(graph, weight, cell_of_disk, cells)
    snapshot_times = tuple(float(t) for t in snapshot_times)
    end = float(t_end if t_end is not None else max(snapshot_times))
    top = _top_step((*snapshot_times, end), HEAT_MAX_STEP)
    temperature = np.zeros(graph.n)
    rows = [recorder @ temperature]
    times = [0.0]
    energies = {0.0: float(rows[0][-2])}
    balance = [0.0]  # |Σⱼ αⱼ E(t + h − jh) − h Q(t + h)| per step, J

    def observe(t: float, state: np.ndarray, h: float, used: list) -> None:
        row = recorder @ state
        rows.append(row)
        times.append(t)
        energies[t] = float(row[-2])
        alpha = stepping.BDF_ALPHA[len(used)]
        combined = alpha[0] * row[-2] + sum(
            a * (energies[s] if s in energies else float(graph.heat_capacity @ u))
            for a, (s, u) in zip(alpha[1:], used))  # a state between steps: after a halving
        balance.append(abs(combined - h * (q0 + row[-1])))
        if progress is not None:
            progress(t, end)

    result = stepping.integrate_bdf(net.ldl_factor(), net.capacity, net.source, temperature,
                                    end, tolerance, min(HEAT_FIRST_STEP, top), top, order,
                                    snapshot_times, observe=observe)
    table = np.array(rows)
    snapshots = {float(t): state.copy() for t, state in zip(result.times, result.states)
                 if any(abs(t - x) < 1e-9 for x in snapshot_times)}
    heat_in = float(np.trapezoid(q0 + table[:, -1], times))
    total = float(table[-1, -2])
    return HeatSolution(times=np.array(times), mean=table[:, 0], cells=table[:, 1:-2],
                        snapshots=snapshots, active=active,
                        energy_residual=float(sum(balance)) / max(abs(total), 1e-300),
                        heat_in_j=heat_in, steps=(),
                        scheme=f"BDF{order}, error-controlled, {tolerance:g} K", wall_time=0.0,
                        counts={**result.counts(), "over_tolerance": result.over_tolerance,
                                "first_step_s": result.step_times[0],
                                "largest_step_s": float(np.max(np.diff(times)))})


def _solve_staged(graph: ConductanceGraph, weight: np.ndarray, cell_of_disk: np.ndarray,
                  cells, steps: tuple, scheme: str, snapshot_times, progress) -> HeatSolution:
    """:func:`solve_heat` through fixed stages."""
    net = FrozenNetwork(graph)
    active, recorder, q0 = record_matrix(graph, weight, cell_of_disk, cells)
    total_steps = sum(int(round((until - before) / dt)) for (until, dt), before in
                      zip(steps, [0.0, *[u for u, _ in steps[:-1]]]))
    times, rows, snapshots = [0.0], [], {}
    stored, heat_in, done = 0.0, 0.0, 0
    temperature = np.zeros(graph.n)
    rows.append(recorder @ temperature)
    t_now = 0.0
    for until, dt in steps:
        n_steps = int(round((until - t_now) / dt))
        if n_steps < 1 or abs(t_now + n_steps * dt - until) > 1e-9 * max(until, 1.0):
            raise ValueError(f"heat stage (until {until} s, dt {dt} s) does not fit whole "
                             f"steps after t = {t_now} s")
        first = len(rows) - 1  # the row of the stage's start

        def observe(step: int, state: np.ndarray, base=t_now, dt=dt, done=done) -> None:
            rows.append(recorder @ state)
            times.append(base + step * dt)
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
        stage = np.array(rows[first:])
        energy, flow = stage[:, -2], q0 + stage[:, -1]
        heat_in += dt * float(np.sum(flow[1:]))
        if scheme == "euler" or n_steps < 2:
            stored += energy[-1] - energy[0]
        else:  # BDF2 after one Euler step: (E¹ − E⁰) + 1.5 (Eᴺ − E¹) − 0.5 (Eᴺ⁻¹ − E⁰)
            stored += ((energy[1] - energy[0]) + 1.5 * (energy[-1] - energy[1])
                       - 0.5 * (energy[-2] - energy[0]))
        done += n_steps
        t_now = until
    total = graph.heat_capacity @ temperature
    residual = abs(stored - heat_in) / max(abs(float(total)), 1e-300)
    missing = [t for t in snapshot_times if float(t) not in snapshots]
    if missing:
        raise ValueError(f"snapshot times {missing} s do not fall on heat steps")
    table = np.array(rows)
    return HeatSolution(times=np.array(times), mean=table[:, 0], cells=table[:, 1:-2],
                        snapshots={float(t): s for t, s in snapshots.items()}, active=active,
                        energy_residual=float(residual), heat_in_j=heat_in,
                        steps=tuple(steps), scheme=scheme, wall_time=0.0)


def solve_heat_adaptive(graph: ConductanceGraph, weight: np.ndarray, cell_of_disk: np.ndarray,
                        cells: Sequence[np.ndarray] | np.ndarray, tolerance: float,
                        t_end: float = 5000.0,
                        snapshot_times=(500.0, 1000.0, 2000.0, 5000.0),
                        first_step: float = 0.01) -> HeatSolution:
    """:func:`solve_heat` with extrapolated implicit Euler (``FrozenNetwork.integrate_adaptive``,
    three solves a step, local error ≤ ``tolerance`` K per step) instead; the snapshot times
    are hit exactly. The energy balance uses the trapezoidal rule for the wall's heat over the
    accepted steps, so its residual is a quadrature error, not round-off."""
    t0 = time.perf_counter()
    net = FrozenNetwork(graph)
    active, recorder, q0 = record_matrix(graph, weight, cell_of_disk, cells)
    temperature = np.zeros(graph.n)
    times, rows = [0.0], [recorder @ temperature]

    def record(t: float, state: np.ndarray) -> None:
        times.append(t)
        rows.append(recorder @ state)

    with threadpool_limits(limits=1, user_api="blas"):
        result = net.integrate_adaptive(temperature, t_end, tolerance, snapshot_times,
                                        first_step=first_step, steady_stop=False,
                                        observe=record)
    snapshots = {float(t): state.copy() for t, state in zip(result.times, result.states)
                 if any(abs(t - x) < 1e-9 for x in snapshot_times)}
    table = np.array(rows)
    heat_in = float(np.trapezoid(q0 + table[:, -1], times))
    total = float(table[-1, -2])
    residual = abs(total - heat_in) / max(abs(total), 1e-300)
    return HeatSolution(times=np.array(times), mean=table[:, 0], cells=table[:, 1:-2],
                        snapshots=snapshots, active=active, energy_residual=float(residual),
                        heat_in_j=heat_in, steps=(), scheme=f"adaptive, {tolerance:g} K",
                        wall_time=time.perf_counter() - t0, counts=result.counts())


def explicit_series(packing: Packing, material: Material, graph: ConductanceGraph,
                    times: Sequence[float] | np.ndarray) -> tuple[np.ndarray, dict]:
    """The explicit pipe model of the coupled DEM from 0 K (forward Euler at half its stable
    step, the scalar laws the DEM step evaluates, its conductances computed once as the
    packing does not move: the same bits as the kernel the DEM step calls,
    ``tests/dem/test_heat.py``), the disk temperatures (K, [len(times), n]) at ``times`` (s,
    increasing), and what it did (steps, dt s, wall time s). Each interval between two times
    is split into whole steps no longer than half the stable step."""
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
    pair_g, wall_g = np.zeros(nbr.size), np.zeros((n, 4))
    frozen_pipe_conductances(x, r, start, nbr, material.conductivity, packing.walls, fixed,
                             pair_g, wall_g)
    for k, t in enumerate(times):
        if t < t_now:
            raise ValueError(f"explicit_series: times must increase, {t} after {t_now}")
        steps = int(np.ceil((t - t_now) / dt_max))
        if steps:
            dt = (t - t_now) / steps
            integrate_explicit_heat_frozen(steps, dt, mass, material.heat_capacity, start, nbr,
                                           pair_g, wall_g, temperature,
                                           graph.wall_temperature, np.zeros(n))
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
