"""Transient heat diffusion ρc_p ∂T/∂t = ∇·(K∇T) on a rectilinear grid (docs/method.md §5, Eq. 1).

``C dT/dt = −A T + b`` (:mod:`.operators`) is integrated with implicit Euler (the method, first
order, L-stable, monotone for an M-matrix A), Crank–Nicolson (second order, A-stable, may
ring at t = 0 on a jump) or BDF2 (second order, L-stable, one Euler start-up step). The
matrix of each scheme is factorized once (SuperLU) while K and dt stay fixed; a step is one
back-substitution. For grids too large to factorize, ``linear_solver="amg"`` uses conjugate
gradients (symmetric A: diagonal K) or GMRES, preconditioned by smoothed-aggregation
algebraic multigrid (pyamg), warm-started from the last step.

A boundary value that varies in time changes only ``b`` (:meth:`.Operator.source_at`), never
the matrix: implicit Euler and BDF2 take b at the step's end t^{n+1}, Crank–Nicolson
(b(t^n) + b(t^{n+1}))/2, and the error controller each of its Euler solves at that solve's
own end time; the factors are kept. Such a run steps with SuperLU (not the banded fast path,
whose compiled loop takes one b).
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from grainheat.services import stepping

from .cholesky import bandwidth_order, cholesky_band, strictly_diagonally_dominant
from .cholesky import march as cholesky_march
from .grid import Grid
from .operators import BoundaryCondition, Operator, assemble

log = logging.getLogger(__name__)

SCHEMES = ("euler", "crank-nicolson", "bdf2")


@dataclass
class SolverStats:
    """Counters of what the solver did, and the time in each part, s."""

    assemblies: int = 0
    factorizations: int = 0
    steps: int = 0
    time_assembly: float = 0.0
    time_factorization: float = 0.0
    time_steps: float = 0.0
    warnings: list = field(default_factory=list)


class TransientSolver:
    """Time stepping of the heat equation with a per-cell K.

    Args:
        grid: the grid. rho_cp: ρ c_p per cell, J/(m³·K), [n] or scalar.
        conductivity: K per cell (Kxx, Kyy, Kxy), W/(m·K), [n, 3] or [3].
        bcs: {"left"|"right"|"bottom"|"top": BoundaryCondition}.
        temperature: initial T, K, [n] or scalar. dt: s. scheme: one of SCHEMES.
    """

    operator: Operator  # assembled by set_conductivity

    def __init__(self, grid: Grid, rho_cp, conductivity, bcs: dict[str, BoundaryCondition],
                 temperature, dt: float, scheme: str = "euler", linear_solver: str = "splu",
                 heat_source=0.0):
        if scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {SCHEMES}, got {scheme!r}")
        if linear_solver not in ("splu", "amg"):
            raise ValueError(f"linear_solver must be splu or amg, got {linear_solver!r}")
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a finite number > 0 s, got {dt}")
        self.grid, self.bcs, self.dt, self.scheme = grid, dict(bcs), float(dt), scheme
        self.linear_solver = linear_solver
        rho_cp = np.broadcast_to(np.asarray(rho_cp, dtype=float), (grid.n,)).copy()
        if not np.all(np.isfinite(rho_cp)) or np.any(rho_cp <= 0):
            raise ValueError("rho_cp must be finite and > 0 J/(m³·K) in every cell")
        self.capacity = rho_cp * grid.volumes  # J/K per cell
        q = np.broadcast_to(np.asarray(heat_source, dtype=float), (grid.n,))
        if not np.all(np.isfinite(q)):
            raise ValueError("heat_source must be finite (W/m³)")
        self.volume_source = q * grid.volumes  # W per cell
        t0 = np.broadcast_to(np.asarray(temperature, dtype=float), (grid.n,)).copy()
        if not np.all(np.isfinite(t0)):
            raise ValueError("the initial temperature must be finite")
        self.temperature = t0
        self._previous: np.ndarray | None = None
        self.time = 0.0
        self.stats = SolverStats()
        self.conductivity = np.full((0, 3), np.nan)  # set by set_conductivity below
        self._solvers: dict = {}
        self._banded = None
        self.set_conductivity(conductivity)

    # ------------------------------------------------------------------ K updates
    def set_conductivity(self, conductivity) -> bool:
        """Use a new K field; re-assembles and re-factorizes only if K changed. Returns changed."""
        k = np.broadcast_to(np.asarray(conductivity, dtype=float), (self.grid.n, 3)).copy()
        if np.array_equal(k, self.conductivity):
            return False
        t0 = time.perf_counter()
        self.operator = assemble(self.grid, k, self.bcs)
        self.conductivity = k
        self.stats.assemblies += 1
        self.stats.time_assembly += time.perf_counter() - t0
        if not self.operator.monotone:
            message = (f"K_xy makes the scheme non-monotone in "
                       f"{self.operator.wrong_sign_cells.size} cells (positive couplings up to "
                       f"{self.operator.positive_coupling:.2%} of the diagonal): the solution "
                       "may overshoot its bounds there, the more as |K_xy| nears sqrt(Kxx Kyy)")
            log.warning(message)
            self.stats.warnings.append(message)
        self._solvers = {}
        self._banded = None
        self._check_ringing()
        return True

    def prepare(self) -> None:
        """Factorize now what the next fixed steps will use (the banded factors of implicit
        Euler, else the SuperLU factors of the scheme), so an online update's cost is
        counted where it happens. Error-controlled runs factorize per step size instead."""
        if self._banded_factor() is None:
            self._solver(1.0)
            if self.scheme == "bdf2":
                self._solver(1.5)

    def crank_nicolson_limit(self) -> float:
        """The largest dt (s) at which Crank–Nicolson damps every mode without a change of
        sign: its amplification (1 − λdt/2)/(1 + λdt/2) turns negative for λdt > 2, so
        dt ≤ 2/λmax, with λmax of C⁻¹A bounded from above by Gershgorin's row sums (a safe,
        at most about twice too strict, limit)."""
        matrix = abs(self.operator.matrix).tocsr()
        lam = float(np.max(np.asarray(matrix.sum(axis=1)).ravel() / self.capacity))
        return 2.0 / lam if lam > 0 else float("inf")

    def _check_ringing(self) -> None:
        """Crank–Nicolson beyond its oscillation-free limit warns (it is not L-stable: the
        stiff modes of a jump alternate in sign and decay slowly), suggesting BDF2 or
        implicit Euler."""
        if self.scheme != "crank-nicolson":
            return
        limit = self.crank_nicolson_limit()
        if self.dt > limit:
            message = (f"Crank–Nicolson at dt = {self.dt:g} s is beyond its oscillation-free "
                       f"limit {limit:.3g} s for this scene's stiffest mode: the answer may "
                       "ring (overshoot, alternate in sign); use scheme = 'bdf2' or 'euler', "
                       f"or dt <= {limit:.3g} s")
            if message not in self.stats.warnings:
                log.warning(message)
                self.stats.warnings.append(message)

    def _solver(self, scale: float):
        """A solve function for (scale·C/dt + θA) with θ = 1/2 for Crank–Nicolson, else 1."""
        key = scale
        if key not in self._solvers:
            theta = 0.5 if self.scheme == "crank-nicolson" else 1.0
            matrix = (sp.diags(scale * self.capacity / self.dt)
                      + theta * self.operator.matrix).tocsc()
            t0 = time.perf_counter()
            if self.linear_solver == "splu":
                self._solvers[key] = spla.splu(matrix).solve
            else:
                self._solvers[key] = _krylov(matrix, symmetric=not np.any(self.conductivity[:, 2]))
            self.stats.factorizations += 1
            self.stats.time_factorization += time.perf_counter() - t0
        return self._solvers[key]

    # ------------------------------------------------------------------ stepping
    def step(self) -> np.ndarray:
        """Advance one step; returns the new temperature (K, [n])."""
        t0 = time.perf_counter()
        c_dt = self.capacity / self.dt
        operator = self.operator
        if not operator.varies_in_time:
            b = operator.source + self.volume_source
        elif self.scheme == "crank-nicolson":  # the trapezoid rule of b as of A T
            b = 0.5 * (operator.source_at(self.time) + operator.source_at(self.time + self.dt)) \
                + self.volume_source
        else:  # implicit Euler and BDF2: b at the new time
            b = operator.source_at(self.time + self.dt) + self.volume_source
        t_now = self.temperature
        if self.scheme == "euler" or (self.scheme == "bdf2" and self._previous is None):
            t_next = self._solver(1.0)(c_dt * t_now + b)
        elif self.scheme == "bdf2":
            previous = self._previous
            assert previous is not None  # BDF2 past its first (implicit Euler) step
            t_next = self._solver(1.5)(c_dt * (2.0 * t_now - 0.5 * previous) + b)
        else:
            rhs = c_dt * t_now - 0.5 * (self.operator.matrix @ t_now) + b
            t_next = self._solver(1.0)(rhs)
        self._previous, self.temperature = t_now, t_next
        self.time += self.dt
        self.stats.steps += 1
        self.stats.time_steps += time.perf_counter() - t0
        if not np.all(np.isfinite(t_next)):
            raise FloatingPointError(f"non-finite temperature at t = {self.time} s")
        return t_next

    def set_capacity(self, rho_cp) -> bool:
        """Use a new ρ c_p field (J/(m³·K)); re-factorizes only if it changed."""
        capacity = np.broadcast_to(np.asarray(rho_cp, dtype=float), (self.grid.n,)) \
            * self.grid.volumes
        if np.array_equal(capacity, self.capacity):
            return False
        if not np.all(np.isfinite(capacity)) or np.any(capacity <= 0):
            raise ValueError("rho_cp must be finite and > 0 J/(m³·K) in every cell")
        self.capacity = capacity
        self._solvers = {}
        self._banded = None
        self._check_ringing()
        return True

    def march(self, n_steps: int, probe_cells=(), snapshot_steps=()) -> dict:
        """Advance ``n_steps`` steps, recording after each step the probe cells and the mean
        temperature, and the whole field after the (1-based) ``snapshot_steps``.

        Implicit Euler with a strictly diagonally dominant, narrow-band matrix (diagonal K)
        runs in one compiled call (:mod:`.banded`); anything else steps with :meth:`step`.
        Returns {"probes": [n_steps, p], "mean": [n_steps], "snapshots": [k, n]}.
        """
        probe_cells = np.asarray(probe_cells, dtype=np.int64)
        snapshot_steps = np.asarray(sorted(snapshot_steps), dtype=np.int64)
        banded = self._banded_factor()
        t0 = time.perf_counter()
        if banded is None:
            probes = np.empty((n_steps, probe_cells.size))
            mean = np.empty(n_steps)
            snapshots = np.empty((snapshot_steps.size, self.grid.n))
            wanted = {int(s): k for k, s in enumerate(snapshot_steps)}
            for step in range(n_steps):
                self.step()
                probes[step] = self.temperature[probe_cells]
                mean[step] = self.mean_temperature()
                if step + 1 in wanted:
                    snapshots[wanted[step + 1]] = self.temperature
            return {"probes": probes, "mean": mean, "snapshots": snapshots}
        perm, inverse, factors = banded
        temperature = self.temperature[perm].copy()
        probes = np.empty((n_steps, probe_cells.size))
        mean = np.empty(n_steps)
        snapshots = np.empty((snapshot_steps.size, self.grid.n))
        recording = (inverse[probe_cells], self.grid.volumes[perm], probes, mean,
                     snapshot_steps, snapshots)
        c_dt = (self.capacity / self.dt)[perm]
        source = (self.operator.source + self.volume_source)[perm]
        if isinstance(factors, np.ndarray):  # symmetric: LAPACK's Cholesky, no numba
            cholesky_march(n_steps, factors, c_dt, source, temperature, *recording)
        else:
            from .banded import march  # noqa: PLC0415 (start-up of fvm run: numba, only for the banded LU)

            lower, upper, inv_diag = factors
            march(n_steps, lower, upper, inv_diag, c_dt, source, temperature, *recording)
        self._previous = None
        self.temperature = temperature[inverse]
        self.time += n_steps * self.dt
        self.stats.steps += n_steps
        self.stats.time_steps += time.perf_counter() - t0
        if not np.all(np.isfinite(self.temperature)):
            raise FloatingPointError(f"non-finite temperature at t = {self.time} s")
        return {"probes": probes, "mean": mean, "snapshots": snapshots[:, inverse]}

    def integrate_adaptive(self, duration: float, tolerance: float, output_times=(),
                           probe_cells=(), first_step: float | None = None,
                           steady_stop: bool = True) -> dict:
        """Advance ``duration`` s with error-controlled steps (local error ≤ ``tolerance`` K
        per step; :func:`grainheat.services.stepping.integrate_adaptive`, whatever
        ``scheme`` says), hitting ``output_times`` (s from now) exactly.

        Returns {"times": accepted step times from now [m], "probes": [m, p], "mean": [m],
        "snapshots": {output time or the end: T [n]}, "counts": steps, rejections, solves,
        factorizations, the steady-state stop}.
        """
        probe_cells = np.asarray(probe_cells, dtype=np.int64)
        stats = self.stats

        def factor(h: float):
            t0 = time.perf_counter()
            solve = spla.splu((sp.diags(self.capacity) + h * self.operator.matrix).tocsc()).solve
            stats.factorizations += 1
            stats.time_factorization += time.perf_counter() - t0
            return solve

        times, probes, mean = [], [], []

        def observe(t: float, state: np.ndarray) -> None:
            times.append(t)
            probes.append(state[probe_cells])
            mean.append(float(self.grid.volumes @ state / self.grid.volumes.sum()))

        t0, factoring = time.perf_counter(), stats.time_factorization
        if self.operator.varies_in_time:
            start, operator = self.time, self.operator
            result = stepping.integrate_adaptive(
                factor, self.capacity,
                lambda t: operator.source_at(start + t) + self.volume_source,
                self.temperature, duration, tolerance, output_times, first_step=first_step,
                steady_stop=steady_stop, settled=self.boundary_settled_after() - start,
                landings=[t - start for t in self.boundary_times()
                          if 0 < t - start < duration], observe=observe)
        else:
            result = stepping.integrate_adaptive(factor, self.capacity,
                                                 self.operator.source + self.volume_source,
                                                 self.temperature, duration, tolerance,
                                                 output_times, first_step=first_step,
                                                 steady_stop=steady_stop, observe=observe)
        self.temperature = result.states[-1].copy()
        self._previous = None
        self.time += duration
        stats.steps += result.steps
        stats.time_steps += time.perf_counter() - t0 - (stats.time_factorization - factoring)
        if not np.all(np.isfinite(self.temperature)):
            raise FloatingPointError(f"non-finite temperature at t = {self.time} s")
        return {"times": np.array(times),
                "probes": np.array(probes, dtype=float).reshape(len(times), probe_cells.size),
                "mean": np.array(mean),  # result.times: the output times and the end
                "snapshots": {float(t): state for t, state in zip(result.times, result.states)},
                "counts": result.counts()}

    def _banded_factor(self):
        """(perm, inverse, lower, upper, 1/diag) for the fast path, or None where it does not
        apply."""
        if self.scheme != "euler" or self.linear_solver != "splu" \
                or self.operator.varies_in_time:  # the compiled loop takes one b
            return None
        if self._banded is None:
            grid = self.grid
            width = min(grid.nx, grid.ny) + (1 if np.any(self.conductivity[:, 2]) else 0)
            matrix = sp.diags(self.capacity / self.dt) + self.operator.matrix
            if width > 64 or not strictly_diagonally_dominant(matrix):
                self._banded = False
                return None
            t0 = time.perf_counter()
            perm = bandwidth_order(grid.nx, grid.ny)
            inverse = np.argsort(perm)
            permuted = matrix.tocsr()[perm][:, perm]
            factors = None
            if abs(permuted - permuted.T).max() <= 1e-14 * abs(permuted).max():
                factors = cholesky_band(permuted, width)  # LAPACK, nothing to compile
            if factors is None:
                from .banded import band_lu, split_factors, to_band  # noqa: PLC0415 (start-up of fvm run: numba, only for the banded LU)

                band = to_band(permuted, width)
                band_lu(band, width)
                factors = split_factors(band, width)
                _load_march(*factors)  # the compiled loop's one-off load counts as set-up
            self._banded = (perm, inverse, factors)
            self.stats.factorizations += 1
            self.stats.time_factorization += time.perf_counter() - t0
        return self._banded or None

    def boundary_settled_after(self) -> float:
        """The time (s) after which no boundary value changes any more (0 if none does)."""
        return max([bc.settled_after for bc in self.bcs.values()], default=0.0)

    def boundary_times(self) -> list[float]:
        """The times (s) of the boundary values' tables that vary in time: their kinks."""
        return sorted({t for bc in self.bcs.values() if bc.varies_in_time
                       for t in bc.times or ()})

    def stored_heat(self, reference: np.ndarray) -> float:
        """Σ C (T − T_ref), J per metre of depth."""
        return float(self.capacity @ (self.temperature - reference))

    def mean_temperature(self) -> float:
        """Volume-weighted mean temperature, K."""
        v = self.grid.volumes
        return float(v @ self.temperature / v.sum())


