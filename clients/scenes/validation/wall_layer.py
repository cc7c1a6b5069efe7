"""The heated wall's layer as a homogenized contact resistance (docs/method.md §6, issue 22).

Next to a flat wall the packing is not the bulk: the solid fraction dips within a disk
radius of it and the heat enters through the wall contacts (Eq. 11 with the centre-to-wall
distance). The continuum has no such layer; its K maps run up to the wall. The rule measures
it from two steady solves of the same box with 1 K across it (bottom wall at 1 K, top at 0,
the lateral walls insulated):

* the contact network of the packing (the disks' pipe conductances, Eq. 10–11, and the two
  walls' contacts), heat flow q_net (W/m);
* the continuum (:func:`..fvm.solver.solve_steady`) with the same sub-region K maps on the same
  grid as the transient runs, both walls held, heat flow q_fvm (W/m).

Each carries 1 K across the box width W, so W/q is each model's resistance per unit wall area
(m²K/W). Up to a plane at depth y₁ from the heated wall a model's resistance is
(1 − T̄)/q'', T̄ the area-weighted mean temperature of the same disks (centres within one mean
diameter of the plane; the continuum's field interpolated to their centres) and q'' = q/W.
The heated wall's layer is the difference

    R_wall = (1 − T̄_net)/q''_net − (1 − T̄_fvm)/q''_fvm,   y₁ = DEPTH_DIAMETERS mean diameters,

over the whole wall (rule "layer") or per sub-region column (rule "columns", each column's
band over the whole wall's flux), and the heated wall becomes 100 K behind it, a Robin side
with h = 1/R_wall. The continuum's own resistance from its wall to y₁, its half cell
included, is inside (1 − T̄_fvm)/q''_fvm and is taken out once: never counted twice (a Robin
side with the raw wall-contact conductance ΣG_w/W adds the disks' centre-to-wall layer on top
of the half cell that already stands for it).

Taken up to the other wall, the same difference is the whole box's excess
R_ex = W/q_net − W/q_fvm: both walls' layers and everything between them, in particular the
few % by which Eq. 17 over-conducts the bulk network (§6), distributed over the height. Split
equally between the two flat walls (same law, same packing) it is rule "half_excess",
R_ex/2; it is mostly that bulk share, and over-corrects the transient (docs/method.md §6).
:func:`measure` reports R_ex and the bulk K (the network's gradient in the middle of the box
against Eq. 17 over the same window) alongside.

Check on a lattice (tests/validation/test_wall_layer.py): N rows of equal disks at spacing a
between two flat walls at the centre-to-wall distance h, pipe conductance G per disk–disk and
G_w per wall contact: per unit area the network's column resistance is a (2/G_w + (N−1)/G),
row i at 1 − q'' (a/G_w + i a/G), and the continuum's ((N−1)a + 2h)/K, so with K = G (the bulk
network's) R_ex = 2 (a/G_w − h/G) and the layer up to any row a/G_w − h/G, zero where the wall
is the lattice's mirror plane (h = a/2, G_w = 2G).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from grainheat.clients.fvm.grid import Grid
from grainheat.clients.fvm.operators import BoundaryCondition
from grainheat.clients.fvm.solver import solve_steady
from grainheat.services.dem.thermal import FrozenNetwork, contact_graph
from grainheat.services.rve.heating import active_disks
from grainheat.services.rve.subregions import homogenize_subregions

BOTTOM, TOP = 2, 3  # the walls' indices (x_lo, x_hi, y_lo, y_hi)
HELD = 1e9  # W/(m²K): the largest h a scene takes, a held wall in effect
DEPTH_DIAMETERS = 2.0  # the heated wall's layer ends this many mean diameters from it


@dataclass(frozen=True)
class WallLayer:
    """The rules' numbers (module docstring). Resistances in m²K/W, flows in W/m for 1 K."""

    excess_resistance: float  # R_ex = W/q_net − W/q_fvm: both walls' layers and the bulk
    layer_resistance: float  # the heated wall's layer up to the plane at depth
    depth: float  # m
    network_flow: float  # q_net, W/m
    continuum_flow: float  # q_fvm, W/m
    width: float  # W, m
    wall_contact_conductance: tuple[float, float]  # ΣG_w/W of the bottom and top wall, W/(m²K)
    column_layer: tuple[float, ...] = ()  # the layer's R per sub-region column
    bulk: dict | None = None  # the bulk network's K against Eq. 17's (see measure)
    rule: str = "layer"  # the heated wall's R: "layer", "columns" (the layer's per column)
    # or "half_excess" (R_ex / 2)

    @property
    def resistance(self) -> float:
        """R_wall of the heated wall by ``rule`` (with "columns": their mean), m²K/W."""
        if self.rule == "half_excess":
            return 0.5 * self.excess_resistance
        if self.rule == "columns":
            return float(np.mean(self.column_layer))
        return self.layer_resistance

    @property
    def conductance(self) -> float | list[float]:
        """h_wall = 1/R_wall, W/(m²K), a list along the wall with "columns"; a column (or
        the wall) with R ≤ 0 gets HELD, a fixed temperature in effect (the continuum's own
        layer already resists as much as the network's there), and no h exceeds it."""
        r = np.asarray(self.column_layer if self.rule == "columns" else self.resistance)
        h = np.where(r > 0, np.minimum(1.0 / np.where(r > 0, r, 1.0), HELD), HELD)
        return h.tolist() if h.ndim else float(h)

    def summary(self) -> dict:
        out = asdict(self)
        out.update(resistance=self.resistance, conductance=self.conductance,
                   wall_contact_conductance=list(self.wall_contact_conductance),
                   column_layer=list(self.column_layer))
        return out


