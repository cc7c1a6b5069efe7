"""Finite-volume operator of −∇·(K∇T) with a full tensor K per cell (docs/method.md §5, Eq. 1–2).

The semi-discrete system is ``C dT/dt = −A T + b`` with C = diag(ρc_p V). ``A T`` is the heat
leaving each cell through its faces (W per metre of depth) and ``b`` the boundary sources.

Face rules (stated choices):

* Normal part: two-point flux with the normal conductivity averaged harmonically, i.e. the two
  half cells in series, ``G = area / (h_P/(2 K_nn,P) + h_E/(2 K_nn,E))``; exact for a layered
  medium and right for jumps between sub-regions.
* Cross part (K_xy ≠ 0): the tangential gradient at a face is the mean of the two cells'
  central differences (one-sided at insulated, flux or convective sides, using the wall value
  at fixed-temperature sides), times the distance-weighted mean of K_xy. Second order on smooth
  fields; the stencil then has nine points, and for any K_xy ≠ 0 two of its corner couplings
  have the wrong sign (≈ |K_xy|/4 of a face coupling each), so it is not an M-matrix and the
  discrete maximum principle is not guaranteed. The assembly reports the cells concerned and
  the worst ratio of positive couplings to the diagonal (:attr:`Operator.positive_coupling`);
  the solver warns. Overshoots stay small while |K_xy| ≪ √(K_xx K_yy) (tests/fvm).
* Boundaries, per side: ``temperature`` (fixed T̄: normal two-point flux over the half
  cell, tangential gradient zero), ``convective`` (Robin: a temperature
  T∞ behind a surface conductance h, W/(m²K); see below), ``flux`` (q̄ in W/m² into the
  domain) or ``insulated``.
* Convective (Robin) sides: −(K∇T)·n = h (T_w − T∞) at the wall. The film 1/h and the half
  cell (Δ/2)/K_nn between the wall and the cell centre are two resistances in series, so a
  boundary face of area a conducts ``G = a / (1/h + Δ/(2 K_nn))`` = a h / (1 + h Δ/(2 K_nn))
  from T∞ to the cell: the same two-point flux as a fixed-temperature side (its h → ∞ limit),
  exact for a layered medium, and h = 0 is insulated. A temperature T behind a contact
  resistance R (m²K/W) is the same condition with h = 1/R (:meth:`BoundaryCondition.contact`).
  The wall temperature is unknown, so the cross part's tangential gradient is one-sided there,
  as at an insulated side. h may vary along the side (see :class:`BoundaryCondition`).
* Boundary values that vary along a side or in time (:class:`BoundaryCondition`): T̄, T∞ and
  q̄ enter only ``b`` (G·T̄ and q̄·a), never ``A``, so ``b`` is linear in the per-cell
  boundary values: :meth:`Operator.source_at` gives ``b`` at any time from the one matrix
  (nothing is re-factorized). The cross part's tangential gradient at a fixed-temperature
  wall is still taken as zero along the wall, also where T̄ varies along it (a stated
  approximation; exact for diagonal K).

Each interior face flux is added to one cell and subtracted from its neighbour, so the
interior fluxes cancel and the global energy balance holds to round-off.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.sparse as sp

from .grid import Grid

SIDES = ("left", "right", "bottom", "top")
Kind = Literal["temperature", "convective", "flux", "insulated"]
KINDS = ("temperature", "convective", "flux", "insulated")


@dataclass(frozen=True)
class BoundaryCondition:
    """One side: ``temperature`` (value T̄ in K), ``convective`` (value T∞ in K behind the
    surface conductance ``h`` in W/(m²K)), ``flux`` (value in W/m², into Ω) or ``insulated``.

    ``h``: a number, or a sequence of m values along the side (increasing x on the bottom and
    top, increasing y on the left and right): the side is split into m equal segments, as
    sub-region columns split the domain, and each boundary cell takes the value of the segment
    that holds its centre. On a uniform grid a list of one value per boundary cell is one per
    cell.

    ``value``: a number; a sequence along the side (the segment rule of ``h``); or, with
    ``times`` (s, strictly increasing), one entry per time, each a number or a sequence along
    the side (all of one length): piecewise linear in time between the times and constant
    beyond the first and the last. ``value`` may also be given as the mapping
    ``{"times": [...], "values": [...]}`` of a scene file. No expression is evaluated."""

    kind: Kind = "insulated"
    value: float | tuple | Mapping = 0.0  # a Mapping only as given: normalized to a tuple
    h: float | tuple[float, ...] | None = None
    times: tuple[float, ...] | None = None

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"boundary kind must be one of {', '.join(KINDS)}, got "
                             f"{self.kind!r}")
        self._normalize_value()
        if self.kind != "convective":
            if self.h is not None:
                raise ValueError(f"h (W/(m²K)) is for a convective side, not {self.kind!r}")
            return
        if self.h is None:
            raise ValueError("a convective side needs h, W/(m²K)")
        h = np.asarray(self.h, dtype=float)
        if h.ndim > 1 or h.size == 0 or not np.all(np.isfinite(h)) or np.any(h < 0):
            raise ValueError(f"h must be a finite number >= 0 W/(m²K) or a non-empty list of "
                             f"them, got {self.h!r}")
        object.__setattr__(self, "h", float(h) if h.ndim == 0 else tuple(h.tolist()))

    def _normalize_value(self) -> None:
        """value → a float, a tuple along the side, or (with times) a tuple over the times
        of floats or of tuples along the side; refuses what is not finite or consistent."""
        value, times = self.value, self.times
        if isinstance(value, Mapping):
            if times is not None or set(value) != {"times", "values"}:
                raise ValueError("boundary value: a time table is {times, values} (and no "
                                 f"separate times), got {value!r}")
            times, value = value["times"], value["values"]
        try:
            table = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ValueError("boundary value: a number, a list along the side, or per time "
                             f"a number or a list (all of one length), got {value!r}") from None
        if not np.all(np.isfinite(table)):
            raise ValueError(f"boundary value must be finite, got {value!r}")
        if times is None:
            if table.ndim > 1 or table.size == 0:
                raise ValueError("boundary value: a number or a non-empty list along the "
                                 f"side (a table [time][segment] needs times), got {value!r}")
            object.__setattr__(self, "value",
                               float(table) if table.ndim == 0 else tuple(table.tolist()))
            return
        t = np.asarray(times, dtype=float)
        if t.ndim != 1 or t.size == 0 or not np.all(np.isfinite(t)):
            raise ValueError(f"boundary times: a non-empty list of finite times (s), got "
                             f"{times!r}")
        if np.any(np.diff(t) <= 0):
            raise ValueError(f"boundary times must increase strictly, got {t.tolist()}")
        if table.ndim not in (1, 2) or table.shape[0] != t.size or table.size == 0:
            raise ValueError(f"boundary values: one entry per time ({t.size}), each a number "
                             f"or a list along the side, got shape {table.shape}")
        object.__setattr__(self, "times", tuple(t.tolist()))
        object.__setattr__(self, "value", tuple(table.tolist()) if table.ndim == 1 else
                           tuple(tuple(row) for row in table.tolist()))

    def _rows(self) -> np.ndarray:
        """The values as [times (1 without), segments]."""
        table = np.asarray(self.value, dtype=float)
        if self.times is None:
            return np.atleast_1d(table)[None, :]
        return table[:, None] if table.ndim == 1 else table

    @property
    def varies_in_time(self) -> bool:
        """Whether the value changes with time (a time table of unequal entries)."""
        return self.times is not None and bool(np.any(np.ptp(self._rows(), axis=0)))

    @property
    def settled_after(self) -> float:
        """The time (s) after which the value no longer changes (its last time, or 0)."""
        return self.times[-1] if self.varies_in_time and self.times else 0.0

    def value_range(self) -> tuple[float, float]:
        """min and max of the value over the side and all times (linear between the times,
        so the extremes are entries of the table)."""
        rows = self._rows()
        return float(rows.min()), float(rows.max())

    def values_along(self, centres: np.ndarray, lo: float, hi: float,
                     t: float = 0.0) -> np.ndarray:
        """The value at the boundary cells whose centres (m, along the side from ``lo`` to
        ``hi``) are given, at time ``t`` (s): the segment rule of the class docstring."""
        rows = self._rows()
        row = rows[0]
        if self.times is not None and len(self.times) > 1:
            times = self.times
            if t >= times[-1]:
                row = rows[-1]
            elif t > times[0]:
                i = int(np.searchsorted(times, t, side="right")) - 1
                w = (t - times[i]) / (times[i + 1] - times[i])
                row = rows[i] + w * (rows[i + 1] - rows[i])
        return _along(row, centres, lo, hi)

    @classmethod
    def contact(cls, temperature: float, resistance) -> BoundaryCondition:
        """A temperature (K) behind a contact resistance R (m²K/W, a number or a list along
        the side, > 0): the convective kind with h = 1/R."""
        r = np.asarray(resistance, dtype=float)
        if not np.all(r > 0):
            raise ValueError(f"a contact resistance must be > 0 m²K/W, got {resistance!r}")
        h = 1.0 / r
        return cls("convective", temperature, float(h) if h.ndim == 0 else tuple(h.tolist()))

    def conductance_along(self, centres: np.ndarray, lo: float, hi: float) -> np.ndarray:
        """h (W/(m²K)) at the boundary cells whose centres (m, along the side from ``lo`` to
        ``hi``) are given: the segment rule of the class docstring."""
        return _along(np.atleast_1d(np.asarray(self.h, dtype=float)), centres, lo, hi)


def _along(values: np.ndarray, centres: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """m values of equal segments of [lo, hi] at the cell centres (the segment that holds
    each centre)."""
    segment = np.minimum(((centres - lo) / (hi - lo) * values.size).astype(int),
                         values.size - 1)
    return values[segment]


@dataclass(frozen=True)
class _VaryingSide:
    """A side whose value changes in time: what :meth:`Operator.source_at` needs."""

    condition: BoundaryCondition
    along: tuple[np.ndarray, float, float]  # (centres along the side, lo, hi), m
    initial: np.ndarray  # the value at its boundary cells at t = 0
    source: sp.csr_matrix  # [n, cells of the side]: b per unit value at each boundary cell
    faces: slice | None  # its entries of boundary_temperature (temperature, convective)
    area: np.ndarray | None  # a flux side: its faces' areas, m (per m depth)


@dataclass(frozen=True)
class Operator:
    """``A`` (csr, [n, n]), ``b`` (W, [n]) and what is needed for the energy balance."""

    matrix: sp.csr_matrix
    source: np.ndarray
    boundary_conductance: np.ndarray  # W/K per fixed-temperature or convective boundary face
    boundary_cell: np.ndarray  # the cell of each such face
    boundary_temperature: np.ndarray  # K: T̄, or T∞ behind the convective film
    flux_inflow: float  # W, from the flux sides
    monotone: bool
    wrong_sign_cells: np.ndarray  # cells with a positive off-diagonal coupling
    positive_coupling: float  # max over rows of Σ positive off-diagonals / diagonal
    varying: tuple[_VaryingSide, ...] = ()  # the sides whose value changes in time

    # ``source``, ``boundary_temperature`` and ``flux_inflow`` are the values at t = 0; the
    # ``*_at(t)`` methods give them at any time (the same arrays where nothing varies).
    @property
    def varies_in_time(self) -> bool:
        return bool(self.varying)

    def source_at(self, t: float) -> np.ndarray:
        """``b`` (W, [n]) with the boundary values at time ``t`` (s): b(0) plus, per side
        that varies, its linear map times the change of its values since t = 0."""
        if not self.varying:
            return self.source
        b = self.source.copy()
        for side in self.varying:
            b += side.source @ (side.condition.values_along(*side.along, t) - side.initial)
        return b

    def boundary_temperature_at(self, t: float) -> np.ndarray:
        """K per fixed-temperature or convective boundary face at time ``t`` (s)."""
        out = self.boundary_temperature
        for side in self.varying:
            if side.faces is not None:
                out = out.copy() if out is self.boundary_temperature else out
                out[side.faces] = side.condition.values_along(*side.along, t)
        return out

    def flux_inflow_at(self, t: float) -> float:
        """W (per m depth) in through the flux sides at time ``t`` (s)."""
        total = self.flux_inflow
        for side in self.varying:
            if side.area is not None:
                change = side.condition.values_along(*side.along, t) - side.initial
                total += float(change @ side.area)
        return total

    def boundary_heat_flow(self, temperature: np.ndarray, t: float | None = None) -> float:
        """Heat flowing in through the boundary at this temperature field and the boundary
        values at time ``t`` (s; needed where a value varies in time), W (per m depth)."""
        if not self.varying:
            return float(np.sum(self.boundary_conductance
                                * (self.boundary_temperature
                                   - temperature[self.boundary_cell])) + self.flux_inflow)
        if t is None:
            raise ValueError("a boundary value varies in time: boundary_heat_flow needs t (s)")
        return float(np.sum(self.boundary_conductance
                            * (self.boundary_temperature_at(t)
                               - temperature[self.boundary_cell])) + self.flux_inflow_at(t))


def check_conductivity(k: np.ndarray, n: int) -> np.ndarray:
    """K as float [n, 3] (Kxx, Kyy, Kxy), W/(m·K); refuses non-finite or non-SPD tensors."""
    k = np.asarray(k, dtype=float)
    if k.shape == (3,):
        k = np.broadcast_to(k, (n, 3))
    if k.shape != (n, 3):
        raise ValueError(f"conductivity must have shape ({n}, 3) or (3,), got {k.shape}")
    if not np.all(np.isfinite(k)):
        raise ValueError(f"conductivity has non-finite values in cells "
                         f"{np.nonzero(~np.all(np.isfinite(k), axis=1))[0][:10].tolist()}")
    bad = (k[:, 0] <= 0) | (k[:, 1] <= 0) | (k[:, 0] * k[:, 1] - k[:, 2] ** 2 <= 0)
    if np.any(bad):
        raise ValueError(f"conductivity must be symmetric positive definite (Kxx > 0, Kyy > 0, "
                         f"KxxKyy > Kxy²); not in cells {np.nonzero(bad)[0][:10].tolist()}")
    return np.ascontiguousarray(k)


def _tangential_gradient(grid: Grid, bcs: dict, axis: int, values: dict):
    """Cell-centred ∂T/∂(axis) as (sparse [n, n], boundary vector [n], wall terms): G T + g,
    with ``values`` the fixed-temperature sides' T̄ per boundary cell (K) and the wall terms
    {side: (cells, c)} the part g[cells] = c·T̄ of each such side."""
    nx, ny = grid.nx, grid.ny
    idx = np.arange(grid.n).reshape(ny, nx)
    if axis == 0:
        coords, lo_side, hi_side = grid.xc, "left", "right"
        faces = grid.x_faces
        lines = idx  # rows: along x
    else:
        coords, lo_side, hi_side = grid.yc, "bottom", "top"
        faces = grid.y_faces
        lines = idx.T  # rows: along y
    m = coords.size
    rows, cols, vals = [], [], []
    g = np.zeros(grid.n)
    wall: dict = {}
    if m == 1:
        return sp.csr_matrix((grid.n, grid.n)), g, wall
    for k in range(m):
        cells = lines[:, k]
        lo_fixed = bcs[lo_side].kind == "temperature"
        hi_fixed = bcs[hi_side].kind == "temperature"
        if 0 < k < m - 1:
            a, b_, da, db = lines[:, k - 1], lines[:, k + 1], coords[k - 1], coords[k + 1]
            h = db - da
            rows += [cells, cells]
            cols += [b_, a]
            vals += [np.full(cells.size, 1 / h), np.full(cells.size, -1 / h)]
            continue
        if k == 0:
            other, x_other = lines[:, 1], coords[1]
            if lo_fixed:
                h = x_other - faces[0]
                rows.append(cells)
                cols.append(other)
                vals.append(np.full(cells.size, 1 / h))
                g[cells] -= values[lo_side] / h
                wall[lo_side] = (cells, -1 / h)
            else:
                h = x_other - coords[0]
                rows += [cells, cells]
                cols += [other, cells]
                vals += [np.full(cells.size, 1 / h), np.full(cells.size, -1 / h)]
        else:
            other, x_other = lines[:, m - 2], coords[m - 2]
            if hi_fixed:
                h = faces[-1] - x_other
                rows.append(cells)
                cols.append(other)
                vals.append(np.full(cells.size, -1 / h))
                g[cells] += values[hi_side] / h
                wall[hi_side] = (cells, 1 / h)
            else:
                h = coords[m - 1] - x_other
                rows += [cells, cells]
                cols += [cells, other]
                vals += [np.full(cells.size, 1 / h), np.full(cells.size, -1 / h)]
    matrix = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                           shape=(grid.n, grid.n))
    return matrix, g, wall


def assemble(grid: Grid, conductivity: np.ndarray, bcs: dict) -> Operator:
    """Assemble ``A`` and ``b`` for K (W/(m·K), [n, 3] or [3]) and the four sides' conditions."""
    missing = set(SIDES) - set(bcs)
    if missing:
        raise ValueError(f"boundary conditions missing for {sorted(missing)}")
    k = check_conductivity(conductivity, grid.n)
    nx, ny, n = grid.nx, grid.ny, grid.n
    kxx, kyy, kxy = (k[:, c].reshape(ny, nx) for c in range(3))
    dx, dy = grid.dx, grid.dy
    idx = np.arange(n).reshape(ny, nx)
    faces = []  # (P cells, E cells, normal conductances G): A += G (e_P − e_E)(e_P − e_E)ᵀ
    cross = []  # (Dᵀ, weights, averaging [faces, n], gradient (G, g, wall terms))
    source = np.zeros(n)
    along_y = (grid.yc, grid.y_faces[0], grid.y_faces[-1])
    along_x = (grid.xc, grid.x_faces[0], grid.x_faces[-1])
    side_along = {"left": along_y, "right": along_y, "bottom": along_x, "top": along_x}
    values = {side: bcs[side].values_along(*side_along[side]) for side in SIDES
              if bcs[side].kind != "insulated"}  # per boundary cell, at t = 0
    # ---- interior x-faces: between (j, i) and (j, i + 1)
    if nx > 1:
        p, e = idx[:, :-1].ravel(), idx[:, 1:].ravel()
        hp, he = np.broadcast_to(dx[:-1], (ny, nx - 1)).ravel(), np.broadcast_to(
            dx[1:], (ny, nx - 1)).ravel()
        area = np.repeat(dy, nx - 1)
        g_n = area / (hp / (2 * kxx[:, :-1].ravel()) + he / (2 * kxx[:, 1:].ravel()))
        faces.append((p, e, g_n))
        kxy_f = (hp * kxy[:, :-1].ravel() + he * kxy[:, 1:].ravel()) / (hp + he)
        if np.any(kxy_f != 0):
            cross.append((_difference(p, e, n), area * kxy_f, _average(p, e, n),
                          _tangential_gradient(grid, bcs, 1, values)))
    # ---- interior y-faces: between (j, i) and (j + 1, i)
    if ny > 1:
        p, e = idx[:-1, :].ravel(), idx[1:, :].ravel()
        hp = np.repeat(dy[:-1], nx)
        he = np.repeat(dy[1:], nx)
        area = np.broadcast_to(dx, (ny - 1, nx)).ravel()
        g_n = area / (hp / (2 * kyy[:-1, :].ravel()) + he / (2 * kyy[1:, :].ravel()))
        faces.append((p, e, g_n))
        kxy_f = (hp * kxy[:-1, :].ravel() + he * kxy[1:, :].ravel()) / (hp + he)
        if np.any(kxy_f != 0):
            cross.append((_difference(p, e, n), area * kxy_f, _average(p, e, n),
                          _tangential_gradient(grid, bcs, 0, values)))
    matrix = sp.csr_matrix((n, n))
    for d, w, avg, (grad, g_bc, _) in cross:
        # heat leaving P through the face: −area·K_xy,f·(∂T/∂t)_f, with (∂T/∂t)_f = avg(G T + g)
        matrix = matrix - d.T @ sp.diags(w) @ avg @ grad
        source += d.T @ (w * (avg @ g_bc))
    # ---- boundary faces
    b_cond, b_cell, b_temp = [], [], []
    flux_in = 0.0
    varying = []
    faces_so_far = 0
    sides = {"left": (idx[:, 0], dy, dx[0], kxx[:, 0], along_y),
             "right": (idx[:, -1], dy, dx[-1], kxx[:, -1], along_y),
             "bottom": (idx[0, :], dx, dy[0], kyy[0, :], along_x),
             "top": (idx[-1, :], dx, dy[-1], kyy[-1, :], along_x)}
    diag = np.zeros(n)
    for side, (cells, area, h, k_nn, along) in sides.items():
        bc = bcs[side]
        if bc.kind in ("temperature", "convective"):
            g = area / (0.5 * h / k_nn)  # the half cell, wall to centre
            if bc.kind == "convective":  # and the film 1/h in series: a h / (1 + h Δ/(2K))
                film = bc.conductance_along(*along)
                g = area * film / (1.0 + film * 0.5 * h / k_nn)
            diag[cells] += g
            source[cells] += g * values[side]
            b_cond.append(g)
            b_cell.append(cells)
            b_temp.append(values[side].copy())
            if bc.varies_in_time:
                varying.append(_VaryingSide(
                    bc, along, values[side], _boundary_map(n, cells, g, side, cross),
                    slice(faces_so_far, faces_so_far + cells.size), None))
            faces_so_far += cells.size
        elif bc.kind == "flux":
            source[cells] += values[side] * area
            flux_in += float(bc.value * area.sum()) if isinstance(bc.value, float) \
                else float(values[side] @ area)
            if bc.varies_in_time:
                varying.append(_VaryingSide(bc, along, values[side],
                                            _boundary_map(n, cells, area, side, []), None,
                                            np.asarray(area, dtype=float)))
    def cat(parts, dtype=float):
        return np.concatenate(parts) if parts else np.zeros(0, dtype)

    # the two-point fluxes and the boundary conductances in one COO build (duplicates add)
    cells = np.arange(n)
    normal = sp.csr_matrix(
        (cat([v for p, e, g in faces for v in (g, g, -g, -g)] + [diag]),
         (cat([r for p, e, g in faces for r in (p, e, p, e)] + [cells], np.int64),
          cat([c for p, e, g in faces for c in (p, e, e, p)] + [cells], np.int64))),
        shape=(n, n))
    matrix = (normal + matrix).tocsr() if cross else normal
    matrix.eliminate_zeros()
    if cross:  # only the cross fluxes can put positive couplings off the diagonal
        off = matrix - sp.diags(matrix.diagonal())
        scale = np.abs(matrix.diagonal()).max()
        coo = off.tocoo()
        positive = coo.data > 1e-12 * scale
        wrong = np.unique(coo.row[positive])
        row_positive = np.bincount(coo.row[positive], coo.data[positive], n)
        worst = float(np.max(row_positive / matrix.diagonal())) if wrong.size else 0.0
    else:
        wrong, worst = np.zeros(0, np.int64), 0.0

    return Operator(matrix=matrix, source=source, boundary_conductance=cat(b_cond),
                    boundary_cell=cat(b_cell, np.int64).astype(np.int64),
                    boundary_temperature=cat(b_temp), flux_inflow=flux_in,
                    monotone=wrong.size == 0, wrong_sign_cells=wrong, positive_coupling=worst,
                    varying=tuple(varying))


