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
    [evolution]  every = 10.0, tolerance = 0.002   # or an evolving microstructure: keyframe
    [[evolution.maps]] time = 0.0, kind = ..., porosity = ..., fabric = ...   # maps (same
                                                    # forms), linear in time between them; an
                                                    # online update every `every` s sends the
                                                    # cells whose η or F moved by > tolerance

Sides not given are insulated.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from grainheat.services.contracts.limits import MAX_CELLS, MAX_MEMORY_GIB, MAX_STEPS  # fvm run's

from .coupling import FieldProvider, Microstructure, OnlineCoupling
from .grid import Grid
from .operators import SIDES, BoundaryCondition

Table = list[list[float]]


CHUNK_STEPS = 1000  # steps per compiled call between progress updates


class SceneError(ValueError):
    """A scene file is malformed or inconsistent; the message names the field."""


class _Strict(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


LENGTH_M = (1e-6, 1e6)      # physical ranges refused outside (issue 15): domain sides, m
CONDUCTIVITY = 1e4          # W/(m·K), above diamond's 2 200
TEMPERATURE_K = 1e5         # |T| of boundaries and the initial field, K (relative scale)
FLUX = 1e9                  # |q| of a flux side, W/m²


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


class GridSpec(_Strict):
    nx: int = Field(ge=1, le=4096)
    ny: int = Field(ge=1, le=4096)
    grading_x: float = Field(1.0, ge=0.5, le=2.0, description="ratio of consecutive cell widths")
    grading_y: float = Field(1.0, ge=0.5, le=2.0)


class MaterialSpec(_Strict):
    density: float = Field(2650.0, ge=1e-3, le=1e5, description="particle density ρs, kg/m³")
    heat_capacity: float = Field(100.0, ge=1e-3, le=1e6, description="particle cps, J/(kg·K)")
    conductivity: float = Field(100.0, ge=1e-6, le=CONDUCTIVITY,
                                description="particle k, W/(m·K)")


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
        if self.kind == "subregions" and not isinstance(self.porosity, list):
            raise ValueError("porosity: kind = 'subregions' needs a table [rows][columns]")
        _table(self.porosity, "porosity", 0.0, 1.0)
        _table(self.fabric, "fabric", -1.0, 1.0)  # f, or Fxx, Fyy in [0, 1] and |Fxy| <= 1/2
        return self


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
        if self.url is not None and not self.url.startswith(("http://", "https://")):
            raise ValueError(f"conductivity.url: needs http:// or https://, got {self.url!r}")
        return self


class BoundarySpec(_Strict):
    kind: Literal["temperature", "flux", "insulated"] = "insulated"
    value: float = 0.0

    @model_validator(mode="after")
    def _physical(self):
        limit = FLUX if self.kind == "flux" else TEMPERATURE_K
        if abs(self.value) > limit:
            raise ValueError(f"value: |{self.value:g}| is beyond {limit:g} "
                             f"({'W/m²' if self.kind == 'flux' else 'K'})")
        return self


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
        if self.tolerance is not None:
            return self  # adaptive: any time in [0, end] is reachable
        steps = self.end / self.dt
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
        times, and per step the probes' and the mean's series (float64)."""
        n = self.grid.nx * self.grid.ny
        per_step = 8 * (len(self.probes) + 2)
        return float(BYTES_PER_CELL * n + 8 * n * len(self.output["times"])
                     + per_step * (self.time.steps() + 1))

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
        from grainheat.services.inference.registry import default_model_path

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


@dataclass(frozen=True)
class _Event:
    """An online update: its time (s) and the microstructure then."""

    time: float
    micro: Callable[[], Microstructure]


def _events(scene: Scene, grid: Grid, base: Path) -> list[_Event]:
    """The online updates in time order: the schedule's entries, or for an evolution its
    t = 0 map first, then one every ``evolution.every`` s before the end, each the maps
    interpolated linearly in time (held after the last)."""
    k = scene.material.conductivity
    if scene.evolution is None:
        return [_Event(e.time, partial(microstructure_of, e, grid, k, base))
                for e in sorted(scene.schedule, key=lambda e: e.time)]
    evo = scene.evolution
    keys = [m.time for m in evo.maps]
    frames = [microstructure_of(m, grid, k, base) for m in evo.maps]

    def at(t: float) -> Microstructure:
        i = int(np.searchsorted(keys, t, side="right")) - 1
        if i >= len(keys) - 1:
            return frames[-1]
        w = (t - keys[i]) / (keys[i + 1] - keys[i])
        a, b = frames[i], frames[i + 1]
        return Microstructure((1 - w) * a.porosity + w * b.porosity,
                              (1 - w) * a.fabric + w * b.fabric,
                              (1 - w) * a.conductivity + w * b.conductivity)

    count = int(np.floor(scene.time.end / evo.every + 1e-9))
    times = [i * evo.every for i in range(count + 1) if i * evo.every < scene.time.end]
    return [_Event(t, partial(at, t)) for t in times]


def _update_costs(entries: list[dict]) -> dict:
    """Per-update costs (after the start), s: mean and largest of query + assembly +
    factorization, and how many updates sent cells and re-factorized."""
    if not entries:
        return {"count": 0}
    overhead = [e["query_s"] + e["assembly_s"] + e["factorization_s"] for e in entries]
    mean = {key: float(np.mean([e[key] for e in entries]))
            for key in ("cells_sent", "query_s", "assembly_s", "factorization_s")}
    return {"count": len(entries), **{f"{k}_mean": v for k, v in mean.items()},
            "overhead_s_mean": float(np.mean(overhead)),
            "overhead_s_max": float(np.max(overhead)),
            "with_cells_sent": sum(e["cells_sent"] > 0 for e in entries),
            "refactorized": sum(bool(e["refactorized"]) for e in entries)}


def _march_fixed(scene: Scene, solver, cells, schedule, update, progress):
    """Fixed dt: march between online updates, in chunks for the progress bar. Returns
    (times [m + 1], probes [m + 1, p], mean [m + 1], snapshots {output time: T})."""
    n_steps = scene.time.steps()
    change_steps = [int(round(e.time / scene.time.dt)) for e in schedule]
    out_steps = {int(round(t / scene.time.dt)): t for t in scene.output["times"]}
    probe_table = np.empty((n_steps + 1, cells.size))
    mean_series = np.empty(n_steps + 1)
    probe_table[0], mean_series[0] = solver.temperature[cells], solver.mean_temperature()
    snapshots = {out_steps[0]: solver.temperature.copy()} if 0 in out_steps else {}
    bounds = sorted({0, n_steps, *[s for s in change_steps if 0 <= s < n_steps],
                     *range(0, n_steps, CHUNK_STEPS)})
    pending = list(zip(change_steps, schedule))
    for a, b in zip(bounds[:-1], bounds[1:]):
        while pending and pending[0][0] <= a:
            update(pending.pop(0)[1])
        wanted = [s - a for s in out_steps if a < s <= b]
        rec = solver.march(b - a, cells, wanted)
        probe_table[a + 1:b + 1], mean_series[a + 1:b + 1] = rec["probes"], rec["mean"]
        for k, s in enumerate(sorted(wanted)):
            snapshots[out_steps[s + a]] = rec["snapshots"][k]
        if progress is not None:
            progress(b - a)
    return np.arange(n_steps + 1) * scene.time.dt, probe_table, mean_series, snapshots


def _march_adaptive(scene: Scene, solver, cells, schedule, update, progress):
    """Error-controlled steps from one online update to the next (each update time is hit
    exactly; the steady-state stop is allowed only after the last). Returns what
    :func:`_march_fixed` does (the times are the accepted steps) and the counts."""
    t_spec = scene.time
    times, probes, means = [0.0], [solver.temperature[cells].copy()], \
        [solver.mean_temperature()]
    outputs = sorted(scene.output["times"])
    snapshots = {0.0: solver.temperature.copy()} if outputs and outputs[0] == 0 else {}
    counts = {"steps": 0, "rejected_steps": 0, "solves": 0, "factorizations": 0,
              "steady_state_stop_s": None}
    bounds = [0.0, *[e.time for e in schedule if 0 < e.time < t_spec.end], t_spec.end]
    pending = list(schedule)
    for k, (a, b) in enumerate(zip(bounds[:-1], bounds[1:])):
        while pending and pending[0].time <= a:
            update(pending.pop(0))
        last = k == len(bounds) - 2
        rec = solver.integrate_adaptive(b - a, t_spec.tolerance,
                                        [t - a for t in outputs if a < t <= b], cells,
                                        first_step=min(t_spec.dt, b - a),
                                        steady_stop=last and t_spec.steady_stop)
        times.extend((a + rec["times"]).tolist())
        probes.extend(rec["probes"])
        means.extend(rec["mean"])
        snapshots.update({t: rec["snapshots"][t - a] for t in outputs if a < t <= b})
        for key in ("steps", "rejected_steps", "solves", "factorizations"):
            counts[key] += rec["counts"][key]
        if rec["counts"]["steady_state_stop_s"] is not None:
            counts["steady_state_stop_s"] = a + rec["counts"]["steady_state_stop_s"]
        if progress is not None:
            progress(b - a)
    return (np.array(times), np.array(probes, dtype=float).reshape(len(times), cells.size),
            np.array(means), snapshots, counts)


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
    events = _events(scene, grid, base)
    if scene.microstructure is None:  # an evolution: its t = 0 map
        micro = events.pop(0).micro()
    else:
        micro = microstructure_of(scene.microstructure, grid, mat.conductivity, base)
    provider = provider_of(scene.conductivity, grid, base)
    bcs = {side: BoundaryCondition(**scene.boundary[side].model_dump())
           if side in scene.boundary else BoundaryCondition() for side in SIDES}
    adaptive = scene.time.tolerance is not None
    n_steps = 0 if adaptive else scene.time.steps()
    loop = OnlineCoupling.start(provider, micro, mat.density, mat.heat_capacity, grid=grid,
                                bcs=bcs, temperature=scene.initial["temperature"],
                                dt=scene.time.dt, scheme=scene.time.scheme)
    solver = loop.solver
    probes = {p.name: grid.nearest_cell(p.x, p.y) for p in scene.probes}
    cells = np.array(list(probes.values()), dtype=np.int64)
    diagonal = not np.any(solver.conductivity[:, 2])
    evolution = scene.evolution

    def update(event: _Event) -> None:
        nonlocal diagonal
        loop.update(event.micro(), tolerance=evolution.tolerance if evolution else 0.0,
                    resend_all=bool(evolution and evolution.resend_all),
                    factorize=not adaptive)
        diagonal = diagonal and not np.any(solver.conductivity[:, 2])

    if adaptive:
        times, probe_table, mean_series, snapshots, counts = _march_adaptive(
            scene, solver, cells, events, update, progress)
    else:
        times, probe_table, mean_series, snapshots = _march_fixed(
            scene, solver, cells, events, update, progress)
        counts = {"steps": n_steps}
    probe_series = {name: probe_table[:, c] for c, name in enumerate(probes)}
    bounded = maximum_principle(scene, diagonal, [probe_table, mean_series,
                                                  solver.temperature, *snapshots.values()])
    if bounded.get("held") is False and not bounded.get("within_tolerance"):
        solver.stats.warnings.append(
            f"the discrete maximum principle failed: temperatures reach "
            f"[{bounded['min_k']:.6g}, {bounded['max_k']:.6g}] K outside the bounds "
            f"[{bounded['bounds_k'][0]:.6g}, {bounded['bounds_k'][1]:.6g}] K"
            + (" (Crank–Nicolson rings at this dt: use bdf2 or euler)"
               if scene.time.scheme == "crank-nicolson" else "")
            + (" (K_xy makes the scheme non-monotone: the nearer |K_xy| is to "
               "sqrt(Kxx Kyy), the larger the excursion; a grid along K's principal axes "
               "has none)" if not diagonal else ""))
    at = {t: int(np.argmin(np.abs(times - t))) for t in scene.output["times"]}
    profiles = {p.name: _profile(grid, p, snapshots) for p in scene.profiles}
    result = {
        "cells": grid.n, "steps": counts["steps"], "dt_s": scene.time.dt,
        "scheme": f"adaptive, {scene.time.tolerance:g} K" if adaptive else scene.time.scheme,
        "stepping": counts,
        "maximum_principle": bounded,
        "final_mean_temperature_k": float(mean_series[-1]),
        "mean_temperature_k": {f"{t:g}": float(mean_series[at[t]])
                               for t in scene.output["times"]},
        "probes_k": {name: {f"{t:g}": float(series[at[t]])
                            for t in scene.output["times"]} for name, series in
                     probe_series.items()},
        "coupling": {"provider": scene.conductivity.provider,
                     "cells_outside_validity": getattr(provider, "cells_outside", 0),
                     "updates": loop.report.updates, "queries": loop.report.queries,
                     "cells_sent": loop.report.cells_sent,
                     "cells_sent_per_update": loop.report.sent_per_update,
                     "time_query_s": loop.report.time_query,
                     "online_updates": _update_costs(loop.report.per_update)},
        "solver": {"assemblies": solver.stats.assemblies,
                   "factorizations": solver.stats.factorizations,
                   "time_assembly_s": solver.stats.time_assembly,
                   "time_factorization_s": solver.stats.time_factorization,
                   "time_steps_s": solver.stats.time_steps,
                   "time_per_step_s": solver.stats.time_steps / max(counts["steps"], 1),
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


DMP_TOLERANCE = 1e-9  # relative to the bounds' span (at least 1 K): the solves are exact to
                      # round-off, O(n eps) ~ 1e-12 for 10⁴ cells; three decades of margin


def maximum_principle(scene: Scene, diagonal: bool, fields) -> dict:
    """The discrete maximum principle: with no flux side and no source, the exact solution
    stays within [min, max] of the initial temperature and the fixed boundary ones, for any
    SPD K. Only implicit Euler at a fixed step with diagonal K (an M-matrix) guarantees it
    (``guaranteed``); BDF2, Crank–Nicolson, the error controller and K_xy do not, and they
    are checked all the same (the stress campaign in docs/benchmarks.md). The controller's
    answer may leave the bounds by its own local error: ``within_tolerance`` says whether
    the excursion is within ``time.tolerance``. ``fields``: what the run recorded (probes
    and mean at every step, the fields at the output times and at the end)."""
    sides = scene.boundary.values()
    if any(b.kind == "flux" and b.value != 0 for b in sides):
        return {"checked": False, "why": "a flux side adds heat (no maximum principle)"}
    fixed = [b.value for b in sides if b.kind == "temperature"]
    lo = min([scene.initial["temperature"], *fixed])
    hi = max([scene.initial["temperature"], *fixed])
    values = [np.asarray(f) for f in fields if np.size(f)]
    t_min = float(min(v.min() for v in values))
    t_max = float(max(v.max() for v in values))
    slack = DMP_TOLERANCE * max(hi - lo, 1.0)
    held = bool(lo - slack <= t_min and t_max <= hi + slack)
    tolerance = scene.time.tolerance
    out = {"checked": True, "held": held,
           "guaranteed": diagonal and scene.time.scheme == "euler" and tolerance is None,
           "bounds_k": [lo, hi], "min_k": t_min, "max_k": t_max,
           "on": "probes and mean at every step, every cell at the output times and the end"}
    if not diagonal:
        out["why"] = "K has off-diagonal terms: the scheme does not guarantee the bounds"
    if not held and tolerance is not None:
        out["within_tolerance"] = bool(max(lo - t_min, t_max - hi) <= tolerance)
    return out


def _profile(grid: Grid, spec: ProfileSpec, snapshots: dict) -> dict:
    if spec.x is not None:
        i = int(np.argmin(np.abs(grid.xc - spec.x) + 1e-12 * np.arange(grid.nx)))
        coord, cells = grid.yc, np.arange(grid.ny) * grid.nx + i
    else:
        j = int(np.argmin(np.abs(grid.yc - spec.y) + 1e-12 * np.arange(grid.ny)))
        coord, cells = grid.xc, j * grid.nx + np.arange(grid.nx)
    return {"coordinate_m": coord.tolist(), "axis": "y" if spec.x is not None else "x",
            "temperature_k": {f"{t:g}": snap[cells].tolist() for t, snap in snapshots.items()}}