def subregion_cells(grid: Grid, table: np.ndarray) -> np.ndarray:
    """Sub-region table [rows, columns, ...] (row 0 at the bottom) → per cell [n, ...]: a cell
    takes the sub-region that holds its centre, the scene's own rule (clients/fvm/scene.py)."""
    rows, cols = table.shape[:2]
    x, y = grid.centres()
    lx, ly = grid.x_faces[-1] - grid.x_faces[0], grid.y_faces[-1] - grid.y_faces[0]
    ci = np.minimum(((x - grid.x_faces[0]) / lx * cols).astype(int), cols - 1)
    rj = np.minimum(((y - grid.y_faces[0]) / ly * rows).astype(int), rows - 1)
    return table[rj, ci]


def network_vertical_solve(x: np.ndarray, radius: np.ndarray, walls: np.ndarray,
                           pairs: np.ndarray, conductivity: float):
    """The steady network, bottom wall at 1 K, top at 0, lateral walls insulated: (disk
    temperatures K [n], the graph). x m [n, 2], radius m [n], walls (x_lo, x_hi, y_lo, y_hi)
    m, pairs the candidate disk pairs [m, 2], conductivity k W/(m·K)."""
    temperature = np.zeros(4)
    temperature[BOTTOM] = 1.0
    fixed = np.zeros(4, bool)
    fixed[[BOTTOM, TOP]] = True
    graph = contact_graph(x, radius, np.ones(len(radius)), walls, temperature, fixed,
                          conductivity, 1.0, pairs)
    net = FrozenNetwork(graph)
    # rattlers have no conductance: a tiny diagonal keeps the matrix regular (their T = 0)
    t = spla.spsolve((net.laplacian + 1e-12 * sp.eye(graph.n)).tocsc(), net.source)
    return t, graph