def _boundary_map(n: int, cells: np.ndarray, weight: np.ndarray, side: str,
                  cross: list) -> sp.csr_matrix:
    """[n, cells of the side]: how ``b`` depends on the value at each boundary cell of
    ``side`` — ``weight`` (the face's G, or its area for a flux) at its own cell, and, at a
    fixed-temperature side, the cross fluxes through the tangential gradients that use T̄."""
    m = cells.size
    columns = np.arange(m)
    out = sp.csr_matrix((np.asarray(weight, dtype=float) * np.ones(m), (cells, columns)),
                        shape=(n, m))
    for d, w, avg, (_, _, wall) in cross:
        if side in wall:
            wall_cells, c = wall[side]
            e = sp.csr_matrix((np.full(m, c), (wall_cells, columns)), shape=(n, m))
            out = out + d.T @ (sp.diags(w) @ (avg @ e))
    return out.tocsr()


def _difference(p: np.ndarray, e: np.ndarray, n: int) -> sp.csr_matrix:
    """[faces, n]: (D T)_f = T_P − T_E."""
    m = p.size
    rows = np.concatenate([np.arange(m), np.arange(m)])
    return sp.csr_matrix((np.concatenate([np.ones(m), -np.ones(m)]),
                          (rows, np.concatenate([p, e]))), shape=(m, n))


def _average(p: np.ndarray, e: np.ndarray, n: int) -> sp.csr_matrix:
    """[faces, n]: the mean of the two cells' values."""
    m = p.size
    rows = np.concatenate([np.arange(m), np.arange(m)])
    return sp.csr_matrix((np.full(2 * m, 0.5), (rows, np.concatenate([p, e]))), shape=(m, n))
