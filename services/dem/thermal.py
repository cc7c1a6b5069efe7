"""Heat conduction through the contact network: the thermal pipe model (Eq. 10–11).

Disks are isothermal: ``m cp dT/dt = Σ_c G_c (T_other − T)`` with the pipe conductance
``G = k a_p / l_p`` (:func:`.contact_laws.pipe_conductance`); a_p is the overlap chord × 1 m,
l_p the centre distance, or for a wall the centre-to-wall distance and the chord the wall cuts.
Walls are insulated, or held at a fixed temperature.

Two integrators:

1. explicit, inside the DEM step (:func:`accumulate_heat_flows`, called by
   :func:`.integrate.advance` every few mechanical steps), for coupled runs;
2. the frozen network (:class:`FrozenNetwork`): for a static packing the conductances never
   change, so ``C dT/dt = −L T + b`` is integrated on scipy.sparse with an implicit scheme at
   steps far above the mechanical one, factorized once (DESIGN.md, "skip what a scene doesn't
   need").
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import qdldl
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numba import njit
from scipy.sparse import csgraph

from .. import stepping
from .contact_laws import overlap_chord, pipe_conductance, wall_chord
from .walls import centre_to_wall, wall_distances


@njit(cache=True)
def accumulate_heat_flows(x, radius, start, nbr, temperature, conductivity, wall_pos,
                          wall_temp, wall_fixed, heat_flow):
    """Set ``heat_flow`` (W, [n]) to the net heat into each disk (Eq. 10–11).

    Pairs of the half list that overlap exchange ``G (T_j − T_i)``; a wall held at a fixed
    temperature (``wall_fixed[w] != 0``) adds ``G_w (T_w − T_i)``; insulated walls add nothing.
    """
    n = x.shape[0]
    for i in range(n):
        heat_flow[i] = 0.0
    for i in range(n):
        xi = x[i, 0]
        yi = x[i, 1]
        ri = radius[i]
        ti = temperature[i]
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            dx = x[j, 0] - xi
            dy = x[j, 1] - yi
            reach = ri + radius[j]
            d2 = dx * dx + dy * dy
            if d2 >= reach * reach:
                continue
            d = np.sqrt(d2)
            g = pipe_conductance(conductivity, overlap_chord(ri, radius[j], d), d)
            q = g * (temperature[j] - ti)
            heat_flow[i] += q
            heat_flow[j] -= q
        for w in range(4):
            if wall_fixed[w] != 0:
                h = centre_to_wall(w, xi, yi, wall_pos)
                if h < ri:
                    g = pipe_conductance(conductivity, wall_chord(ri, h), h)
                    heat_flow[i] += g * (wall_temp[w] - ti)


@njit(cache=True)
def conductance_sums(x, radius, start, nbr, conductivity, wall_pos, wall_fixed, out):
    """Set ``out[i]`` = Σ_c G_c of disk i over its contacts and fixed-temperature walls, W/K."""
    n = x.shape[0]
    for i in range(n):
        out[i] = 0.0
    for i in range(n):
        xi = x[i, 0]
        yi = x[i, 1]
        ri = radius[i]
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            dx = x[j, 0] - xi
            dy = x[j, 1] - yi
            d = np.sqrt(dx * dx + dy * dy)
            if d < ri + radius[j]:
                g = pipe_conductance(conductivity, overlap_chord(ri, radius[j], d), d)
                out[i] += g
                out[j] += g
        for w in range(4):
            if wall_fixed[w] != 0:
                h = centre_to_wall(w, xi, yi, wall_pos)
                if h < ri:
                    out[i] += pipe_conductance(conductivity, wall_chord(ri, h), h)


def explicit_stable_step(heat_capacities: np.ndarray, conductance_sum: np.ndarray) -> float:
    """Largest stable forward-Euler heat step, s: min_i C_i / Σ_c G_c (Gershgorin bound).

    The eigenvalues of C⁻¹L lie in [0, 2 max_i D_i/C_i] (D_i the conductance sum), and forward
    Euler is stable for dt·λ ≤ 2. ``inf`` when no disk conducts.
    """
    active = conductance_sum > 0
    if not np.any(active):
        return float("inf")
    return float(np.min(heat_capacities[active] / conductance_sum[active]))


# --------------------------------------------------------------------------------------
# The frozen network
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ConductanceGraph:
    """Conductances of a static packing (Eq. 11).

    Attributes:
        pairs: int64 [m, 2], disk pairs in contact. pair_conductance: W/K, [m].
        wall_links: int64 [l, 2], (disk, wall) contacts with walls at fixed temperature.
        wall_conductance: W/K, [l]. wall_temperature: K, [4].
        heat_capacity: m·cp of each disk, J/K, [n].
    """

    pairs: np.ndarray
    pair_conductance: np.ndarray
    wall_links: np.ndarray
    wall_conductance: np.ndarray
    wall_temperature: np.ndarray
    heat_capacity: np.ndarray

    @property
    def n(self) -> int:
        return self.heat_capacity.shape[0]


def contact_graph(x: np.ndarray, radius: np.ndarray, mass: np.ndarray, wall_pos: np.ndarray,
                  wall_temperature: np.ndarray, wall_fixed: np.ndarray, conductivity: float,
                  heat_capacity: float, pairs: np.ndarray) -> ConductanceGraph:
    """Build the conductance graph from candidate ``pairs`` ([m, 2], e.g. the Verlet list).

    Only overlapping pairs conduct. Units: x, radius, wall_pos in m; mass kg; k W/(m·K);
    cp J/(kg·K); temperatures K.
    """
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    i, j = pairs[:, 0], pairs[:, 1]
    d = np.hypot(*(x[j] - x[i]).T)
    touching = d < radius[i] + radius[j]
    i, j, d = i[touching], j[touching], d[touching]
    chord = overlap_chords(radius[i], radius[j], d)
    g_pairs = conductivity * chord / d
    links, g_walls = [], []
    h_all = wall_distances(x, wall_pos)
    for w in range(4):
        if not wall_fixed[w]:
            continue
        h = h_all[:, w]
        hit = np.nonzero(h < radius)[0]
        links.append(np.column_stack([hit, np.full(hit.size, w)]))
        g_walls.append(conductivity * 2.0 * np.sqrt(radius[hit] ** 2 - h[hit] ** 2) / h[hit])
    return ConductanceGraph(
        pairs=np.column_stack([i, j]),
        pair_conductance=g_pairs,
        wall_links=np.concatenate(links) if links else np.zeros((0, 2), np.int64),
        wall_conductance=np.concatenate(g_walls) if g_walls else np.zeros(0),
        wall_temperature=np.asarray(wall_temperature, dtype=float).copy(),
        heat_capacity=mass * heat_capacity,
    )


def overlap_chords(r1: np.ndarray, r2: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Vectorized :func:`.contact_laws.overlap_chord` for overlapping pairs, m."""
    s = (-d + r1 - r2) * (-d - r1 + r2) * (-d + r1 + r2) * (d + r1 + r2)
    chord = np.sqrt(np.maximum(s, 0.0)) / d
    return np.where(d <= np.abs(r1 - r2), 2.0 * np.minimum(r1, r2), chord)