def continuum_vertical_solve(grid: Grid, k_cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The continuum with the bottom at 1 K, the top at 0 and the sides insulated: (the heat
    flow through each bottom face, W/m [nx]; the cell temperatures, K [ny, nx]); k_cells
    W/(m·K) [n, 3] (Kxx, Kyy, Kxy)."""
    bcs = {"left": BoundaryCondition(), "right": BoundaryCondition(),
           "bottom": BoundaryCondition("temperature", 1.0),
           "top": BoundaryCondition("temperature", 0.0)}
    t = solve_steady(grid, k_cells, bcs)
    first = np.arange(grid.nx)
    faces = grid.dx * k_cells[first, 1] / (0.5 * grid.dy[0]) * (1.0 - t[first])
    return faces, t.reshape(grid.ny, grid.nx)


def continuum_at(grid: Grid, field: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The continuum's steady field (K, [ny, nx]) at points x (m, [n, 2]): linear in y along
    the column that holds each point, between its cell centres and the walls' 1 K and 0 K."""
    col = np.clip(np.searchsorted(grid.x_faces, x[:, 0], "right") - 1, 0, grid.nx - 1)
    y = np.concatenate([[grid.y_faces[0]], grid.yc, [grid.y_faces[-1]]])
    out = np.empty(len(x))
    for i in np.unique(col):
        at = col == i
        out[at] = np.interp(x[at, 1], y, np.concatenate([[1.0], field[:, i], [0.0]]))
    return out


def wall_layer(x: np.ndarray, radius: np.ndarray, walls: np.ndarray, pairs: np.ndarray,
               conductivity: float, grid: Grid, k_cells: np.ndarray, depth: float,
               columns: int = 0, solved=None) -> WallLayer:
    """The rules of the module docstring for a packing (arrays as in
    :func:`network_vertical_solve`; the box's frame) against the continuum with K
    ``k_cells`` (W/(m·K), [n, 3]) on ``grid``: the whole box's excess and the heated wall's
    layer up to the plane at ``depth`` (m) from it, the band of disks whose centres lie
    within one mean diameter of that plane; with ``columns`` > 0 also the layer's R per
    column of that many equal columns (each column's band against the same cells of the
    continuum, with each model's flow through the whole wall). ``solved``: the network's
    solve if done already."""
    t, graph = solved or network_vertical_solve(x, radius, walls, pairs, conductivity)
    links = graph.wall_links
    link_flow = graph.wall_conductance * (graph.wall_temperature[links[:, 1]]
                                          - t[links[:, 0]])
    width = float(walls[1] - walls[0])
    q_net = float(np.sum(link_flow[links[:, 1] == BOTTOM]))
    faces, field = continuum_vertical_solve(grid, k_cells)
    q_fvm = float(np.sum(faces))
    bottom_g, top_g = (float(np.sum(graph.wall_conductance[links[:, 1] == w]) / width)
                       for w in (BOTTOM, TOP))
    contact = (bottom_g, top_g)
    band = ((np.abs(x[:, 1] - walls[2] - depth) <= 2 * float(np.mean(radius)))
            & active_disks(graph))
    weight = np.pi * radius[band] ** 2
    t_net, t_fvm = t[band], continuum_at(grid, field, x[band])

    def layer(sel: np.ndarray, q_net: float, q_fvm: float, span: float) -> float:
        w = weight[sel]  # (1 − T̄)/q'' of each model, the difference
        return float((1.0 - w @ t_net[sel] / w.sum()) * span / q_net
                     - (1.0 - w @ t_fvm[sel] / w.sum()) * span / q_fvm)

    per_column: tuple[float, ...] = ()
    if columns > 0:  # each column's band over the whole wall's flow (a column's own stretch
        # of the wall has ~25 contacts: its flow is noisier than the band's mean temperature)
        col = np.clip(((x[band, 0] - walls[0]) / width * columns).astype(int), 0, columns - 1)
        whole = layer(np.ones(int(band.sum()), bool), q_net, q_fvm, width)
        # (a column whose band holds no disk, in a small box, takes the whole wall's)
        per_column = tuple(layer(col == c, q_net, q_fvm, width) if np.any(col == c)
                           else whole for c in range(columns))
    return WallLayer(excess_resistance=width / q_net - width / q_fvm,
                     layer_resistance=layer(np.ones(int(band.sum()), bool), q_net, q_fvm,
                                            width), depth=depth,
                     network_flow=q_net, continuum_flow=q_fvm, width=width,
                     wall_contact_conductance=contact, column_layer=per_column)


def measure(packing, maps, grid: Grid, columns: int = 10, rule: str = "columns") -> WallLayer:
    """The rules on ``packing`` (in the box's frame, origin at its lower-left corner) against
    the sub-regions' Eq. 17 K (``maps``, a :class:`SubregionMaps`) on the scene's ``grid``,
    with the bulk K of the same network beside it: ``bulk`` holds the network's vertical K
    (its disks' temperature gradient fitted in the middle half of the height, the middle 80 %
    of the width, against the wall's flux) and Eq. 17's over the same window, and
    ``bulk_resistance``, the part of R_ex that a bulk K that much below Eq. 17's over the
    whole height would give (1-D estimate, m²K/W)."""
    k = packing.spec.material.conductivity
    k_cells = k * subregion_cells(grid, np.asarray(maps.conductivity))
    solved = network_vertical_solve(packing.position, packing.radius, packing.walls,
                                    packing.pairs, k)
    depth = DEPTH_DIAMETERS * 2.0 * float(np.mean(packing.radius))
    layer = wall_layer(packing.position, packing.radius, packing.walls, packing.pairs, k,
                       grid, k_cells, depth, columns, solved)
    return _with_bulk(layer, packing, k, solved[0], rule)


def _with_bulk(layer: WallLayer, packing, k: float, t: np.ndarray, rule: str) -> WallLayer:
    w, h = float(packing.walls[1] - packing.walls[0]), float(packing.walls[3] - packing.walls[2])
    x0, y0 = float(packing.walls[0]), float(packing.walls[2])
    lo = np.array([x0 + 0.1 * w, y0 + 0.25 * h])
    hi = np.array([x0 + 0.9 * w, y0 + 0.75 * h])
    x = packing.position
    inside = np.all((x >= lo) & (x <= hi), axis=1) & (t > 1e-9)  # rattlers stay at 0
    gradient = abs(float(np.polyfit(x[inside, 1], t[inside], 1)[0]))
    k_network = layer.network_flow / layer.width / gradient
    window = homogenize_subregions(x, packing.radius, packing.pairs,
                                   (lo[0], hi[0], lo[1], hi[1]), 1, 1)
    k_eq17 = k * float(window.conductivity[0, 0, 1])
    bulk = {"network_k": k_network, "eq17_k": k_eq17,
            "eq17_over_network_percent": 100.0 * (k_eq17 / k_network - 1.0),
            "bulk_resistance": h / k_network - h / k_eq17}
    return WallLayer(**{**asdict(layer), "bulk": bulk, "rule": rule})
