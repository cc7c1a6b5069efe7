"""FVM scene files (TOML) of ``grainheat fvm run SCENE.toml``: the schema, its loading and the
scene's fields and conductivity provider on the grid (running it: :mod:`.simulation`).

A scene file, all units SI (a full example: ``clients/scenes/baseline_isotropic.toml``)::

    [domain]    lx = 2.5384, ly = 0.5077           # m
    [grid]      nx = 80, ny = 16                   # optional grading_x, grading_y (cell ratio),
                grade = {side = "bottom", first = 0.002, ratio = 1.2}   # or a wall layer
    [material]  density = 2650, heat_capacity = 100, conductivity = 100   # particle ρs, cps, k
    [microstructure]                               # η and fabric per cell, one of:
        kind = "uniform"     porosity = 0.13, fabric = 0.0 (f) or [Fxx, Fyy, Fxy]
        kind = "subregions"  porosity = [[...], ...] rows bottom to top, fabric likewise
        kind = "file"        path = "micro.npz" (arrays porosity [ny, nx], fabric [ny, nx(, 3)])
        stress = [σxx, σyy, σxy]   optional, Pa, compression positive, in the fabric's axes
                             (or per sub-region [[[...]]], or a file's array stress [ny, nx,
                             3]): a surrogate of the stress needs it (issue 21)
        coordination = z     optional, contacts per disk (z = 2 n_c / n_d, ≥ 0): a number,
                             per sub-region [[...]], or a file's array coordination [ny, nx];
                             a surrogate with a coordination column needs it
    [conductivity]                                  # the provider
        provider = "field"   kxx, kyy, kxy: numbers, or per sub-region [[...]], or
                             path = "k.npz" with arrays kxx, kyy, kxy [ny, nx]
        provider = "onnx"    the surrogate in-process: model = "file.onnx" (default: the
                             shipped db/data/surrogate.onnx), outside = "clamp" (the
                             default) | "reject" | "extrapolate" (outside the validity region)
        provider = "http"    the inference service: url = "http://127.0.0.1:8000" (or
                             $GRAINHEAT_URL; token from $GRAINHEAT_API_TOKEN), outside = …
    [boundary.bottom] kind = "temperature", value = 100.0     # or "flux" (W/m²), "insulated", or
    [boundary.top]    kind = "convective", value = 20.0, h = 25.0  # T∞ (K) behind h (W/(m²K))
                      value = [20, 80] (along the side), {times = [0, 100], values = [20, 80]}
                      (in time), or values = [[20, 20], [80, 40]] ([time][segment]): below
    [initial]   temperature = 0.0                  # K
    [time]      dt = 1.0, end = 5000.0, scheme = "euler"      # or "crank-nicolson", "bdf2"
    [output]    times = [500, 1000, 2000, 5000]    # maps, profiles and VTK at these times
    [[probes]]   name = "A", x = 1.2692, y = 0.4   # the nearest cell centre (ties: lower index)
    [[profiles]] name = "vertical_A", x = 1.2692   # a column (x =) or a row (y =)
    [[schedule]] time = 1000.0, porosity = ..., fabric = ... # optional microstructure changes,
                                                    # same forms as [microstructure]
    [evolution]  every = 10.0, tolerance = 0.002   # or an evolving microstructure: keyframe
    [[evolution.maps]] time = 0.0, kind = ..., porosity = ..., fabric = ...   # maps (same
                                                    # forms), linear in time between them; an
                                                    # online update every `every` s sends the
                                                    # cells whose η or F moved by > tolerance

Sides not given are insulated.

A ``convective`` side is the Robin condition −(K∇T)·n = h (T_w − T∞): heat leaves through a
surface conductance h (W/(m²K), ≥ 0; 0 is insulated) to a fixed T∞ = ``value``. It is also
the kind for a temperature held behind a contact resistance R (m²K/W): h = 1/R. In the FVM the
film and the half cell from the wall to the centre are in series, a face of area a conducting
a / (1/h + Δ/(2 K_nn)) (:mod:`.operators`). ``h`` is a number or a list along the side
(increasing x on bottom and top, increasing y on left and right): m values split the side
into m equal segments, like sub-region columns, and each boundary cell takes the value of the
segment that holds its centre (so 10 values on the 80-cell bottom give 8 cells each; on a
uniform grid one value per boundary cell is one per cell).

The ``value`` of a temperature, flux or convective side (T̄ in K, q̄ in W/m², T∞ in K) is a
number, a list along the side (the segment rule of ``h``), or a time table ``{times = [...],
values = [...]}``: ``times`` in s (≥ 0, strictly increasing), ``values`` one entry per time,
each a number or a list along the side (all of one length), piecewise linear in time between
the times and constant before the first and after the last (:class:`BoundaryTimeTable`). The
entries are bounded as a constant value is (|T| ≤ ``TEMPERATURE_K``, |q| ≤ ``FLUX``). There
are no expressions: a string is refused and nothing a user writes is evaluated; tabulate a
function of time instead. The value enters only the right-hand side (nothing is
re-factorized; :mod:`.solver`), and the maximum principle is checked against its min and max
over the side and all times (:mod:`.maximum_principle`).

``grade`` (a table, or a list of them, at most one side per axis and not on an axis that
grading_x or grading_y grades) puts a wall layer at a side, to resolve the √(αt) boundary
layer of the first seconds next to a held or convective wall: the cell at ``side`` is
``first`` m, each next one ``ratio`` (> 1, default 1.2) times the last, until the remaining
cells fill the rest of the axis evenly (never larger than the next graded cell would be;
:func:`.grid.wall_layer`). The cell count stays nx × ny. ``first`` must be below the uniform
cell, and the graded cells must reach across the axis (else a larger ratio). Sub-region
tables and per-side lists map onto graded cells by the cells' centres: a cell takes the
sub-region (or segment) that holds its centre, so a cell that straddles a sub-region border
takes one side's value whole. With ``span`` (m) and ``cells`` the layer fills only that
length from the side with that many cells and the other cells split the rest evenly
(``grade = {side = "bottom", first = 0.008, ratio = 1.4, span = 0.1269, cells = 7}``; the
validation scene picks them with :func:`.grid.aligned_wall_layer` so that the layer replaces
whole cells of its uniform grid).
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Literal
from urllib.parse import urlsplit

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from grainheat.services.contracts.limits import MAX_CELLS, MAX_MEMORY_GIB, MAX_STEPS  # fvm run's
from grainheat.services.toml_config import load_toml_model

from .coupling import FieldProvider, HttpProvider, Microstructure, OnnxProvider
from .grid import Grid, wall_layer

Table = list[list[float]]




class SceneError(ValueError):
    """A scene file is malformed or inconsistent; the message names the field."""


class _Strict(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


LENGTH_M = (1e-6, 1e6)      # physical ranges refused outside (issue 15): domain sides, m
CONDUCTIVITY = 1e4          # W/(m·K), above diamond's 2 200
TEMPERATURE_K = 1e5         # |T| of boundaries and the initial field, K (relative scale)
FLUX = 1e9                  # |q| of a flux side, W/m²


MIN_STEP_FRACTION = 1e-12   # the error controller's smallest step, × end (services.stepping)
MAX_COUNTABLE_STEPS = 2.0**53  # end / dt above this is not a whole number of steps in floats

BYTES_PER_CELL = 3000       # measured peak of a run per cell at 256² and 512² (2.3-2.7 kB:
                            # operator, LU fill, fields), rounded up


def _table(value, name: str, lo: float, hi: float):
    """A number, a list or a rectangular table (of lists) whose entries lie in [lo, hi]."""
    if value is None:
        return value
    rows = value if isinstance(value, list) else [value]
    if any(isinstance(r, list) for r in rows):
        if not all(isinstance(r, list) and r for r in rows) or len({len(r) for r in rows}) > 1:
            raise ValueError(f"{name}: a table needs non-empty rows of one length, got "
                             f"{[len(r) if isinstance(r, list) else 1 for r in rows]}")
        rows = [x for r in rows for x in r]
    flat = [y for x in rows for y in (x if isinstance(x, list) else [x])]
    bad = [x for x in flat if not lo <= x <= hi]
    if bad:
        raise ValueError(f"{name}: values must lie in [{lo:g}, {hi:g}], got {bad[0]!r}")
    return value


class DomainSpec(_Strict):
    lx: float = Field(ge=LENGTH_M[0], le=LENGTH_M[1], description="width, m")
    ly: float = Field(ge=LENGTH_M[0], le=LENGTH_M[1], description="height, m")


class GradeSpec(_Strict):
    """Cells graded geometrically toward one side (:func:`..grid.wall_layer`)."""

    side: Literal["left", "right", "bottom", "top"]
    first: float = Field(ge=LENGTH_M[0], le=LENGTH_M[1], description="the cell at the side, m")
    ratio: float = Field(1.2, gt=1.0, le=2.0, description="growth of consecutive cells")
    span: float | None = Field(None, gt=0, description="m: the layer fills only this length "
                                                       "from the side, with `cells` cells; "
                                                       "the rest of the axis is uniform")
    cells: int | None = Field(None, ge=1, description="with span: the layer's cells")

    @model_validator(mode="after")
    def _span_with_cells(self):
        if (self.span is None) != (self.cells is None):
            raise ValueError("grade: span and cells go together")
        return self

    def widths(self, length: float, n: int) -> np.ndarray:
        """The n cell widths (m) along the axis from this side (ValueError where they do
        not fit): :func:`..grid.wall_layer` over the whole axis, or over ``span`` with
        ``cells`` cells and the other n − cells uniform over the rest."""
        if self.span is None:
            return wall_layer(length, n, self.first, self.ratio)
        assert self.cells is not None  # _span_with_cells
        if not (self.span < length and self.cells < n):
            raise ValueError(f"span {self.span:g} m with {self.cells} cells must leave part "
                             f"of the {length:g} m and of the {n} cells")
        return np.concatenate([wall_layer(self.span, self.cells, self.first, self.ratio),
                               np.full(n - self.cells, (length - self.span)
                                       / (n - self.cells))])


class GridSpec(_Strict):
    nx: int = Field(ge=1, le=4096)
    ny: int = Field(ge=1, le=4096)
    grading_x: float = Field(1.0, ge=0.5, le=2.0, description="ratio of consecutive cell widths")
    grading_y: float = Field(1.0, ge=0.5, le=2.0)
    grade: GradeSpec | list[GradeSpec] = Field([], description="wall layers, one per axis")

    @model_validator(mode="after")
    def _one_grading_per_axis(self):
        axes = [("x" if g.side in ("left", "right") else "y") for g in self.grades()]
        if len(set(axes)) < len(axes):
            raise ValueError(f"grade: at most one side per axis, got {axes}")
        for axis in axes:
            if getattr(self, f"grading_{axis}") != 1.0:
                raise ValueError(f"grade: the {axis} axis is graded by grading_{axis} "
                                 "already; give one of the two")
        return self

    def grades(self) -> list[GradeSpec]:
        return self.grade if isinstance(self.grade, list) else [self.grade]

    def build(self, lx: float, ly: float) -> Grid:
        """The grid on [0, lx] × [0, ly] (ValueError where a wall layer does not fit)."""
        grid = Grid.graded(lx, ly, self.nx, self.ny, self.grading_x, self.grading_y)
        dx, dy = grid.dx, grid.dy
        for g in self.grades():
            length, n = (lx, self.nx) if g.side in ("left", "right") else (ly, self.ny)
            try:
                widths = g.widths(length, n)
            except ValueError as err:
                raise ValueError(f"grade ({g.side}): {err}") from None
            if g.side in ("left", "right"):
                dx = widths if g.side == "left" else widths[::-1]
            else:
                dy = widths if g.side == "bottom" else widths[::-1]
        return Grid.from_widths(dx, dy)


class MaterialSpec(_Strict):
    density: float = Field(2650.0, ge=1e-3, le=1e5, description="particle density ρs, kg/m³")
    heat_capacity: float = Field(100.0, ge=1e-3, le=1e6, description="particle cps, J/(kg·K)")
    conductivity: float = Field(100.0, ge=1e-6, le=CONDUCTIVITY,
                                description="particle k, W/(m·K)")


class MicrostructureSpec(_Strict):
    kind: Literal["uniform", "subregions", "file"] = "uniform"
    porosity: float | Table | None = None
    fabric: float | list[float] | Table | list[Table] | None = 0.0
    stress: list[float] | list[list[list[float]]] | None = Field(
        None, description="the stress [σxx, σyy, σxy], Pa, compression positive, in the "
                          "fabric's axes, for a surrogate whose inputs derive from it: one "
                          "for all cells or a table [rows][columns][3] of sub-regions "
                          "(kind = 'file': an array stress [ny, nx, 3] in the file instead)")
    coordination: float | Table | None = Field(
        None, description="the coordination z = 2 n_c / n_d (contacts per disk, ≥ 0), for a "
                          "surrogate with a coordination column: one for all cells or a "
                          "table [rows][columns] of sub-regions (kind = 'file': an array "
                          "coordination [ny, nx] in the file instead)")
    path: str | None = None

    @model_validator(mode="after")
    def _complete(self):
        if self.kind == "file" and not self.path:
            raise ValueError("kind = 'file' needs path")
        if self.kind != "file" and self.porosity is None:
            raise ValueError(f"kind = '{self.kind}' needs porosity")
        if self.kind == "subregions" and not isinstance(self.porosity, list):
            raise ValueError("porosity: kind = 'subregions' needs a table [rows][columns]")
        _table(self.porosity, "porosity", 0.0, 1.0)
        _table(self.fabric, "fabric", -1.0, 1.0)  # f, or Fxx, Fyy in [0, 1] and |Fxy| <= 1/2
        _stress_rows(self.stress)
        if isinstance(self.coordination, list) and not self.coordination:
            raise ValueError("coordination: a number or a table [rows][columns], got []")
        _table(self.coordination, "coordination", 0.0, COORDINATION_MAX)
        return self


COORDINATION_MAX = 1e3  # contacts per disk: any finite count a packing can have, not nan/inf


def _stress_rows(value) -> None:
    """A stress [σxx, σyy, σxy] or a rectangular table [rows][columns][3] of them, each with
    a mean stress (σxx + σyy)/2 > 0 Pa."""
    if value is None:
        return
    if not value:
        raise ValueError("stress: [σxx, σyy, σxy] (Pa) or a table of them, got []")
    table = value if isinstance(value[0], list) else [[value]]
    if not all(isinstance(r, list) and r for r in table) or len({len(r) for r in table}) > 1:
        raise ValueError("stress: a table needs non-empty rows of one length")
    for r in table:
        for cell in r:
            if len(cell) != 3:
                raise ValueError(f"stress: each entry is [σxx, σyy, σxy] (Pa), got {cell!r}")
            if not cell[0] + cell[1] > 0:
                raise ValueError(f"stress: the mean stress (σxx + σyy)/2 must be > 0 Pa "
                                 f"(compression positive), got {cell!r}")


class ScheduleEntry(MicrostructureSpec):
    time: float = Field(ge=0, description="s")


class EvolutionSpec(_Strict):
    """A microstructure given as keyframe maps at increasing times, linear in time between
    them (held after the last), and the online updates that follow it."""

    every: float = Field(gt=0, description="s between online updates")
    tolerance: float = Field(0.0, ge=0, le=1,
                             description="a cell is sent again when its η or a fabric "
                                         "component moved by more than this since it was "
                                         "last sent (0: any change)")
    resend_all: bool = Field(False, description="send every cell at every update (the "
                                                "recompute-everything reference)")
    maps: list[ScheduleEntry] = Field(min_length=2)

    @model_validator(mode="after")
    def _ordered(self):
        times = [m.time for m in self.maps]
        if times[0] != 0:
            raise ValueError(f"maps[0].time: the first map is the start, time = 0 (got "
                             f"{times[0]:g} s)")
        if any(b <= a for a, b in zip(times, times[1:])):
            raise ValueError(f"maps: times must increase, got {times}")
        return self


class ConductivitySpec(_Strict):
    provider: Literal["field", "onnx", "http"] = "field"
    kxx: float | Table | None = None
    kyy: float | Table | None = None
    kxy: float | Table = 0.0
    path: str | None = None
    model: str | None = Field(None, description="onnx provider: model file (default: shipped)")
    url: str | None = Field(None, description="http provider: service URL (or GRAINHEAT_URL)")
    outside: Literal["clamp", "reject", "extrapolate"] = "clamp"

    @model_validator(mode="after")
    def _physical(self):
        for name in ("kxx", "kyy", "kxy"):
            _table(getattr(self, name), f"conductivity.{name}", -CONDUCTIVITY, CONDUCTIVITY)
        if self.url is not None:
            check_url(self.url, "conductivity.url")
        return self


def check_url(url: str, name: str) -> None:
    """An http(s) URL with a host and, if given, a port in 1–65535; anything else (``not a
    url``, ``http://[::1``, ``http://host:99999``) is refused naming ``name``."""
    if not url.startswith(("http://", "https://")):
        raise ValueError(f"{name}: needs http:// or https://, got {url!r}")
    try:
        parts = urlsplit(url)
        port = parts.port  # raises on a port that is not a number in 0-65535
    except ValueError as err:
        raise ValueError(f"{name}: not a valid URL ({err}), got {url!r}") from None
    if not parts.hostname:
        raise ValueError(f"{name}: no host in {url!r}")
    if port == 0:
        raise ValueError(f"{name}: port 0 in {url!r}")


SURFACE_CONDUCTANCE = 1e9  # W/(m²K): h above this is a fixed temperature (1/h ≪ any cell's)


class BoundaryTimeTable(_Strict):
    """A boundary value in time: ``values[k]`` at ``times[k]`` (s, ≥ 0, strictly
    increasing), piecewise linear between them and constant before the first and after the
    last; each entry a number or a list along the side (all lists of one length)."""

    times: list[float] = Field(min_length=1, description="s, strictly increasing")
    values: list[float] | list[list[float]] = Field(min_length=1,
                                                    description="per time: a number or a "
                                                                "list along the side")


class BoundarySpec(_Strict):
    kind: Literal["temperature", "convective", "flux", "insulated"] = "insulated"
    value: float | list[float] | BoundaryTimeTable = Field(
        0.0, description="K (T̄, T∞) or W/m²: a number, a list along the side, or "
                         "{times, values} (linear in time)")
    h: float | list[float] | None = Field(None, description="convective: W/(m²K), a number "
                                                            "or a list along the side")

    @model_validator(mode="after")
    def _physical(self):
        limit = FLUX if self.kind == "flux" else TEMPERATURE_K
        unit = "W/m²" if self.kind == "flux" else "K"
        value = self.value
        if isinstance(value, BoundaryTimeTable):
            times, rows = value.times, value.values
            if any(t < 0 for t in times):
                raise ValueError(f"value.times: times are s from the start, ≥ 0, got {times}")
            if any(b <= a for a, b in zip(times, times[1:])):
                raise ValueError(f"value.times: must increase strictly, got {times}")
            if len(rows) != len(times):
                raise ValueError(f"value.values: one entry per time ({len(times)}), got "
                                 f"{len(rows)}")
            if isinstance(rows[0], list):
                if any(not r for r in rows) or len({len(r) for r in rows}) > 1:
                    raise ValueError("value.values: a table [time][segment] needs non-empty "
                                     "rows of one length, got lengths "
                                     f"{[len(r) for r in rows]}")
            flat, name = [x for r in rows for x in (r if isinstance(r, list) else [r])], \
                "value.values"
        elif isinstance(value, list):
            if not value:
                raise ValueError("value: a number, a non-empty list along the side, or "
                                 "{times, values}")
            flat, name = value, "value"
        else:
            flat, name = [value], "value"
        bad = [x for x in flat if abs(x) > limit]
        if bad:
            raise ValueError(f"{name}: |{bad[0]:g}| is beyond {limit:g} ({unit})")
        if self.kind != "convective":
            if self.h is not None:
                raise ValueError(f"h: only a convective side has one (kind = {self.kind!r})")
            return self
        if self.h is None or self.h == []:
            raise ValueError("h: a convective side needs its surface conductance, W/(m²K)")
        _table(self.h, "h", 0.0, SURFACE_CONDUCTANCE)
        return self

    def value_range(self) -> tuple[float, float]:
        """min and max of the value over the side and all times (linear in time between
        the table's entries, so its extremes are entries)."""
        value = self.value
        rows = value.values if isinstance(value, BoundaryTimeTable) else value
        flat = [x for r in (rows if isinstance(rows, list) else [rows])
                for x in (r if isinstance(r, list) else [r])]
        return min(flat), max(flat)


class TimeSpec(_Strict):
    dt: float = Field(gt=0, description="s; with a tolerance, the first step")
    end: float = Field(gt=0, description="s")
    scheme: Literal["euler", "crank-nicolson", "bdf2"] = "euler"
    tolerance: float | None = Field(None, gt=0, le=1e3,
                                    description="K: error-controlled steps (local error per "
                                                "step) instead of the fixed dt")
    steady_stop: bool = Field(True, description="with a tolerance: stop once the field can "
                                                "no longer change by the tolerance")

    @model_validator(mode="after")
    def _whole_steps(self):
        if self.dt > self.end:
            raise ValueError(f"dt ({self.dt:g} s) is longer than end ({self.end:g} s)")
        if self.tolerance is not None:  # adaptive: any time in [0, end] is reachable
            if self.dt < MIN_STEP_FRACTION * self.end:
                raise ValueError(f"dt ({self.dt:g} s), the first step, is below the "
                                 f"controller's smallest step {MIN_STEP_FRACTION:g} × end = "
                                 f"{MIN_STEP_FRACTION * self.end:g} s")
            return self
        steps = self.end / self.dt
        if not steps <= MAX_COUNTABLE_STEPS:  # 5e-324 s: inf steps, which round() refuses
            raise ValueError(f"dt ({self.dt:g} s): end / dt = {steps:.3g} steps, more than "
                             f"any run can take (at most {MAX_COUNTABLE_STEPS:.3g}; a larger "
                             "dt)")
        if abs(steps - round(steps)) > 1e-9 * steps:
            raise ValueError(f"end ({self.end:g} s) is not a whole number of steps dt = "
                             f"{self.dt:g} s ({steps:.6g})")
        return self

    def steps(self) -> int:
        return int(round(self.end / self.dt))

    def step_of(self, t: float) -> int | None:
        """The step at time ``t`` (s), or None if ``t`` is not on the step grid."""
        k = t / self.dt
        return int(round(k)) if abs(k - round(k)) <= 1e-9 * max(k, 1.0) else None


class ProbeSpec(_Strict):
    name: str
    x: float
    y: float


class ProfileSpec(_Strict):
    name: str
    x: float | None = None
    y: float | None = None

    @model_validator(mode="after")
    def _one(self):
        if (self.x is None) == (self.y is None):
            raise ValueError("a profile takes exactly one of x (a column) or y (a row)")
        return self


class Scene(_Strict):
    domain: DomainSpec
    grid: GridSpec
    material: MaterialSpec = MaterialSpec()
    microstructure: MicrostructureSpec | None = None  # None with an evolution (its t = 0 map)
    conductivity: ConductivitySpec = ConductivitySpec()
    boundary: dict[Literal["left", "right", "bottom", "top"], BoundarySpec] = {}
    initial: dict[Literal["temperature"], float] = {"temperature": 0.0}
    time: TimeSpec
    output: dict[Literal["times"], list[float]] = {"times": []}
    probes: list[ProbeSpec] = []
    profiles: list[ProfileSpec] = []
    schedule: list[ScheduleEntry] = []
    evolution: EvolutionSpec | None = None

    @model_validator(mode="after")
    def _one_microstructure(self):
        if self.evolution is None and self.microstructure is None:
            raise ValueError("microstructure: missing (or give an evolution)")
        if self.evolution is not None and (self.microstructure is not None or self.schedule):
            raise ValueError("evolution: it gives the microstructure over time; leave out "
                             "[microstructure] and [[schedule]]")
        t = self.time
        if self.evolution is not None and t.tolerance is None:
            steps = self.evolution.every / t.dt
            if abs(steps - round(steps)) > 1e-9 * steps:
                raise ValueError(f"evolution.every: {self.evolution.every:g} s must be a "
                                 f"multiple of dt = {t.dt:g} s")
        return self

    @model_validator(mode="after")
    def _grid_fits(self):
        """A wall layer (grid.grade) must fit its side of the domain."""
        if self.grid.grade:
            self.grid.build(self.domain.lx, self.domain.ly)
        return self

    @model_validator(mode="after")
    def _answerable(self):
        """What the run could not answer is refused: output and schedule times off
        [0, end] or off the step grid, probes and profiles outside the domain, two probes or
        profiles of one name, an initial temperature beyond the physical range."""
        t = self.time
        for i, time_s in enumerate(self.output["times"]):
            if not 0 <= time_s <= t.end:
                raise ValueError(f"output.times[{i}]: {time_s:g} s is outside [0, end = "
                                 f"{t.end:g} s]")
            if t.tolerance is None and t.step_of(time_s) is None:
                raise ValueError(f"output.times[{i}]: {time_s:g} s is not a multiple of dt = "
                                 f"{t.dt:g} s")
        for i, entry in enumerate(self.schedule):
            if entry.time >= t.end or (t.tolerance is None and t.step_of(entry.time) is None):
                raise ValueError(f"schedule[{i}].time: {entry.time:g} s must be a multiple of "
                                 f"dt = {t.dt:g} s before end = {t.end:g} s")
        lx, ly = self.domain.lx, self.domain.ly
        for kind, items in (("probes", self.probes), ("profiles", self.profiles)):
            names = [p.name for p in items]
            if len(set(names)) < len(names):
                raise ValueError(f"{kind}: names must differ, got {names}")
            for i, p in enumerate(items):
                for axis, value, side in (("x", p.x, lx), ("y", p.y, ly)):
                    if value is not None and not 0 <= value <= side:
                        raise ValueError(f"{kind}[{i}].{axis}: {value:g} m is outside the "
                                         f"domain [0, {side:g} m]")
        if abs(self.initial["temperature"]) > TEMPERATURE_K:
            raise ValueError(f"initial.temperature: beyond {TEMPERATURE_K:g} K")
        return self

    def memory_estimate(self) -> float:
        """Peak memory of a run, bytes: BYTES_PER_CELL per cell, the fields at the output
        times, and per step the probes' and the mean's series (float64). With a tolerance
        the step count is the controller's, unknown before the run (dt is only its first
        step): the series then count none, and grow by 8·(probes + 2) B per accepted step."""
        n = self.grid.nx * self.grid.ny
        per_step = 8 * (len(self.probes) + 2)
        steps = 0 if self.time.tolerance is not None else self.time.steps() + 1
        return float(BYTES_PER_CELL * n + 8 * n * len(self.output["times"]) + per_step * steps)

    def check_limits(self, max_cells: int = MAX_CELLS, max_steps: int = MAX_STEPS,
                     max_memory_gib: float = MAX_MEMORY_GIB) -> None:
        """Refuse, before anything is allocated, a scene above the caps (SceneError)."""
        n = self.grid.nx * self.grid.ny
        if n > max_cells:
            raise SceneError(f"grid: {n} cells, more than the limit {max_cells} (raise "
                             "--max-cells)")
        # with a tolerance dt is only the first step: the controller's count is not known
        if self.time.tolerance is None and self.time.steps() > max_steps:
            raise SceneError(f"time: end / dt = {self.time.steps()} steps, more than the "
                             f"limit {max_steps} (a larger dt, or raise --max-steps)")
        gib = self.memory_estimate() / 2**30
        if gib > max_memory_gib:
            raise SceneError(f"grid and time: about {gib:.3g} GiB needed, more than the limit "
                             f"{max_memory_gib:g} GiB (raise --max-memory)")


def load_scene(path: Path) -> tuple[Scene, Path]:
    """Parse and validate a scene file; errors name the field (:class:`SceneError`)."""
    return load_toml_model(path, Scene, SceneError), Path(path).parent


def _cell_field(value, grid: Grid, name: str):
    """A per-cell array [n] from a number, a per-sub-region table or an .npz array."""
    if isinstance(value, (int, float)):
        return np.full(grid.n, float(value))
    table = np.asarray(value, dtype=float)
    if table.ndim != 2:
        raise SceneError(f"{name}: a number or a table [rows][columns] (rows bottom to top)")
    return _regions_to_cells(table, grid, name)


def _regions_to_cells(table: np.ndarray, grid: Grid, name: str) -> np.ndarray:
    """Sub-region r × c table (row 0 at the bottom) → the cell values; cells take the value
    of the sub-region that holds their centre (sub-regions split the domain evenly)."""
    rows, cols = table.shape[:2]
    x, y = grid.centres()
    lx, ly = grid.x_faces[-1] - grid.x_faces[0], grid.y_faces[-1] - grid.y_faces[0]
    ci = np.minimum(((x - grid.x_faces[0]) / lx * cols).astype(int), cols - 1)
    rj = np.minimum(((y - grid.y_faces[0]) / ly * rows).astype(int), rows - 1)
    return table[rj, ci]


def _load_npz(path: Path, keys: tuple[str, ...], grid: Grid) -> dict:
    try:
        data = np.load(path)
    except (OSError, ValueError) as err:
        raise SceneError(f"{path}: cannot read arrays: {err}") from None
    out = {}
    for key in keys:
        if key not in data:
            raise SceneError(f"{path}: missing array '{key}'")
        arr = np.asarray(data[key], dtype=float)
        if arr.shape[:2] != (grid.ny, grid.nx):
            raise SceneError(f"{path}: '{key}' has shape {arr.shape}, expected "
                             f"({grid.ny}, {grid.nx}, ...)")
        out[key] = arr.reshape(grid.n, *arr.shape[2:])
    return out


def _has_array(path: Path, key: str) -> bool:
    try:
        with np.load(path) as data:
            return key in data
    except (OSError, ValueError) as err:
        raise SceneError(f"{path}: cannot read arrays: {err}") from None


def microstructure_of(spec: MicrostructureSpec, grid: Grid, k: float, base: Path) -> Microstructure:
    stress = None if spec.stress is None else np.asarray(spec.stress, float)
    if stress is not None and stress.ndim == 3:  # per sub-region
        stress = _regions_to_cells(stress, grid, "stress")
    z = None if spec.coordination is None else np.asarray(spec.coordination, float)
    if z is not None and z.ndim == 2:  # per sub-region
        z = _regions_to_cells(z, grid, "coordination")
    if spec.kind == "file":
        assert spec.path is not None  # MicrostructureSpec requires it for kind = "file"
        arrays = _load_npz(base / spec.path, ("porosity", "fabric"), grid)
        porosity, fabric = arrays["porosity"], arrays["fabric"]
        if stress is None and _has_array(base / spec.path, "stress"):
            stress = _load_npz(base / spec.path, ("stress",), grid)["stress"]
        if z is None and _has_array(base / spec.path, "coordination"):
            z = _load_npz(base / spec.path, ("coordination",), grid)["coordination"]
    elif spec.kind == "uniform":
        porosity, fabric = spec.porosity, spec.fabric
    else:
        porosity = _regions_to_cells(np.asarray(spec.porosity, float), grid, "porosity")
        fab = np.asarray(spec.fabric, float)
        fabric = fab if fab.ndim <= 1 else _regions_to_cells(fab, grid, "fabric")
    try:
        return Microstructure.build(grid.n, porosity, fabric, k, stress, z)
    except ValueError as err:
        raise SceneError(f"microstructure: {err}") from None


def provider_of(spec: ConductivitySpec, grid: Grid, base: Path):
    if spec.provider == "onnx":
        from grainheat.services.inference.registry import default_model_path  # noqa: PLC0415 (start-up of fvm run: h5py)

        model = base / spec.model if spec.model else default_model_path()
        try:
            return OnnxProvider(model, spec.outside)
        except ValueError as err:
            raise SceneError(f"conductivity.model: {err}") from None
    if spec.provider == "http":
        url = spec.url or os.environ.get("GRAINHEAT_URL")
        if not url:
            raise SceneError("conductivity.url: the http provider needs the service URL "
                             "(or GRAINHEAT_URL)")
        from httpx import InvalidURL  # noqa: PLC0415 (the serve extra)

        name = "conductivity.url" if spec.url else "GRAINHEAT_URL"
        try:
            check_url(url, name)
            return HttpProvider(url, os.environ.get("GRAINHEAT_API_TOKEN"), spec.outside)
        except ValueError as err:
            raise SceneError(str(err)) from None
        except InvalidURL as err:  # what urlsplit lets through and httpx does not
            raise SceneError(f"{name}: the client refuses {url!r} ({err})") from None
    if spec.path:
        arrays = _load_npz(base / spec.path, ("kxx", "kyy", "kxy"), grid)
        field = np.column_stack([arrays["kxx"], arrays["kyy"], arrays["kxy"]])
    else:
        if spec.kxx is None or spec.kyy is None:
            raise SceneError("conductivity: the field provider needs kxx and kyy (or path)")
        field = np.column_stack([_cell_field(getattr(spec, c), grid, f"conductivity.{c}")
                                 for c in ("kxx", "kyy", "kxy")])
    return FieldProvider(field)
