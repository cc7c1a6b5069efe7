"""The validation scene end to end (docs/method.md §6): sub-region microstructure, DEM heat on the
frozen network, the FVM without ML (direct K) and with ML (K from the real service), and the
comparison.

Error measures (docs/method.md §6): for the mean temperature and the probes A and B,
``max_t |T_FVM(t) − T_DEM(t)| / 100 K`` in %: with fixed steps in both over the DEM's steps
that are FVM steps; with the FVM's controller or the DEM's over the FVM's own step times, the
DEM interpolated linearly to them; also over t ≥
``resolved_after`` only, the time by which heat has diffused across one FVM cell (before it the
FVM cannot resolve the sudden 100 K at the bottom, whatever its K). Along the four profiles:
the RMS difference over the profile's cells, at each output time.
"""
from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator

from grainheat.clients.api.client import ConductivityClient
from grainheat.clients.fvm.grid import aligned_wall_layer
from grainheat.clients.fvm.operators import BoundaryCondition
from grainheat.clients.fvm.scene import (
    BoundarySpec,
    ConductivitySpec,
    DomainSpec,
    GradeSpec,
    GridSpec,
    MaterialSpec,
    MicrostructureSpec,
    ProbeSpec,
    ProfileSpec,
    SceneError,
    TimeSpec,
    load_scene,
)
from grainheat.clients.fvm.simulation import run_scene
from grainheat.clients.fvm.solver import solve_steady
from grainheat.db.export import dataset
from grainheat.db.store import Store
from grainheat.services.contracts.wire import Outside
from grainheat.services.dem.thermal import FrozenNetwork, contact_graph
from grainheat.services.inference.launch import start_service, stop_service
from grainheat.services.rve.heating import (
    HEAT_ORDER,
    HEAT_TOLERANCE,
    coupled_step_time,
    explicit_check,
    heated_graph,
    solve_heat,
)
from grainheat.services.rve.packing import Packing
from grainheat.services.rve.subregions import SubregionMaps, homogenize_subregions

from .sampling import CellSampler, cell_of_disks, nearest_index
from .wall_layer import WallLayer
from .wall_layer import measure as measure_wall_layer

log = logging.getLogger("grainheat.validate")
BASE_SCENE = Path(__file__).resolve().parent.parent / "baseline_isotropic.toml"
ROWS, COLUMNS = 2, 10
OUTPUT_TIMES = (500.0, 1000.0, 2000.0, 5000.0)
TEMPERATURE_SCALE = 100.0  # K, the bottom wall's temperature: errors are in % of it
GRADE_FIRST, GRADE_RATIO = 0.008, 1.4  # m, -: the FVM grid's wall layer (docs/method.md §6:
# the mean within 0.15 % from t = 0 on every packing of the suite, the FVM stage 1.6× the
# uniform grid's)


class Laps:
    """Wall times of consecutive stages: each :meth:`lap` is the time since the previous one
    (or ``start``, a ``time.perf_counter()``), so the stages add up to :meth:`total`."""

    def __init__(self, start: float | None = None):
        self.walls: dict[str, float] = {}
        self.start = time.perf_counter() if start is None else start
        self.last = self.start

    def lap(self, name: str) -> float:
        """Book the time since the last lap to ``name`` (added to it if it ran before), s."""
        now = time.perf_counter()
        self.walls[name] = self.walls.get(name, 0.0) + now - self.last
        self.last = now
        return self.walls[name]

    def total(self) -> float:
        """s from the start to the last lap: the sum of the stages."""
        return self.last - self.start


class ValidationSettings(BaseModel):
    """Numerical settings of the scene (defaults: docs/method.md §6)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    nx: int | None = Field(None, ge=1, description="FVM cells across; None: 80 × 16 on the "
                                                    "paper's box, cells of that size on others")
    ny: int | None = Field(None, ge=1, description="FVM cells up")
    t_end: float = Field(5000.0, gt=0, description="s")
    fvm_tolerance: float | None = Field(None, gt=0, le=10.0,
                                        description="K: error-controlled FVM steps with this "
                                                    "local error instead of fvm_dt")
    fvm_dt: float = Field(1.0, gt=0, le=100.0,
                          description="s, implicit Euler (with fvm_tolerance: the first step); "
                                      "it must divide t_end")
    fvm_scheme: str = Field("euler", description="with a fixed dt: euler (the method), bdf2")
    checks: bool = Field(True, description="the explicit pipe-model check (and, with "
                                           "coupled_timing, the coupled-DEM timing)")
    coupled_timing: bool = Field(False, description="time the explicit coupled DEM over "
                                                    "coupled_steps for the speed-up figure: "
                                                    "it compiles the whole DEM engine (8.5 s "
                                                    "once after an install), so only for the "
                                                    "report")
    heat_tolerance: float = Field(HEAT_TOLERANCE, gt=0, le=10.0,
                                  description="K: local error per step of the error-controlled "
                                              "DEM heat (BDF of heat_order on the frozen "
                                              "network)")
    heat_order: int = Field(HEAT_ORDER, ge=1, le=4, description="its BDF order")
    heat_steps: tuple[tuple[float, float], ...] | None = Field(
        None, description="((until s, dt s), ...): fixed stages of heat_scheme instead of the "
                          "controller (e.g. heating.STAGED_STEPS)")
    heat_scheme: str = Field("bdf2", description="with heat_steps: bdf2 or euler")
    explicit_window: float = Field(100.0, gt=0, description="s of explicit pipe model for the "
                                                            "check (on a step)")
    coupled_steps: int = Field(400, ge=1, description="mechanical steps timed for the "
                                                      "coupled-DEM extrapolation")
    outside: Outside = Field("clamp", description="what the service does with (η, f) outside "
                                                  "its validity region")
    resolution_check: bool = Field(False, description="also run the direct-K FVM on a 2× "
                                                      "finer grid, dt / 4")
    probe_window: int = Field(3, ge=1, description="a probe averages the window × window "
                                                   "cells around the point (odd)")
    probe_a: tuple[float, float] | None = Field(None, description="m from the box's lower-"
                                                                  "left corner; None: (W/2, "
                                                                  "0.4 m) scaled to the box")
    probe_b: tuple[float, float] | None = Field(None, description="m from the box's lower-"
                                                                  "left corner; None: (0.08 m, "
                                                                  "0.4 m) scaled to the box")
    wall_resistance: bool = Field(True, description="the heated wall as 100 K behind the "
                                                    "packing's wall-layer resistance "
                                                    "(wall_layer.py) instead of held at 100 K")
    wall_rule: Literal["columns", "layer", "half_excess"] = Field(
        "columns", description="the wall layer's R (wall_layer.py): up to the plane two "
                               "diameters in per sub-region column, the same over the whole "
                               "wall, or half the whole box's steady excess")
    grade_first: float | None = Field(GRADE_FIRST, gt=0, description="m: the FVM's first cell "
                                                                     "at the heated wall, "
                                                                     "graded up to the uniform "
                                                                     "cell; None: uniform")
    grade_ratio: float = Field(GRADE_RATIO, gt=1.0, le=2.0, description="growth of its "
                                                                        "consecutive cells")

    @field_validator("fvm_dt")
    @classmethod
    def _dt_divides_the_run(cls, dt: float, info: ValidationInfo) -> float:
        t_end = info.data.get("t_end")
        if info.data.get("fvm_tolerance") is None and t_end is not None and (
                t_end / dt != round(t_end / dt)):
            raise ValueError(f"a fixed step must divide t_end = {t_end:g} s")
        return dt

    @field_validator("heat_steps")
    @classmethod
    def _heat_stages_end_with_the_run(cls, steps: tuple | None,
                                      info: ValidationInfo) -> tuple | None:
        t_end = info.data.get("t_end")
        if steps is not None and t_end is not None and abs(steps[-1][0] - t_end) > 1e-9:
            raise ValueError(f"the heat stages end at {steps[-1][0]:g} s, the scene at "
                             f"{t_end:g} s")
        return steps


def probe_points(width: float, height: float, settings: ValidationSettings) -> dict:
    """A: the centre of the box in its upper part; B: near the left wall, same height
    (docs/method.md §6). For the paper's box: A = (1.2692, 0.4) m, B = (0.08, 0.4) m."""
    a = settings.probe_a or (0.5 * width, 0.4 / 0.5077 * height)
    b = settings.probe_b or (0.08 / 2.5384 * width, 0.4 / 0.5077 * height)
    return {"A": tuple(map(float, a)), "B": tuple(map(float, b))}


