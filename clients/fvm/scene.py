"""FVM scene files (TOML) and their runner: ``grainheat fvm run SCENE.toml``.

A scene file, all units SI (a full example: ``clients/scenes/baseline_isotropic.toml``)::

    [domain]    lx = 2.5384, ly = 0.5077           # m
    [grid]      nx = 80, ny = 16                   # optional grading_x, grading_y (cell ratio)
    [material]  density = 2650, heat_capacity = 100, conductivity = 100   # particle ρs, cps, k
    [microstructure]                               # η and fabric per cell, one of:
        kind = "uniform"     porosity = 0.13, fabric = 0.0 (f) or [Fxx, Fyy, Fxy]
        kind = "subregions"  porosity = [[...], ...] rows bottom to top, fabric likewise
        kind = "file"        path = "micro.npz" (arrays porosity [ny, nx], fabric [ny, nx(, 3)])
    [conductivity]                                  # the provider
        provider = "field"   kxx, kyy, kxy: numbers, or per sub-region [[...]], or
                             path = "k.npz" with arrays kxx, kyy, kxy [ny, nx]
        provider = "onnx"    the surrogate in-process: model = "file.onnx" (default: the
                             shipped db/data/surrogate.onnx), outside = "clamp" (the
                             default) | "reject" | "extrapolate" (outside the validity region)
        provider = "http"    the inference service: url = "http://127.0.0.1:8000" (or
                             $GRAINHEAT_URL; token from $GRAINHEAT_API_TOKEN), outside = …
    [boundary.bottom] kind = "temperature", value = 100.0     # or "flux" (W/m²), "insulated"
    [initial]   temperature = 0.0                  # K
    [time]      dt = 1.0, end = 5000.0, scheme = "euler"      # or "crank-nicolson", "bdf2"
    [output]    times = [500, 1000, 2000, 5000]    # maps, profiles and VTK at these times
    [[probes]]   name = "A", x = 1.2692, y = 0.4   # the nearest cell centre (ties: lower index)
    [[profiles]] name = "vertical_A", x = 1.2692   # a column (x =) or a row (y =)
    [[schedule]] time = 1000.0, porosity = ..., fabric = ... # optional microstructure changes,
                                                    # same forms as [microstructure]

Sides not given are insulated.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from .coupling import FieldProvider, Microstructure, OnlineCoupling
from .grid import Grid
from .operators import SIDES, BoundaryCondition

Table = list[list[float]]


CHUNK_STEPS = 1000  # steps per compiled call between progress updates


class SceneError(ValueError):
    """A scene file is malformed or inconsistent; the message names the field."""


class _Strict(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


class DomainSpec(_Strict):
    lx: float = Field(gt=0, description="width, m")
    ly: float = Field(gt=0, description="height, m")


class GridSpec(_Strict):
    nx: int = Field(ge=1, le=4096)
    ny: int = Field(ge=1, le=4096)
    grading_x: float = Field(1.0, gt=0, description="ratio of consecutive cell widths")
    grading_y: float = Field(1.0, gt=0)


class MaterialSpec(_Strict):
    density: float = Field(2650.0, gt=0, description="particle density ρs, kg/m³")
    heat_capacity: float = Field(100.0, gt=0, description="particle cps, J/(kg·K)")
    conductivity: float = Field(100.0, gt=0, description="particle k, W/(m·K)")


class MicrostructureSpec(_Strict):
    kind: Literal["uniform", "subregions", "file"] = "uniform"
    porosity: float | Table | None = None
    fabric: float | list[float] | Table | list[Table] | None = 0.0
    path: str | None = None

    @model_validator(mode="after")
    def _complete(self):
        if self.kind == "file" and not self.path:
            raise ValueError("kind = 'file' needs path")
        if self.kind != "file" and self.porosity is None:
            raise ValueError(f"kind = '{self.kind}' needs porosity")
        return self


class ScheduleEntry(MicrostructureSpec):
    time: float = Field(ge=0, description="s")


class ConductivitySpec(_Strict):
    provider: Literal["field", "onnx", "http"] = "field"
    kxx: float | Table | None = None
    kyy: float | Table | None = None
    kxy: float | Table = 0.0
    path: str | None = None
    model: str | None = Field(None, description="onnx provider: model file (default: shipped)")
    url: str | None = Field(None, description="http provider: service URL (or GRAINHEAT_URL)")
    outside: Literal["clamp", "reject", "extrapolate"] = "clamp"


class BoundarySpec(_Strict):
    kind: Literal["temperature", "flux", "insulated"] = "insulated"
    value: float = 0.0


class TimeSpec(_Strict):
    dt: float = Field(gt=0, description="s")
    end: float = Field(gt=0, description="s")
    scheme: Literal["euler", "crank-nicolson", "bdf2"] = "euler"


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
    microstructure: MicrostructureSpec
    conductivity: ConductivitySpec = ConductivitySpec()
    boundary: dict[Literal["left", "right", "bottom", "top"], BoundarySpec] = {}
    initial: dict[Literal["temperature"], float] = {"temperature": 0.0}
    time: TimeSpec
    output: dict[Literal["times"], list[float]] = {"times": []}
    probes: list[ProbeSpec] = []
    profiles: list[ProfileSpec] = []
    schedule: list[ScheduleEntry] = []


def load_scene(path: Path) -> tuple[Scene, Path]:
    """Parse and validate a scene file; errors name the field (:class:`SceneError`)."""
    from grainheat.services.toml_config import load_toml_model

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


def microstructure_of(spec: MicrostructureSpec, grid: Grid, k: float, base: Path) -> Microstructure:
    if spec.kind == "file":
        assert spec.path is not None  # MicrostructureSpec requires it for kind = "file"
        arrays = _load_npz(base / spec.path, ("porosity", "fabric"), grid)
        porosity, fabric = arrays["porosity"], arrays["fabric"]
    elif spec.kind == "uniform":
        porosity, fabric = spec.porosity, spec.fabric
    else:
        porosity = _regions_to_cells(np.asarray(spec.porosity, float), grid, "porosity")
        fab = np.asarray(spec.fabric, float)
        fabric = fab if fab.ndim <= 1 else _regions_to_cells(fab, grid, "fabric")
    try:
        return Microstructure.build(grid.n, porosity, fabric, k)
    except ValueError as err:
        raise SceneError(f"microstructure: {err}") from None


def provider_of(spec: ConductivitySpec, grid: Grid, base: Path):
    if spec.provider == "onnx":
        from grainheat.services.inference.surrogate import default_model_path

        from .coupling import OnnxProvider

        model = base / spec.model if spec.model else default_model_path()
        try:
            return OnnxProvider(model, spec.outside)
        except ValueError as err:
            raise SceneError(f"conductivity.model: {err}") from None
    if spec.provider == "http":
        import os

        from .coupling import HttpProvider

        url = spec.url or os.environ.get("GRAINHEAT_URL")
        if not url:
            raise SceneError("conductivity.url: the http provider needs the service URL "
                             "(or GRAINHEAT_URL)")
        return HttpProvider(url, os.environ.get("GRAINHEAT_API_TOKEN"), spec.outside)
    if spec.path:
        arrays = _load_npz(base / spec.path, ("kxx", "kyy", "kxy"), grid)
        field = np.column_stack([arrays["kxx"], arrays["kyy"], arrays["kxy"]])
    else:
        if spec.kxx is None or spec.kyy is None:
            raise SceneError("conductivity: the field provider needs kxx and kyy (or path)")
        field = np.column_stack([_cell_field(getattr(spec, c), grid, f"conductivity.{c}")
                                 for c in ("kxx", "kyy", "kxy")])
    return FieldProvider(field)


def run_scene(scene: Scene, base: Path, out: Path | None = None, progress=None,
              keep_arrays: bool = False) -> dict:
    """Run a scene; returns probes, mean temperature, profiles and the coupling report.

    With ``keep_arrays``, ``result["arrays"]`` holds the numpy series for callers that compare
    runs (not JSON): ``times`` (s, every step), ``mean`` (K), ``probes`` ({name: K}),
    ``snapshots`` ({output time: T per cell, K}).
    """
    t_start = time.perf_counter()
    g = scene.grid
    grid = Grid.graded(scene.domain.lx, scene.domain.ly, g.nx, g.ny, g.grading_x, g.grading_y)
    mat = scene.material
    micro = microstructure_of(scene.microstructure, grid, mat.conductivity, base)
    provider = provider_of(scene.conductivity, grid, base)
    bcs = {side: BoundaryCondition(**scene.boundary[side].model_dump())
           if side in scene.boundary else BoundaryCondition() for side in SIDES}
    n_steps = int(round(scene.time.end / scene.time.dt))
    loop = OnlineCoupling.start(provider, micro, mat.density, mat.heat_capacity, grid=grid,
                                bcs=bcs, temperature=scene.initial["temperature"],
                                dt=scene.time.dt, scheme=scene.time.scheme)
    solver = loop.solver
    schedule = sorted(scene.schedule, key=lambda e: e.time)
    change_steps = [int(round(e.time / scene.time.dt)) for e in schedule]
    out_steps = {int(round(t / scene.time.dt)): t for t in scene.output["times"]}
    probes = {p.name: grid.nearest_cell(p.x, p.y) for p in scene.probes}
    cells = np.array(list(probes.values()), dtype=np.int64)
    probe_table = np.empty((n_steps + 1, cells.size))
    mean_series = np.empty(n_steps + 1)
    probe_table[0], mean_series[0] = solver.temperature[cells], solver.mean_temperature()
    snapshots = {out_steps[0]: solver.temperature.copy()} if 0 in out_steps else {}
    # march between online updates, in chunks for the progress bar
    bounds = sorted({0, n_steps, *[s for s in change_steps if 0 <= s < n_steps],
                     *range(0, n_steps, CHUNK_STEPS)})
    pending = list(zip(change_steps, schedule))
    for a, b in zip(bounds[:-1], bounds[1:]):
        while pending and pending[0][0] <= a:
            loop.update(microstructure_of(pending.pop(0)[1], grid, mat.conductivity, base))
        wanted = [s - a for s in out_steps if a < s <= b]
        rec = solver.march(b - a, cells, wanted)
        probe_table[a + 1:b + 1], mean_series[a + 1:b + 1] = rec["probes"], rec["mean"]
        for k, s in enumerate(sorted(wanted)):
            snapshots[out_steps[s + a]] = rec["snapshots"][k]
        if progress is not None:
            progress(b - a)
    probe_series = {name: probe_table[:, c] for c, name in enumerate(probes)}
    times = np.arange(n_steps + 1) * scene.time.dt
    profiles = {p.name: _profile(grid, p, snapshots) for p in scene.profiles}
    result = {
        "cells": grid.n, "steps": n_steps, "dt_s": scene.time.dt, "scheme": scene.time.scheme,
        "final_mean_temperature_k": float(mean_series[-1]),
        "mean_temperature_k": {f"{t:g}": float(mean_series[int(round(t / scene.time.dt))])
                               for t in scene.output["times"]},
        "probes_k": {name: {f"{t:g}": float(series[int(round(t / scene.time.dt))])
                            for t in scene.output["times"]} for name, series in
                     probe_series.items()},
        "coupling": {"provider": scene.conductivity.provider,
                     "cells_outside_validity": getattr(provider, "cells_outside", 0),
                     "updates": loop.report.updates, "queries": loop.report.queries,
                     "cells_sent": loop.report.cells_sent,
                     "cells_sent_per_update": loop.report.sent_per_update,
                     "time_query_s": loop.report.time_query},
        "solver": {"assemblies": solver.stats.assemblies,
                   "factorizations": solver.stats.factorizations,
                   "time_assembly_s": solver.stats.time_assembly,
                   "time_factorization_s": solver.stats.time_factorization,
                   "time_steps_s": solver.stats.time_steps,
                   "time_per_step_s": solver.stats.time_steps / max(n_steps, 1),
                   "warnings": solver.stats.warnings},
    }
    if out is not None:
        from .output import write_outputs

        result["files"] = write_outputs(Path(out), grid, solver, times, mean_series,
                                        probe_series, snapshots, profiles, micro)
    if keep_arrays:
        result["arrays"] = {"times": times, "mean": mean_series, "probes": probe_series,
                            "snapshots": snapshots}
    result["wall_time_s"] = time.perf_counter() - t_start
    return result


def _profile(grid: Grid, spec: ProfileSpec, snapshots: dict) -> dict:
    if spec.x is not None:
        i = int(np.argmin(np.abs(grid.xc - spec.x) + 1e-12 * np.arange(grid.nx)))
        coord, cells = grid.yc, np.arange(grid.ny) * grid.nx + i
    else:
        j = int(np.argmin(np.abs(grid.yc - spec.y) + 1e-12 * np.arange(grid.ny)))
        coord, cells = grid.xc, j * grid.nx + np.arange(grid.nx)
    return {"coordinate_m": coord.tolist(), "axis": "y" if spec.x is not None else "x",
            "temperature_k": {f"{t:g}": snap[cells].tolist() for t, snap in snapshots.items()}}