def _load_march(lower, upper, inv_diag) -> None:
    """Call the compiled march for zero steps (loads it from numba's cache)."""
    from .banded import march  # noqa: PLC0415 (start-up of fvm run: numba, only for the banded LU)

    n = inv_diag.shape[0]
    march(0, lower, upper, inv_diag, np.ones(n), np.zeros(n), np.zeros(n),
          np.zeros(0, np.int64), np.ones(n), np.zeros((0, 0)), np.zeros(0),
          np.zeros(0, np.int64), np.zeros((0, n)))


def solve_steady(grid: Grid, conductivity, bcs: dict[str, BoundaryCondition],
                 heat_source=0.0) -> np.ndarray:
    """Steady state A T = b + q V (K, [n]); q the heat source, W/m³ ([n] or scalar)."""
    operator = assemble(grid, conductivity, bcs)
    q = np.broadcast_to(np.asarray(heat_source, dtype=float), (grid.n,)) * grid.volumes
    return spla.spsolve(operator.matrix.tocsc(), operator.source + q)


def _krylov(matrix: sp.csc_matrix, symmetric: bool, rtol: float = 1e-10):
    """An AMG-preconditioned Krylov solve (relative residual ``rtol``), warm-started."""
    import pyamg  # noqa: PLC0415 (start-up of fvm run: ~40 ms, only for linear_solver="amg")

    csr = matrix.tocsr()
    hierarchy = pyamg.smoothed_aggregation_solver(csr, symmetry="symmetric" if symmetric
                                                  else "nonsymmetric")
    accel = "cg" if symmetric else "gmres"
    last = {"x": None}

    def solve(rhs):
        residuals = []
        x = hierarchy.solve(rhs, x0=last["x"], tol=rtol, accel=accel, maxiter=500,
                            residuals=residuals)
        if residuals and residuals[-1] > rtol * max(np.linalg.norm(rhs), 1e-300) * 10:
            raise RuntimeError(f"AMG-{accel} did not converge: residual {residuals[-1]:.3g}")
        last["x"] = x
        return x

    return solve