def probe_window_cells(grid, cell: int, window: int) -> np.ndarray:
    """The window × window cells centred on ``cell`` (row-major), clipped to the grid."""
    if window < 1 or window % 2 == 0:
        raise ValueError(f"probe_window must be an odd number >= 1, got {window}")
    i, j, half = cell % grid.nx, cell // grid.nx, window // 2
    cols = np.arange(max(i - half, 0), min(i + half + 1, grid.nx))
    rows = np.arange(max(j - half, 0), min(j + half + 1, grid.ny))
    return (rows[:, None] * grid.nx + cols[None, :]).ravel()


def grid_spec(width: float, height: float, settings: ValidationSettings) -> GridSpec:
    """The FVM grid: ``settings``' nx × ny uniform cells, the bottom ones replaced, with
    ``grade_first``, by a wall layer from that first cell growing by ``grade_ratio`` that
    fills whole uniform cells (:func:`..fvm.grid.aligned_wall_layer`): above it every face is
    the uniform grid's, so the probe windows and the DEM's cells there are the same squares.
    A box whose layer would span more than half its uniform cells (a small one), or whose
    cells are finer than the first cell, stays uniform (``grid.graded`` in the summary)."""
    assert settings.nx is not None and settings.ny is not None  # filled in by the caller
    if settings.grade_first is None:
        return GridSpec(nx=settings.nx, ny=settings.ny)
    cell = height / settings.ny
    try:
        k, m = aligned_wall_layer(cell, settings.grade_first, settings.grade_ratio)
    except ValueError:  # cells already finer than the first one
        return GridSpec(nx=settings.nx, ny=settings.ny)
    if 2 * k > settings.ny:  # a small box: the layer would fill most of it; stay uniform
        return GridSpec(nx=settings.nx, ny=settings.ny)
    return GridSpec(nx=settings.nx, ny=settings.ny - k + m,
                    grade=GradeSpec(side="bottom", first=settings.grade_first,
                                    ratio=settings.grade_ratio, span=k * cell, cells=m))


def fvm_scene(packing: Packing, maps: SubregionMaps, settings: ValidationSettings,
              probes: dict, conductivity, cell_probes: dict | None = None, wall=None):
    """The FVM scene of the validation box with the sub-regions' (η, f) and ``conductivity``
    (a :class:`ConductivitySpec`): the baseline scene's boundary and initial conditions, on
    :func:`grid_spec`'s grid; with ``wall`` (a :class:`.wall_layer.WallLayer`) and
    ``settings.wall_resistance`` the heated wall is its 100 K behind the wall layer's R."""
    m = packing.spec.material
    base, _ = load_scene(BASE_SCENE)
    w, h = packing.spec.width, packing.spec.height
    boundary = dict(base.boundary)
    if wall is not None and settings.wall_resistance and wall.resistance > 0:
        boundary["bottom"] = BoundarySpec(kind="convective", value=TEMPERATURE_SCALE,
                                          h=wall.conductance)
    return base.model_copy(update={
        "domain": DomainSpec(lx=w, ly=h),
        "grid": grid_spec(w, h, settings),
        "boundary": boundary,
        "material": MaterialSpec(density=m.density, heat_capacity=m.heat_capacity,
                                 conductivity=m.conductivity),
        "microstructure": MicrostructureSpec(
            kind="subregions", porosity=maps.porosity.tolist(),
            fabric=maps.scalar_fabric.tolist(),
            stress=None if maps.stress is None else maps.stress.tolist(),
            coordination=maps.coordination.tolist()),
        "conductivity": conductivity,
        "time": TimeSpec(dt=settings.fvm_dt, end=settings.t_end, scheme=settings.fvm_scheme,
                         tolerance=settings.fvm_tolerance),
        "output": {"times": list(OUTPUT_TIMES)},
        "probes": [ProbeSpec(name=k, x=v[0], y=v[1])
                   for k, v in (cell_probes or probes).items()],
        "profiles": [ProfileSpec(name="vertical_A", x=probes["A"][0]),
                     ProfileSpec(name="vertical_B", x=probes["B"][0]),
                     ProfileSpec(name="horizontal_mid", y=0.5 * h),
                     ProfileSpec(name="horizontal_AB", y=probes["A"][1])],
    })