class FrozenNetwork:
    """Implicit integration of ``C dT/dt = −L T + b`` on a fixed conductance graph.

    ``L`` is the weighted graph Laplacian of the pair conductances plus the wall conductances
    on its diagonal, ``b_i = Σ_w G_iw T_w``. Schemes: ``"euler"`` (implicit Euler, first
    order, L-stable) and ``"bdf2"`` (second order, L-stable, one Euler start-up step). Each
    scheme factorizes its matrix once (SuperLU) and does one back-substitution per step.
    """

    SCHEMES = ("euler", "bdf2")

    def __init__(self, graph: ConductanceGraph):
        n = graph.n
        i, j = graph.pairs[:, 0], graph.pairs[:, 1]
        g = graph.pair_conductance
        adjacency = sp.coo_matrix((np.concatenate([g, g]), (np.concatenate([i, j]),
                                                             np.concatenate([j, i]))),
                                  shape=(n, n)).tocsr()
        # (float even without wall links: bincount of no weights gives integers)
        wall_diag = np.bincount(graph.wall_links[:, 0], graph.wall_conductance, n).astype(float)
        # the weighted graph Laplacian of the pairs, plus the walls on the diagonal
        self.laplacian = (csgraph.laplacian(adjacency) + sp.diags(wall_diag)).tocsc()
        self.source = np.bincount(
            graph.wall_links[:, 0],
            graph.wall_conductance * graph.wall_temperature[graph.wall_links[:, 1]],
            n).astype(float)
        self.capacity = graph.heat_capacity
        self.graph = graph
        self.factorizations = 0

    def _factor(self, scale: float, dt: float):
        matrix = sp.diags(scale * self.capacity, format="csc") + dt * self.laplacian
        self.factorizations += 1
        # the matrix is symmetric: a symmetric ordering keeps the factors sparsest
        return spla.splu(matrix.tocsc(), permc_spec="MMD_AT_PLUS_A",
                         options={"SymmetricMode": True})

    def ldl_factor(self) -> Callable[[float], Callable[[np.ndarray], np.ndarray]]:
        """``factor(a)`` → a solver of ``(C + a L) x = rhs``, for :mod:`.stepping`: an LDLᵀ
        factorization (QDLDL, AMD ordering) whose ordering and symbolic analysis are done
        once, each new ``a`` only refactorizing the numbers in place (~6 ms against SuperLU's
        ~34 ms on the 13 500-disk packing: the matrix is SPD, so no pivoting is needed). The
        solver returned last is the only valid one."""
        upper = sp.triu(self.laplacian + sp.eye(self.graph.n), format="csc")
        upper.sort_indices()
        rows = upper.indices
        cols = np.repeat(np.arange(self.graph.n), np.diff(upper.indptr))
        conductance = np.asarray(self.laplacian[rows, cols]).ravel()
        capacity = np.where(rows == cols, self.capacity[cols], 0.0)
        holder: list = []

        def factor(a: float) -> Callable[[np.ndarray], np.ndarray]:
            matrix = sp.csc_matrix((capacity + a * conductance, upper.indices, upper.indptr),
                                   shape=upper.shape)
            if holder:
                holder[0].update(matrix)
            else:
                holder.append(qdldl.Solver(matrix))
            self.factorizations += 1
            return holder[0].solve

        return factor

    def wall_heat_flow(self, temperature: np.ndarray) -> float:
        """Total heat flowing in from the fixed-temperature walls, W."""
        links = self.graph.wall_links
        return float(np.sum(self.graph.wall_conductance
                            * (self.graph.wall_temperature[links[:, 1]]
                               - temperature[links[:, 0]])))

    def integrate(self, temperature: np.ndarray, t_end: float, dt: float,
                  scheme: str = "bdf2", output_times: np.ndarray | None = None,
                  progress=None, observe=None) -> tuple[np.ndarray, np.ndarray]:
        """Integrate from T(0) = ``temperature`` (K, [n]) to ``t_end`` (s) with step ``dt`` (s).

        Returns ``(times, temperatures)``: the output times (s, [m]; default every step) and
        the disk temperatures there (K, [m, n]). Output times are rounded to whole steps.
        ``observe(step, T)``, if given, is called after every step with the new temperatures
        (a view: copy what you keep), e.g. to record a few disks at every step.
        """
        if scheme not in self.SCHEMES:
            raise ValueError(f"scheme must be one of {self.SCHEMES}, got {scheme!r}")
        if not (dt > 0 and np.isfinite(dt)) or not (t_end >= 0 and np.isfinite(t_end)):
            raise ValueError(f"dt must be > 0 and t_end >= 0, finite (got dt={dt}, t_end={t_end})")
        n_steps = int(round(t_end / dt))
        if output_times is None:
            out_steps = np.arange(n_steps + 1)
        else:
            out_steps = np.unique(np.clip(np.round(np.asarray(output_times) / dt), 0, n_steps)
                                  .astype(np.int64))
        record = np.zeros(n_steps + 1, bool)
        record[out_steps] = True
        c = self.capacity
        t_now = np.array(temperature, dtype=float)
        t_prev = t_now
        outputs = [t_now.copy()] if record[0] else []
        euler = self._factor(1.0, dt)
        bdf2 = self._factor(1.5, dt) if scheme == "bdf2" and n_steps > 1 else None
        for step in range(1, n_steps + 1):
            if bdf2 is None or step == 1:
                t_next = euler.solve(c * t_now + dt * self.source)
            else:
                t_next = bdf2.solve(c * (2.0 * t_now - 0.5 * t_prev) + dt * self.source)
            t_prev, t_now = t_now, t_next
            if observe is not None:
                observe(step, t_now)
            if record[step]:
                outputs.append(t_now.copy())
            if progress is not None:
                progress(step, n_steps)
        return out_steps * dt, np.array(outputs)


    def integrate_adaptive(self, temperature: np.ndarray, t_end: float, tolerance: float,
                           output_times=(), first_step: float | None = None,
                           steady_stop: bool = True, observe=None):
        """Error-controlled integration to ``t_end`` (s) with a local error ≤ ``tolerance``
        (K) per step (:func:`grainheat.services.stepping.integrate_adaptive`: extrapolated
        implicit Euler, one factorization per step-size rung). Returns its
        :class:`AdaptiveResult` (output times, states, step times, counts)."""
        def factor(h: float):
            return self._factor(1.0, h).solve

        return stepping.integrate_adaptive(factor, self.capacity, self.source, temperature,
                                           t_end, tolerance, output_times,
                                           first_step=first_step, steady_stop=steady_stop,
                                           observe=observe)