@dataclass
class DemReference:
    """The DEM side of the scene on one FVM grid (stages 2–3): the sub-regions' maps, the
    grid and its probe windows, and the frozen-network heat solution sampled on it. One
    reference serves every FVM run on that grid (:func:`compare`)."""

    settings: ValidationSettings  # with nx, ny filled in
    maps: SubregionMaps
    grid: Any
    probes: dict  # name -> (x, y) m
    windows: list  # per probe, the cells averaged
    heat: Any  # HeatSolution
    sampler: CellSampler
    graph: Any
    walls: dict  # s, the stages' wall times (subregions, setup, dem_heat, sampling)
    dem_fields: dict  # output time s -> the DEM's cell means on the grid, K [ny, nx]
    profiles: dict  # profile name -> (rows, columns) of its cells
    wall: WallLayer | None = None  # the heated wall's layer (settings.wall_resistance)


def grid_summary(reference: DemReference) -> dict:
    """Which grid and heated wall ran: the cells up (nx, ny above are the uniform grid's),
    the first cell and ratio of the wall layer, and the wall layer's resistance if on."""
    settings, grid, wall = reference.settings, reference.grid, reference.wall
    on = wall is not None and settings.wall_resistance and wall.resistance > 0
    graded = int(grid.ny) != settings.ny
    return {"cells_y": int(grid.ny), "first_cell_m": float(grid.dy[0]), "graded": graded,
            "grade_ratio": settings.grade_ratio if graded else None,
            "wall_resistance": bool(on),
            "wall_layer": None if wall is None else wall.summary()}


def probe_layout(packing: Packing, settings: ValidationSettings):
    """The scene's FVM grid (``settings``' nx × ny), its probe points, their window cells and
    the cell of each disk centre; refuses a grid whose probe windows hold no disk."""
    w, h = packing.spec.width, packing.spec.height
    grid = grid_spec(w, h, settings).build(w, h)
    probes = probe_points(w, h, settings)
    windows = [probe_window_cells(grid, grid.nearest_cell(*p), settings.probe_window)
               for p in probes.values()]
    cell_of_disk = cell_of_disks(packing.position, grid.x_faces, grid.y_faces)
    holds = np.bincount(cell_of_disk, minlength=grid.n)
    if any(holds[c].sum() == 0 for c in windows):
        raise ValueError(f"a probe cell of the {settings.nx} × {settings.ny} grid holds no "
                         "disk centre: the cells are smaller than the disks; use a coarser grid")
    return grid, probes, windows, cell_of_disk


def dem_reference(packing: Packing, settings: ValidationSettings | None = None,
                  progress=None, laps: Laps | None = None) -> DemReference:
    """Sub-region microstructure and the DEM heat solution on the scene's FVM grid; its
    stages are booked on ``laps`` (a new clock if None) and kept in ``walls``."""
    laps = laps or Laps()
    settings = settings or ValidationSettings()
    packing = packing.shifted_to_origin()  # the box's frame: probes and grid relative to it
    spec, material = packing.spec, packing.spec.material
    w, h = spec.width, spec.height
    per = max(1, round(8 * w / 2.5384))  # cells per sub-region side, 8 on the paper's box
    nx, ny = settings.nx or COLUMNS * per, settings.ny or ROWS * per
    settings = settings.model_copy(update={"nx": nx, "ny": ny})
    walls = {}

    # 3. the local microstructure
    # (with the Love–Weber stress of the contacts' elastic normal forces, the state-aware
    # model's inputs, measured as the database's RVEs are: db.export.window_measures)
    maps = homogenize_subregions(packing.position, packing.radius, packing.pairs,
                                 (0.0, w, 0.0, h), ROWS, COLUMNS,
                                 young_modulus=material.young_modulus)
    walls["subregions"] = laps.lap("subregions")

    # 2. the DEM heat solution, sampled on the FVM grid
    grid, probes, windows, cell_of_disk = probe_layout(packing, settings)
    wall = None
    if settings.wall_resistance:  # the steady network against the continuum (wall_layer.py)
        wall = measure_wall_layer(packing, maps, grid, COLUMNS, settings.wall_rule)
        walls["wall_layer"] = laps.lap("wall_layer")
    graph = heated_graph(packing, material, TEMPERATURE_SCALE)
    area = np.pi * packing.radius**2
    walls["setup"] = laps.lap("setup")
    heat = solve_heat(graph, area, cell_of_disk, windows, settings.heat_steps,
                      settings.heat_scheme, (settings.explicit_window, *OUTPUT_TIMES), progress,
                      t_end=settings.t_end, tolerance=settings.heat_tolerance,
                      order=settings.heat_order)
    walls["dem_heat"] = laps.lap("dem_heat")
    sampler = CellSampler(packing.position, area, grid.x_faces, grid.y_faces, heat.active)
    dem_fields = {t: sampler.field(heat.snapshots[t]) for t in OUTPUT_TIMES}
    profiles = profile_cells(grid, probes, h)
    walls["sampling"] = laps.lap("sampling")
    return DemReference(settings=settings, maps=maps, grid=grid, probes=probes,
                        windows=windows, heat=heat, sampler=sampler, graph=graph, walls=walls,
                        dem_fields=dem_fields, profiles=profiles, wall=wall)


def run_fvm(packing: Packing, reference: DemReference, conductivity,
            settings: ValidationSettings | None = None) -> dict:
    """One FVM run of the scene on the reference's grid with ``conductivity`` (a
    :class:`ConductivitySpec`), ``settings``' time stepping (default: the reference's);
    every cell of the probe windows is a probe (``compare`` averages them)."""
    settings = (settings or reference.settings).model_copy(
        update={"nx": reference.settings.nx, "ny": reference.settings.ny})
    grid = reference.grid
    cell_probes = {f"{name}#{k}": (float(grid.xc[c % grid.nx]), float(grid.yc[c // grid.nx]))
                   for name, window in zip(reference.probes, reference.windows)
                   for k, c in enumerate(window)}
    return run_scene(fvm_scene(packing, reference.maps, settings, reference.probes,
                               conductivity, cell_probes, reference.wall), BASE_SCENE.parent,
                     keep_arrays=True)


def direct_conductivity(packing: Packing, maps: SubregionMaps):
    """The sub-regions' own Eq. 17 K (W/(m·K)) as a field provider: no surrogate."""
    k = packing.spec.material.conductivity
    return ConductivitySpec(provider="field", kxx=(k * maps.conductivity[..., 0]).tolist(),
                            kyy=(k * maps.conductivity[..., 1]).tolist(),
                            kxy=(k * maps.conductivity[..., 2]).tolist())


def resolved_after(packing: Packing, reference: DemReference) -> float:
    """s: the time by which heat has diffused across one uniform FVM cell, H/ny (module
    docstring; the same on a graded grid, whose wall layer resolves the start sooner, so the
    error views stay comparable)."""
    material, maps, ny = packing.spec.material, reference.maps, reference.settings.ny
    assert ny is not None  # dem_reference fills it in
    alpha = np.mean(material.conductivity * maps.conductivity[..., 1]) / (
        material.density * material.heat_capacity * (1 - maps.porosity.mean()))
    return float((packing.spec.height / ny) ** 2 / alpha)


def compare(packing: Packing, reference: DemReference, run: dict,
            settings: ValidationSettings | None = None) -> dict:
    """The errors of one FVM ``run`` (from :func:`run_fvm` with ``settings``' stepping)
    against the DEM reference (module docstring). Adds the probe-window means and the
    sampled series, the times compared and the fields to ``run["arrays"]``. Returns
    ``errors``, ``errors_resolved`` and ``errors_at_output_times`` (% of 100 K, A, B and
    the mean: max over all times, after one cell's diffusion time, at the output times),
    ``profile_rms_k`` and ``probes_k``."""
    settings = settings or reference.settings
    heat, probes, windows, grid = (reference.heat, reference.probes, reference.windows,
                                   reference.grid)
    arrays = run["arrays"]
    arrays["probes"] = {p: np.mean([arrays["probes"][f"{p}#{k}"] for k in
                                    range(len(windows[c]))], axis=0)
                        for c, p in enumerate(probes)}
    dem_all = {"mean": heat.mean, **{name: heat.cells[:, c] for c, name in enumerate(probes)}}
    if settings.fvm_tolerance is not None or not heat.fixed_steps:
        # the FVM's own step times, the DEM interpolated to them (the cubic through its four
        # nearest steps): between its steps the FVM has no answer of its own, and the
        # controlled DEM's steps are rarely FVM steps
        times = np.asarray(arrays["times"])
        interpolated = heat.series_at(times)
        dem_series = {key: interpolated[:, c] for c, key in enumerate(dem_all)}
        fvm_series = {"mean": np.asarray(arrays["mean"]),
                      **{p: np.asarray(arrays["probes"][p]) for p in probes}}
    else:  # the DEM's times that are FVM steps
        step_of = heat.times / settings.fvm_dt
        common = np.abs(step_of - np.rint(step_of)) < 1e-9
        times = heat.times[common]
        index = np.rint(times / settings.fvm_dt).astype(int)
        dem_series = {key: v[common] for key, v in dem_all.items()}
        fvm_series = {"mean": arrays["mean"][index],
                      **{p: arrays["probes"][p][index] for p in probes}}
    late = times >= resolved_after(packing, reference)

    def at(series, t):
        return np.interp(t, arrays["times"], series)

    diffs = {key: 100.0 * np.abs(fvm_series[key] - dem_series[key]) / TEMPERATURE_SCALE
             for key in ("A", "B", "mean")}
    errors: dict[str, Any] = {key: float(d.max()) for key, d in diffs.items()}
    errors["at_time_s"] = {key: float(times[np.argmax(d)]) for key, d in diffs.items()}
    dem_fields = reference.dem_fields
    fields = {t: arrays["snapshots"][t].reshape(grid.ny, grid.nx) for t in OUTPUT_TIMES}
    arrays["fields"] = fields
    arrays["sampled"] = fvm_series
    arrays["compared_times"] = times
    arrays["dem_sampled"] = dem_series
    outputs = np.asarray(OUTPUT_TIMES, dtype=float)
    return {"errors": errors,
            "errors_resolved": {key: float(d[late].max()) for key, d in diffs.items()},
            # the third reading: only the output times (the paper's figures), both series
            # interpolated there (the FVM steps onto them; the DEM's cubic in between)
            "errors_at_output_times": {
                key: float(100.0 * np.max(np.abs(np.interp(outputs, times, fvm_series[key])
                                                 - np.interp(outputs, times,
                                                             dem_series[key])))
                           / TEMPERATURE_SCALE) for key in ("A", "B", "mean")},
            "profile_rms_k": {
                p: {f"{t:g}": _rms(fields[t][rows, cols] - dem_fields[t][rows, cols])
                    for t in OUTPUT_TIMES} for p, (rows, cols) in reference.profiles.items()},
            "probes_k": {p: {f"{t:g}": float(at(arrays["probes"][p], [t])[0])
                             for t in OUTPUT_TIMES} for p in probes}}


@dataclass(frozen=True)
class Checks:
    """Stage 2's checks of the DEM reference: the explicit pipe model over a window and the
    coupled DEM's time per step (None when the settings skip them)."""

    explicit: dict | None
    coupled: dict | None
    wall_time: float  # s


@dataclass(frozen=True)
class ServiceAnswer:
    """The service's K for the sub-regions, as the "with ML" run used it."""

    conductivity: np.ndarray  # [ROWS, COLUMNS, 3] (Kxx, Kyy, Kxy), W/(m·K)
    inside: np.ndarray  # [ROWS, COLUMNS] bool: (η, f) inside the model's validity region
    card: dict
    sd: np.ndarray | None = None  # [ROWS, COLUMNS, 3] σ of K, W/(m·K), if the model has it


@dataclass(frozen=True)
class ReportArrays:
    """The numpy series and fields behind the report's figures (not JSON)."""

    heat: Any  # HeatSolution
    dem_fields: dict
    maps: SubregionMaps
    ml_k: np.ndarray
    inside: np.ndarray
    grid: Any
    runs: dict  # run name -> the FVM run with its arrays
    dem_series: dict
    dem_times: np.ndarray
    profiles: dict


@dataclass(frozen=True)
class ValidationResult:
    """What :func:`run_validation` returns: the JSON-able summary (``grainheat validate
    --json``) and the arrays for the report."""

    summary: dict
    arrays: ReportArrays


def run_checks(packing: Packing, reference: DemReference) -> Checks:
    """The explicit pipe-model check over the reference's first window and the coupled DEM's
    time per step (docs/validation.md), as far as the settings ask for them."""
    settings, material = reference.settings, packing.spec.material
    t0 = time.perf_counter()
    explicit = coupled = None
    if settings.checks:
        explicit = explicit_check(packing, material, reference.graph,
                                  reference.heat.snapshots[float(settings.explicit_window)],
                                  settings.explicit_window)
        if settings.coupled_timing:
            coupled = coupled_step_time(packing, material, settings.coupled_steps)
    return Checks(explicit, coupled, time.perf_counter() - t0)


class BackgroundService:
    """The inference service on a free loopback port, started in a thread at once: its own
    start-up (a child process importing onnxruntime and FastAPI, ~1.6 s) then overlaps
    whatever this process does meanwhile. :meth:`wait` gives (process, base URL) once it is
    ready; :meth:`close` stops it (after waiting for a start still under way)."""

    def __init__(self, model: Path):
        self._result: tuple[Any, str] | None = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._start, args=(model,), daemon=True,
                                        name="grainheat-service-start")
        self._thread.start()

    def _start(self, model: Path) -> None:
        try:
            self._result = start_service(model)
        except BaseException as err:  # handed to the caller by wait()
            self._error = err

    def wait(self) -> tuple[Any, str]:
        self._thread.join()
        if self._error is not None:
            raise self._error
        assert self._result is not None
        return self._result

    def close(self) -> None:
        self._thread.join()
        if self._result is not None:
            stop_service(self._result[0])
            self._result = None


def run_with_ml(packing: Packing, reference: DemReference, service: BackgroundService | Path,
                laps: Laps) -> tuple[dict, ServiceAnswer]:
    """The FVM with K from the real inference service (``service``, or a model file to start
    it from now; stopped after); books service_start (what is left to wait of its start),
    service_query (the sub-regions' K and the model card, for the report), fvm_with_ml and
    service_stop on ``laps``."""
    settings, maps = reference.settings, reference.maps
    if not isinstance(service, BackgroundService):
        service = BackgroundService(service)
    try:
        _, url = service.wait()
        laps.lap("service_start")
        with ConductivityClient(url) as client:
            stress = None if maps.stress is None else maps.stress.reshape(-1, 3)
            answer = client.conductivity(maps.porosity.ravel(), maps.scalar_fabric.ravel(),
                                         packing.spec.material.conductivity, settings.outside,
                                         stress=stress,
                                         coordination=maps.coordination.ravel())
            card = client.model()
        ml = ConductivitySpec(provider="http", url=url, outside=settings.outside)
        laps.lap("service_query")
        run = run_fvm(packing, reference, ml)
        laps.lap("fvm_with_ml")
    finally:
        service.close()
        laps.lap("service_stop")
    sd = None if answer.k_sd is None else np.asarray(answer.k_sd).reshape(ROWS, COLUMNS, 3)
    return run, ServiceAnswer(np.asarray(answer.conductivity).reshape(ROWS, COLUMNS, 3),
                              np.asarray(answer.inside).reshape(ROWS, COLUMNS), card, sd)


def uncertainty_band(packing: Packing, reference: DemReference, ml_run: dict,
                     answer: ServiceAnswer) -> dict | None:
    """The FVM temperature band that the model's σ of K implies (issue 21): two more runs,
    with every sub-region's Kxx and Kyy at K + σ and at K − σ (Kxy as answered) — the band if
    the sub-regions' errors are fully correlated, the wider reading — compared at the "with
    ML" run's times. Per point (A, B, the mean): the band's half-width, max over time, % of
    100 K; the share of the compared times at which the DEM lies inside the band; and
    whether it does at the time of the largest error. None if the model gives no σ."""
    if answer.sd is None:
        return None
    times = np.asarray(ml_run["arrays"]["compared_times"])
    dem = ml_run["arrays"]["dem_sampled"]
    series = {}
    for sign in (1.0, -1.0):
        k = answer.conductivity + sign * answer.sd * np.array([1.0, 1.0, 0.0])
        try:  # a σ as large as K (far outside the data) leaves no SPD tensor at K − σ
            run = run_fvm(packing, reference, ConductivitySpec(
                provider="field", kxx=k[..., 0].tolist(), kyy=k[..., 1].tolist(),
                kxy=answer.conductivity[..., 2].tolist()))
        except (ValueError, SceneError) as err:
            log.warning("no σ band: the FVM at K %s σ is refused (%s)",
                        "+" if sign > 0 else "−", err)
            return {"method": "unavailable", "reason": str(err)}
        compare(packing, reference, run)
        arrays = run["arrays"]
        series[sign] = {key: np.interp(times, arrays["compared_times"], arrays["sampled"][key])
                        for key in ("A", "B", "mean")}
    out: dict[str, Any] = {
        "method": "FVM runs at K + σ and K − σ in every sub-region together",
        "sigma_percent_of_k": {
            axis: float(100 * np.mean(answer.sd[..., c] / answer.conductivity[..., c]))
            for c, axis in enumerate(("kxx", "kyy"))},
        "band_percent": {}, "dem_inside_fraction": {}, "dem_inside_at_worst_time": {}}
    ml = ml_run["arrays"]["sampled"]
    for key in ("A", "B", "mean"):
        lo = np.minimum(series[1.0][key], series[-1.0][key])
        hi = np.maximum(series[1.0][key], series[-1.0][key])
        inside = (dem[key] >= lo) & (dem[key] <= hi)
        worst = int(np.argmax(np.abs(np.asarray(ml[key]) - dem[key])))
        out["band_percent"][key] = float(100 * np.max(hi - lo) / 2 / TEMPERATURE_SCALE)
        out["dem_inside_fraction"][key] = float(inside.mean())
        out["dem_inside_at_worst_time"][key] = bool(inside[worst])
    return out


def resolution_check(packing: Packing, reference: DemReference, base_mean_error: float,
                     answer: ServiceAnswer, db: Path | None) -> dict:
    """The direct-K FVM on a 2× finer grid at dt / 4 (fixed steps) against the DEM's mean, the
    steady conductance check and, with a database, the comparison with its own trend."""
    settings, maps, heat = reference.settings, reference.maps, reference.heat
    assert settings.nx is not None and settings.ny is not None  # dem_reference fills them in
    after = resolved_after(packing, reference)
    fine = settings.model_copy(update={"nx": 2 * settings.nx, "ny": 2 * settings.ny,
                                       "fvm_dt": settings.fvm_dt / 4, "fvm_tolerance": None})
    t0 = time.perf_counter()
    direct = direct_conductivity(packing, maps)
    arrays = run_scene(fvm_scene(packing, maps, fine, reference.probes, direct,
                                 wall=reference.wall),
                       BASE_SCENE.parent, keep_arrays=True)["arrays"]
    if heat.fixed_steps:  # the DEM steps that are fine steps
        step_of = heat.times / fine.fvm_dt
        common = np.abs(step_of - np.rint(step_of)) < 1e-9
        times = heat.times[common]
        signed = arrays["mean"][np.rint(step_of[common]).astype(int)] - heat.mean[common]
    else:  # every fine step, the controlled DEM interpolated to it (as in compare)
        times = np.asarray(arrays["times"])
        signed = np.asarray(arrays["mean"]) - heat.series_at(times)[:, 0]
    d = 100.0 * np.abs(signed) / TEMPERATURE_SCALE
    late = times >= after
    resolution = {"grid": f"{fine.nx} × {fine.ny}", "dt_s": fine.fvm_dt,
                  "mean_all": float(d.max()), "mean_resolved": float(d[late].max()),
                  "at_time_s": float(times[np.argmax(d)]),
                  "signed_at_max": float(signed[np.argmax(d)]),
                  "after_s": after, "base_mean_all": base_mean_error,
                  "steady": steady_check(packing, maps, reference.grid),
                  "wall_time_s": time.perf_counter() - t0}
    if db is not None and Path(db).is_file():
        resolution["database"] = database_comparison(Path(db), maps, answer.conductivity,
                                                     packing.spec.material.conductivity)
    return resolution


def _dem_summary(reference: DemReference, checks: Checks) -> dict:
    heat, probes = reference.heat, reference.probes
    dem_at = {t: int(np.argmin(np.abs(heat.times - t))) for t in OUTPUT_TIMES}
    return {
        "mean_temperature_k": {f"{t:g}": float(heat.mean[s]) for t, s in dem_at.items()},
        "probes_k": {p: {f"{t:g}": float(heat.cells[s, c]) for t, s in dem_at.items()}
                     for c, p in enumerate(probes)},
        "wall_time_s": heat.wall_time,
        "steps": [{"until_s": u, "dt_s": d} for u, d in heat.steps],
        "stepping": heat.counts or {"steps": len(heat.times) - 1},
        "scheme": heat.scheme, "energy_balance_residual": heat.energy_residual,
        "heat_in_j_per_m": heat.heat_in_j,
        "disks_without_contact": int(np.count_nonzero(~heat.active)),
        "explicit_check": checks.explicit, "coupled_dem": checks.coupled,
    }


def _subregion_summary(packing: Packing, maps: SubregionMaps, answer: ServiceAnswer,
                       outside: str) -> dict:
    k = packing.spec.material.conductivity
    ml_k, inside = answer.conductivity, answer.inside
    kd = 100.0 * (ml_k[..., :2] / (k * maps.conductivity[..., :2]) - 1.0)
    return {
        "porosity": maps.porosity.round(5).tolist(),
        "f": maps.scalar_fabric.round(5).tolist(),
        "kxx": (k * maps.conductivity[..., 0]).round(4).tolist(),
        "kyy": (k * maps.conductivity[..., 1]).round(4).tolist(),
        "kxy": (k * maps.conductivity[..., 2]).round(4).tolist(),
        "contacts": maps.contacts.tolist(),
        "with_ml": {"kxx": ml_k[..., 0].round(4).tolist(),
                    "kyy": ml_k[..., 1].round(4).tolist()},
        "outside_validity": int(np.count_nonzero(~inside)),
        "outside_cells": [[int(r), int(c)] for r, c in np.argwhere(~inside)],
        "outside_action": outside,
        "ml_minus_direct_percent": {"kxx": float(kd[..., 0].mean()),
                                    "kyy": float(kd[..., 1].mean()),
                                    "largest": float(kd.flat[np.argmax(np.abs(kd))])},
    }


def _speedup(heat_wall: float, run: dict, coupled: dict | None) -> dict:
    fvm_time = run["solver"]["time_steps_s"]
    out = {"fvm_steps_over_frozen_dem": heat_wall / max(fvm_time, 1e-12),
           "fvm_run_over_frozen_dem": heat_wall / run["wall_time_s"]}
    if coupled is not None:
        dem = coupled["extrapolated_5000_s_heating_s"]
        out.update(fvm_steps_over_coupled_dem=dem / max(fvm_time, 1e-12),
                   fvm_run_over_coupled_dem=dem / run["wall_time_s"])
    return out


def run_validation(packing: Packing, model: Path, settings: ValidationSettings | None = None,
                   progress=None, db: Path | None = None,
                   laps: Laps | None = None) -> ValidationResult:
    """Stages 2–5 of the validation scene on ``packing``: the DEM reference, its checks, the
    FVM without ML and with ML, the comparison and (``settings.resolution_check``) the
    resolution check. Every stage's wall time is booked on ``laps`` (a clock started here if
    None, or the caller's, which booked its own stages before) and ``wall_time_s`` of the
    summary is that dict: the stages in order, then ``total``, their sum. The service starts
    in the background first (:class:`BackgroundService`), so its start-up overlaps the DEM
    stages; service_start is what is left to wait of it."""
    laps = laps or Laps()
    packing = packing.shifted_to_origin()  # the box's frame: probes and grid relative to it
    service = BackgroundService(model)
    try:
        reference = dem_reference(packing, settings, progress, laps)
        settings = reference.settings
        checks = run_checks(packing, reference)
        laps.lap("checks")

        # 4. the FVM without ML (direct K) and with ML (the service)
        maps = reference.maps
        runs = {"without_ml": run_fvm(packing, reference, direct_conductivity(packing, maps))}
        laps.lap("fvm_without_ml")
        runs["with_ml"], answer = run_with_ml(packing, reference, service, laps)
    finally:
        service.close()  # (a no-op once run_with_ml has stopped it)
    heat, probes = reference.heat, reference.probes
    spec = packing.spec
    walls = laps.walls
    trained_e = (answer.card.get("material") or {}).get("young_modulus")
    if trained_e and abs(trained_e / spec.material.young_modulus - 1) > 1e-9:
        log.warning("the surrogate learned the stress at E = %.4g Pa, the packing's material "
                    "has E = %.4g Pa: its ln p is off by ln(E ratio) = %+.3f at the same "
                    "geometry", trained_e, spec.material.young_modulus,
                    np.log(spec.material.young_modulus / trained_e))

    # 5. the comparison
    result_runs: dict[str, dict] = {}
    errors: dict[str, dict[str, Any]] = {}
    errors_late: dict[str, dict[str, float]] = {}
    profile_rms: dict[str, dict] = {}
    errors_outputs: dict[str, dict[str, float]] = {}
    for name, run in runs.items():
        c = compare(packing, reference, run)
        errors_outputs[name] = c["errors_at_output_times"]
        errors[name], errors_late[name], profile_rms[name] = (c["errors"],
                                                              c["errors_resolved"],
                                                              c["profile_rms_k"])
        result_runs[name] = {"mean_temperature_k": run["mean_temperature_k"],
                             "probes_k": c["probes_k"],
                             "wall_time_s": run["wall_time_s"], "cells": run["cells"],
                             "scheme": run["scheme"], "stepping": run["stepping"],
                             "coupling": run["coupling"], "solver": run["solver"]}
    laps.lap("comparison")
    band = uncertainty_band(packing, reference, runs["with_ml"], answer)
    if band is not None:
        laps.lap("uncertainty_band")
    resolution = None
    if settings.resolution_check:
        resolution = resolution_check(packing, reference, errors["without_ml"]["mean"],
                                      answer, db)
        laps.lap("resolution_check")
    summary = {
        "packing": {"particles": packing.n, "width_m": spec.width, "height_m": spec.height,
                    "porosity": float(maps.porosity.mean()),
                    "box_porosity": packing.box_porosity(),
                    "converged": packing.provenance.get("equilibrium", {}).get("converged"),
                    "key": spec.key()},
        "subregions": _subregion_summary(packing, maps, answer, settings.outside),
        "grid": {"nx": settings.nx, "ny": settings.ny, "dt_s": settings.fvm_dt,
                 **grid_summary(reference)},
        "probes_m": {name: list(p) for name, p in probes.items()},
        "probe_cells": {name: [int(c) for c in w] for name, w in zip(probes,
                                                                   reference.windows)},
        "dem": _dem_summary(reference, checks),
        "fvm": result_runs,
        "errors_percent": errors,
        "errors_percent_resolved": {"after_s": resolved_after(packing, reference),
                                    **errors_late},
        "errors_percent_at_output_times": {"times_s": list(OUTPUT_TIMES), **errors_outputs},
        "profile_rms_k": profile_rms,
        **({"resolution_check": resolution} if resolution else {}),
        **({"uncertainty": band} if band else {}),
        "model": {"sha256": answer.card.get("sha256"), "path": str(model),
                  "inputs": (answer.card.get("inputs") or {}).get("columns",
                                                                 ["porosity", "f"]),
                  "homogenization": answer.card.get("homogenization", "hull"),
                  "uncertainty": (answer.card.get("uncertainty") or {}).get("coverage_test")},
        "speedup": _speedup(heat.wall_time, runs["without_ml"], checks.coupled),
        "wall_time_s": walls,
    }
    arrays = ReportArrays(
        heat=heat, dem_fields=reference.dem_fields, maps=maps, ml_k=answer.conductivity,
        inside=answer.inside, grid=reference.grid, runs=runs,
        dem_series={"mean": heat.mean, **{name: heat.cells[:, c]
                                          for c, name in enumerate(probes)}},
        dem_times=heat.times, profiles=reference.profiles)
    laps.lap("summary")
    walls["total"] = laps.total()
    return ValidationResult(summary, arrays)


def database_comparison(db_path: Path, maps: SubregionMaps, ml_k: np.ndarray,
                        conductivity: float) -> dict:
    """The database's own trend at the sub-regions' (η, f): a quadratic least-squares fit of
    its K̃xx, K̃yy (with the 90° twins) in (η, f), against the service's and the sub-regions'
    K. Mean relative differences, %."""
    with Store(db_path) as store:
        data = dataset(store, "rot90")

    def basis(eta, f):
        return np.column_stack([np.ones_like(eta), eta, f, eta * eta, eta * f, f * f])

    eta, f = maps.porosity.ravel(), maps.scalar_fabric.ravel()
    out: dict[str, Any] = {"rves": int(len(data["porosity"]) // 2)}
    for c, name in enumerate(("kxx", "kyy")):
        coef, residual, *_ = np.linalg.lstsq(basis(data["porosity"], data["f"]), data[name],
                                             rcond=None)
        fit = conductivity * (basis(eta, f) @ coef)
        out[name] = {
            "service_vs_fit_percent": float(100 * np.mean(ml_k[..., c].ravel() / fit - 1)),
            "direct_vs_fit_percent": float(100 * np.mean(
                conductivity * maps.conductivity[..., c].ravel() / fit - 1)),
            "fit_rms_residual": float(np.sqrt(residual[0] / len(data[name])))
            if len(residual) else None}
    return out


def steady_check(packing: Packing, maps: SubregionMaps, grid) -> dict:
    """Steady conductance of the box, DEM network against the continuum with the sub-regions'
    Eq. 17 K: 1 K across the box (bottom → top, then left → right, the other sides
    insulated), the heat flow W/m through it in each model. The DEM's includes its wall
    contacts at both ends; the FVM's is the same 80 × 16 discretization as the transient runs.
    A ratio below 1 means Eq. 17's K conducts more than the disks' own network."""
    material = packing.spec.material
    mass = material.density * np.pi * packing.radius**2
    xc, yc = grid.centres()
    w, h = packing.spec.width, packing.spec.height
    col = np.minimum((xc / w * COLUMNS).astype(int), COLUMNS - 1)
    row = np.minimum((yc / h * ROWS).astype(int), ROWS - 1)
    k_cells = material.conductivity * maps.conductivity[row, col]
    out = {}
    for name, hot, cold, span, length in (("vertical", 2, 3, w, h), ("horizontal", 0, 1, h, w)):
        temperature = np.zeros(4)
        temperature[hot] = 1.0
        fixed = np.zeros(4, bool)
        fixed[[hot, cold]] = True
        graph = contact_graph(packing.position, packing.radius, mass, packing.walls,
                              temperature, fixed, material.conductivity,
                              material.heat_capacity, packing.pairs)
        net = FrozenNetwork(graph)
        # rattlers have no conductance: a tiny diagonal keeps the matrix regular (their T = 0)
        t_dem = spla.spsolve((net.laplacian + 1e-12 * sp.eye(graph.n)).tocsc(), net.source)
        links = graph.wall_links
        q_dem = float(np.sum((graph.wall_conductance * (1.0 - t_dem[links[:, 0]]))
                             [links[:, 1] == hot]))
        sides = {"left": 0, "right": 1, "bottom": 2, "top": 3}
        bcs = {s: BoundaryCondition("temperature", float(temperature[i])) if fixed[i]
               else BoundaryCondition() for s, i in sides.items()}
        t_fvm = solve_steady(grid, k_cells, bcs)
        if name == "vertical":
            first = np.arange(grid.nx)
            g = grid.dx * k_cells[first, 1] / (0.5 * grid.dy[0])
        else:
            first = np.arange(grid.ny) * grid.nx
            g = grid.dy * k_cells[first, 0] / (0.5 * grid.dx[0])
        q_fvm = float(np.sum(g * (1.0 - t_fvm[first])))
        out[name] = {"dem_w_per_m": q_dem, "fvm_w_per_m": q_fvm, "ratio": q_dem / q_fvm,
                     "dem_effective_k": q_dem * length / span,
                     "fvm_effective_k": q_fvm * length / span,
                     "bulk": _bulk_conductivity(packing, t_dem, q_dem / span,
                                                1 if name == "vertical" else 0)}
    return out


def _bulk_conductivity(packing: Packing, t_dem: np.ndarray, flux: float, axis: int) -> dict:
    """The network's own conductivity in the bulk, away from every wall, against Eq. 17's
    over the same window: the heat flux (W/m², the wall's) over the disks' temperature
    gradient fitted by least squares in the middle half along the flow and the middle 80 %
    across it (no wall contact, no near-wall layer in either), W/(m·K)."""
    w, h = packing.spec.width, packing.spec.height
    if axis == 1:
        lo, hi = np.array([0.1 * w, 0.25 * h]), np.array([0.9 * w, 0.75 * h])
    else:
        lo, hi = np.array([0.25 * w, 0.1 * h]), np.array([0.75 * w, 0.9 * h])
    x = packing.position
    inside = np.all((x >= lo) & (x <= hi), axis=1) & (t_dem > 1e-9)  # rattlers stay at 0
    gradient = float(np.polyfit(x[inside, axis], t_dem[inside], 1)[0])
    k_network = flux / abs(gradient)
    window = homogenize_subregions(x, packing.radius, packing.pairs,
                                   (lo[0], hi[0], lo[1], hi[1]), 1, 1)
    k_eq17 = packing.spec.material.conductivity * float(window.conductivity[0, 0, axis])
    return {"network_k": k_network, "eq17_k": k_eq17,
            "eq17_over_network_percent": 100.0 * (k_eq17 / k_network - 1.0)}


def profile_cells(grid, probes: dict, height: float) -> dict:
    """(rows, columns) index arrays of the four profiles: columns through A and B, rows at
    mid-height and at the height of A and B (nearest cell centres, ties to the lower index)."""
    ia = nearest_index(grid.xc, probes["A"][0])
    ib = nearest_index(grid.xc, probes["B"][0])
    jm = nearest_index(grid.yc, 0.5 * height)
    ja = nearest_index(grid.yc, probes["A"][1])
    all_rows, all_cols = np.arange(grid.ny), np.arange(grid.nx)
    return {"vertical_A": (all_rows, np.full(grid.ny, ia)),
            "vertical_B": (all_rows, np.full(grid.ny, ib)),
            "horizontal_mid": (np.full(grid.nx, jm), all_cols),
            "horizontal_AB": (np.full(grid.nx, ja), all_cols)}


def _rms(diff: np.ndarray) -> float:
    diff = diff[np.isfinite(diff)]
    return float(np.sqrt(np.mean(diff**2))) if diff.size else float("nan")