@njit(cache=True)
def integrate_explicit_heat(n_steps, dt, x, radius, mass, heat_capacity, start, nbr,
                            temperature, conductivity, wall_pos, wall_temp, wall_fixed,
                            heat_flow):
    """Forward-Euler heat on a static packing, the same pipe model as the coupled run.

    ``dt`` (s) must not exceed :func:`explicit_stable_step`; temperatures (K) in place.
    """
    for _ in range(n_steps):
        accumulate_heat_flows(x, radius, start, nbr, temperature, conductivity, wall_pos,
                              wall_temp, wall_fixed, heat_flow)
        for i in range(x.shape[0]):
            temperature[i] += dt * heat_flow[i] / (mass[i] * heat_capacity)


@njit(cache=True)
def frozen_pipe_conductances(x, radius, start, nbr, conductivity, wall_pos, wall_fixed,
                             pair_g, wall_g):
    """The conductances :func:`accumulate_heat_flows` evaluates at every call, once: ``pair_g``
    [len(nbr)] (W/K) for each pair of the half list (0 where the disks do not overlap) and
    ``wall_g`` [n, 4] for each disk and wall held at a fixed temperature (0 elsewhere), with
    the same scalar laws on the same numbers, so the same bits."""
    n = x.shape[0]
    for i in range(n):
        xi = x[i, 0]
        yi = x[i, 1]
        ri = radius[i]
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            dx = x[j, 0] - xi
            dy = x[j, 1] - yi
            reach = ri + radius[j]
            d2 = dx * dx + dy * dy
            pair_g[k] = 0.0
            if d2 < reach * reach:
                d = np.sqrt(d2)
                pair_g[k] = pipe_conductance(conductivity, overlap_chord(ri, radius[j], d), d)
        for w in range(4):
            wall_g[i, w] = 0.0
            if wall_fixed[w] != 0:
                h = centre_to_wall(w, xi, yi, wall_pos)
                if h < ri:
                    wall_g[i, w] = pipe_conductance(conductivity, wall_chord(ri, h), h)


@njit(cache=True)
def integrate_explicit_heat_frozen(n_steps, dt, mass, heat_capacity, start, nbr, pair_g,
                                   wall_g, temperature, wall_temp, heat_flow):
    """:func:`integrate_explicit_heat` on conductances computed once
    (:func:`frozen_pipe_conductances`): the packing does not move, so each step's flows are
    the same sums in the same order, the same bits, without the geometry (5 × faster)."""
    n = temperature.shape[0]
    for _ in range(n_steps):
        for i in range(n):
            heat_flow[i] = 0.0
        for i in range(n):
            ti = temperature[i]
            for k in range(start[i], start[i + 1]):
                g = pair_g[k]
                if g == 0.0:
                    continue
                j = nbr[k]
                q = g * (temperature[j] - ti)
                heat_flow[i] += q
                heat_flow[j] -= q
            for w in range(4):
                if wall_g[i, w] != 0.0:
                    heat_flow[i] += wall_g[i, w] * (wall_temp[w] - ti)
        for i in range(n):
            temperature[i] += dt * heat_flow[i] / (mass[i] * heat_capacity)
