"""``grainheat bench pareto``: run time against error across the pipeline (issue 12).

Every point is a setting of the validation scene on the shipped 13 500-disk packing, scored
by the three error figures of the validation report (max over time of |T_FVM − T_DEM| / 100 K
at A, at B and for the mean, %) against the DEM reference (frozen network, staged BDF2), and
by its cost:

- ``online_s``: what a user pays per scene: the FVM run, with the K queries in it (ANN
  through the service over HTTP), the baselines' evaluation, or for "direct" the
  homogenization of the sub-regions (which needs the packing itself);
- ``offline_s``: what the surrogate cost once: the database's RVE jobs (the sum of their wall
  times, core-seconds) and the fit or training;
- ``total_s``: the two together.

Stages (``stages`` in the answer; ``points`` holds them all):

- ``fvm``: grids 40 × 8 … 320 × 64, Euler and BDF2 at fixed dt, the error-controlled steps,
  K direct and from the ANN, with the heated wall held (the method); and the issue-22
  variants: the 80 × 16 grid with a wall layer of cells at the heated wall, the wall layer's
  contact resistance, and both, so the front shows what each buys;
- ``surrogate``: K direct, from the ANN, the Delaunay piecewise-linear interpolant and the
  quadratic polynomial of the shipped database;
- ``rve`` (not with ``quick``): a small campaign per RVE size and protocol (the method's wall
  speed all the way, or the fast approach), each database's ANN and quadratic; the 500-disk
  campaigns again with other seeds, which measures a database's own sampling error;
- ``dem`` (its own table, not in ``points``): the DEM reference's frozen-network steps and
  tolerances against the explicit pipe model of the coupled DEM (over the first 100 s with
  ``quick``, the whole 5000 s otherwise).

The front of a set of points: those no other point beats in both the cost and the worst of the
three errors.
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from grainheat.clients.fvm.scene import ConductivitySpec, load_scene
from grainheat.clients.fvm.simulation import run_scene
from grainheat.clients.scenes.validation.scene import (
    BASE_SCENE,
    GRADE_FIRST,
    GRADE_RATIO,
    TEMPERATURE_SCALE,
    ValidationSettings,
    compare,
    dem_reference,
    direct_conductivity,
    probe_layout,
    run_fvm,
)
from grainheat.db.export import dataset
from grainheat.db.store import Store, default_db_path, default_packing_path
from grainheat.services.contracts.card import load_card
from grainheat.services.executor import make_executor
from grainheat.services.inference.launch import start_service, stop_service
from grainheat.services.inference.registry import choose_model
from grainheat.services.rve.heating import (
    STAGED_STEPS,
    _averages,
    explicit_series,
    heated_graph,
    solve_heat,
    solve_heat_adaptive,
)
from grainheat.services.rve.packing import load_packing
from grainheat.services.rve.protocol import ProtocolSettings
from grainheat.services.training.baselines import DelaunayLinear, Quadratic
from grainheat.services.training.job import run_training
from grainheat.services.worker.campaign import Campaign, Count
from grainheat.services.worker.coordinator import run_campaign

Setting = tuple[str, dict[str, Any]]
# the method's grid and wall: uniform cells, the heated wall held at 100 K (issue 22 added a
# wall layer of cells and the wall layer's contact resistance, validate's default; the
# settings below name them where they are on)
METHOD = {"grade_first": None, "wall_resistance": False}
GRADED = {"grade_first": GRADE_FIRST, "grade_ratio": GRADE_RATIO}
GRADED_LABEL = f"80 × 16 graded at the wall ({1e3 * GRADE_FIRST:g} mm × {GRADE_RATIO:g})"
WALL_VARIANTS: list[tuple[str, dict[str, Any]]] = [
    (GRADED_LABEL, {**GRADED, "wall_resistance": False}),
    ("80 × 16, wall R", {"grade_first": None, "wall_resistance": True}),
    (GRADED_LABEL + ", wall R", {**GRADED, "wall_resistance": True})]
FVM_QUICK: list[Setting] = [("40 × 8, Euler dt = 1 s", {**METHOD, "nx": 40, "ny": 8}),
                            ("80 × 16, Euler dt = 1 s", METHOD),
                            ("80 × 16, adaptive 0.1 K", {**METHOD, "fvm_tolerance": 0.1}),
                            (WALL_VARIANTS[2][0] + ", adaptive 0.1 K",
                             {**WALL_VARIANTS[2][1], "fvm_tolerance": 0.1})]
FVM_FULL: list[Setting] = [
    *[(f"{nx} × {ny}, Euler dt = 1 s", {**METHOD, "nx": nx, "ny": ny})
      for nx, ny in ((40, 8), (80, 16), (160, 32), (320, 64))],
    *[(f"80 × 16, {scheme} dt = {dt:g} s",
       {**METHOD, "fvm_dt": dt, "fvm_scheme": scheme.lower()})
      for scheme in ("Euler", "BDF2") for dt in (5.0, 20.0, 100.0)],
    ("80 × 16, BDF2 dt = 1 s", {**METHOD, "fvm_scheme": "bdf2"}),
    *[(f"80 × 16, adaptive {tol:g} K", {**METHOD, "fvm_tolerance": tol})
      for tol in (0.3, 0.1, 0.03)],
    *[(f"{label}, {how}", {**variant, **stepping}) for label, variant in WALL_VARIANTS
      for how, stepping in (("Euler dt = 1 s", {}), ("adaptive 0.1 K", {"fvm_tolerance": 0.1}))]]
SURROGATE_FVM_QUICK: list[Setting] = [("80 × 16, Euler dt = 1 s", METHOD)]
SURROGATE_FVM_FULL: list[Setting] = [*SURROGATE_FVM_QUICK,
                                     ("80 × 16, adaptive 0.1 K",
                                      {**METHOD, "fvm_tolerance": 0.1})]
SURROGATES = ("direct", "ann", "delaunay", "quadratic")
RVE_SIZES = (200, 500, 1000)
RVE_PROTOCOLS = ("method", "fast")  # the method's wall speed all the way; the fast approach
BASE_SEED = 1000  # the first seed of a campaign (the campaigns' default)
RVE_REPLICATE = 500  # disks: this size's two campaigns are run again with other seeds
REPLICATE_SEED = 5000  # the replicates' first seed: their 20 RVEs share none with the others
RVE_POROSITIES = (0.10, 0.12, 0.14, 0.16, 0.18)
RVE_RATIOS = 4  # wall-speed ratios from 1 to 0: 5 × 4 = 20 RVEs per campaign
DEM_HORIZON = {True: 100.0, False: 5000.0}  # s, quick or not
EXPLICIT_TIMES_EVERY = 25.0  # s between the explicit model's samples after the first 25 s


def pareto_front(points: list[dict], cost: str = "online_s",
                 error: str = "error_max") -> list[dict]:
    """The points no other point beats in both ``cost`` and ``error``, cheapest first (so
    along the front the cost rises and the error falls)."""
    front: list[dict] = []
    for p in sorted(points, key=lambda p: (p[cost], p[error])):
        if not front or p[error] < front[-1][error]:
            front.append(p)
    return front


def cheapest_within(points: list[dict], bound: float, cost: str = "online_s") -> dict | None:
    """The cheapest point with every error figure (A, B, mean) within ``bound`` %."""
    ok = [p for p in points if max(p["error_a"], p["error_b"], p["error_mean"]) <= bound]
    return min(ok, key=lambda p: p[cost]) if ok else None


def summarize(points: list[dict], cost: str) -> dict:
    """The front and the cheapest settings within 1 % and 2 % of a set of points."""
    return {"points": points, "cost": cost, "front": pareto_front(points, cost),
            "cheapest_within_1_percent": cheapest_within(points, 1.0, cost),
            "cheapest_within_2_percent": cheapest_within(points, 2.0, cost)}


def database_cost(db: Path) -> dict:
    """The RVE jobs of a database: count, particles and the sum of their wall times (s)."""
    with Store(db, create=False) as store:
        return store.job_cost()


class Baselines:
    """The Delaunay and quadratic surrogates of a database (all its RVEs, with their 90°
    twins), fitted once; ``fit_s`` their fitting time."""

    def __init__(self, db: Path):
        with Store(db) as store:
            data = dataset(store, "rot90")
        x = np.column_stack([data["porosity"], data["f"]])
        y = np.column_stack([data["kxx"], data["kyy"]])
        self.models, self.fit_s = {}, {}
        for name, cls in (("delaunay", DelaunayLinear), ("quadratic", Quadratic)):
            t0 = time.perf_counter()
            self.models[name] = cls(x, y)
            self.fit_s[name] = time.perf_counter() - t0

    def conductivity(self, name: str, maps, k: float):
        """(a field ConductivitySpec of K = k K̃ at the sub-regions, evaluation time s)."""
        t0 = time.perf_counter()
        x = np.column_stack([maps.porosity.ravel(), maps.scalar_fabric.ravel()])
        kt = self.models[name](x)
        seconds = time.perf_counter() - t0
        if not np.all(np.isfinite(kt) & (kt > 0)):
            raise ValueError(f"the {name} surrogate answers a non-positive K̃ at the "
                             "sub-regions")
        shape = maps.porosity.shape
        return ConductivitySpec(provider="field", kxx=(k * kt[:, 0]).reshape(shape).tolist(),
                                kyy=(k * kt[:, 1]).reshape(shape).tolist(),
                                kxy=np.zeros(shape).tolist()), seconds


class Scorer:
    """Runs FVM settings against DEM references built once per grid; each run's wall time
    is the median of ``repeats`` runs (fewer once they took 5 s together)."""

    def __init__(self, packing, repeats: int = 1):
        self.packing, self.repeats = packing, repeats
        self.references: dict[tuple, Any] = {}

    def reference(self, settings):
        key = (settings.nx, settings.ny, settings.grade_first, settings.grade_ratio,
               settings.wall_resistance, settings.wall_rule)
        if key not in self.references:
            self.references[key] = dem_reference(self.packing, settings)
        return self.references[key]

    def score(self, settings, conductivity, extra_s: float = 0.0) -> dict:
        """Errors (%) and times (s) of one FVM run; ``extra_s`` is added to its online cost."""
        reference = self.reference(settings)
        walls: list[float] = []
        while len(walls) < self.repeats and (not walls or sum(walls) < 5.0):
            run = run_fvm(self.packing, reference, conductivity, settings)
            walls.append(run["wall_time_s"])
        run["wall_time_s"] = float(np.median(walls))
        errors = compare(self.packing, reference, run, settings)["errors"]
        return {"grid": {"nx": reference.settings.nx, "ny": reference.settings.ny,
                         "cells_y": reference.grid.ny,
                         "wall_resistance": settings.wall_resistance},
                "scheme": run["scheme"], "steps": run["stepping"]["steps"],
                "error_a": errors["A"], "error_b": errors["B"], "error_mean": errors["mean"],
                "error_max": max(errors["A"], errors["B"], errors["mean"]),
                "fvm_time_s": run["wall_time_s"],
                "online_s": run["wall_time_s"] + extra_s}


def _service_conductivity(url: str):
    return ConductivitySpec(provider="http", url=url, outside="clamp")


def _fvm_and_surrogate_stages(scorer: Scorer, model: Path, db: Path, quick: bool,
                              progress) -> tuple[list[dict], list[dict], list[dict]]:
    packing = scorer.packing
    k = packing.spec.material.conductivity
    shipped = database_cost(db)
    training_s = float(load_card(model)["training"]["wall_time_s"])
    baselines = Baselines(db)
    database = (f"shipped: {shipped['rves']} RVEs of {'/'.join(map(str, shipped['particles']))}"
                " disks, fast approach")
    offline = {"direct": 0.0, "ann": shipped["rve_seconds"] + training_s,
               **{name: shipped["rve_seconds"] + s for name, s in baselines.fit_s.items()}}
    fvm_points: list[dict] = []
    surrogate_points: list[dict] = []
    refused: list[dict] = []
    proc, url = start_service(model)
    try:
        stages = (("fvm", FVM_QUICK if quick else FVM_FULL, ("direct", "ann")),
                  ("surrogate", SURROGATE_FVM_QUICK if quick else SURROGATE_FVM_FULL,
                   SURROGATES))
        for stage, settings_list, sources in stages:
            for label, overrides in settings_list:
                settings = ValidationSettings(checks=False, **overrides)
                try:
                    reference = scorer.reference(settings)
                except ValueError as err:  # e.g. a grid finer than the disks
                    refused.append({"stage": stage, "setting": label, "reason": str(err)})
                    continue
                for source in sources:
                    extra = 0.0
                    if source == "direct":
                        spec, extra = (direct_conductivity(packing, reference.maps),
                                       reference.walls["subregions"])
                    elif source == "ann":
                        spec = _service_conductivity(url)
                    else:
                        spec, extra = baselines.conductivity(source, reference.maps, k)
                    point = scorer.score(settings, spec, extra)
                    point.update(stage=stage, setting=label, k_source=source,
                                 database=None if source == "direct" else database,
                                 offline_s=offline[source])
                    point["total_s"] = point["online_s"] + point["offline_s"]
                    (fvm_points if stage == "fvm" else surrogate_points).append(point)
                if progress is not None:
                    progress(f"{stage}: {label}")
    finally:
        stop_service(proc)
    return fvm_points, surrogate_points, refused


def _rve_stage(scorer: Scorer, progress, workers: int = 2) -> tuple[list[dict], list[dict]]:
    """A small campaign per RVE size and protocol, its ANN and quadratic, on 80 × 16 cells
    with implicit Euler at dt = 1 s (the method's FVM: uniform, the heated wall held)."""
    settings = ValidationSettings(checks=False, **METHOD)
    packing = scorer.packing
    k = packing.spec.material.conductivity
    points, campaigns = [], []
    with tempfile.TemporaryDirectory(prefix="grainheat-pareto-") as tmp:
        plan = [(n, protocol, BASE_SEED) for n in RVE_SIZES for protocol in RVE_PROTOCOLS]
        plan += [(RVE_REPLICATE, protocol, REPLICATE_SEED) for protocol in RVE_PROTOCOLS]
        for particles, protocol, seed in plan:
            how = "method speed" if protocol == "method" else "fast approach"
            name = f"{particles} disks, {how}" + ("" if seed == BASE_SEED else
                                                  f", seeds from {seed}")
            folder = Path(tmp) / f"{particles}-{protocol}-{seed}"
            folder.mkdir()
            db = folder / "grainheat.sqlite"
            campaign = Campaign(
                name=f"pareto-{particles}-{protocol}-{seed}", particles=particles,
                seed=seed, porosities=list(RVE_POROSITIES),
                ratios=Count(count=RVE_RATIOS),
                protocol=ProtocolSettings(approach_speed=None) if protocol == "method"
                else ProtocolSettings())
            t0 = time.perf_counter()
            with Store(db, create=True) as store:
                store.enqueue(campaign.specs(), campaign.name)
                with make_executor(workers, None) as (executor, where):
                    run = run_campaign(store, executor, 2, where, slots=workers)
                campaign_wall = time.perf_counter() - t0
                trained = run_training(store, folder, seed=0)
            cost = database_cost(db)
            model = Path(trained["files"]["model"])
            training_s = float(trained["training_wall_time_s"])
            baselines = Baselines(db)
            campaigns.append({"database": name, "particles": particles,
                              "protocol": protocol, "first_seed": seed, **cost,
                              "failed": run.get("counts", {}).get("failed", 0),
                              "campaign_wall_s": campaign_wall,
                              "training_s": training_s,
                              "validation_r2": trained["metrics"]["validation"]})
            reference = scorer.reference(settings)
            proc, url = start_service(model)
            try:
                point = scorer.score(settings, _service_conductivity(url))
            finally:
                stop_service(proc)
            sources = [("ann", point, training_s)]
            spec, extra = baselines.conductivity("quadratic", reference.maps, k)
            sources.append(("quadratic", scorer.score(settings, spec, extra),
                            baselines.fit_s["quadratic"]))
            for source, point, fit_s in sources:
                point.update(stage="rve", setting=f"80 × 16, Euler dt = 1 s; {name}",
                             k_source=source, database=name,
                             offline_s=cost["rve_seconds"] + fit_s)
                point["total_s"] = point["online_s"] + point["offline_s"]
                points.append(point)
            if progress is not None:
                progress(f"rve: {name}")
    return points, campaigns


def _dem_stage(packing, quick: bool, progress) -> dict:
    """The frozen network's steps and tolerances against the explicit pipe model of the
    coupled DEM, at the probe windows and for the mean of the 80 × 16 scene."""
    horizon = DEM_HORIZON[quick]
    _, _, windows, cell_of_disk = probe_layout(packing, ValidationSettings(nx=80, ny=16,
                                                                           **METHOD))
    graph = heated_graph(packing, packing.spec.material, TEMPERATURE_SCALE)
    area = np.pi * packing.radius**2
    _, averages = _averages(graph, area, cell_of_disk, windows)
    times = np.unique(np.concatenate([np.geomspace(0.25, 16.0, 7),
                                      np.arange(EXPLICIT_TIMES_EVERY, horizon + 1e-9,
                                                EXPLICIT_TIMES_EVERY)]))
    times = times[times <= horizon]
    states, explicit = explicit_series(packing, packing.spec.material, graph, times)
    truth = np.array([[m, *c] for m, c in map(averages, states)])  # [t, (mean, A, B)]
    if progress is not None:
        progress(f"dem: explicit pipe model, {explicit['explicit_steps']} steps")

    def clip(steps):
        out = []
        for until, dt in steps:
            out.append((min(until, horizon), dt))
            if until >= horizon:
                break
        return tuple(out)

    staged = clip(STAGED_STEPS)
    # label -> (scheme, stages), a tolerance (K) of the extrapolated Euler or ("bdf", order,
    # tolerance) of the error-controlled BDF
    candidates: dict[str, tuple | float] = {
        "BDF4 error-controlled, 3e-4 K (default)": ("bdf", 4, 3e-4),
        "BDF2 staged (the former default)": ("bdf2", staged),
        "BDF2 uniform 2 s": ("bdf2", ((horizon, 2.0),)),
        "BDF2 uniform 5 s": ("bdf2", ((horizon, 5.0),)),
        "Euler staged": ("euler", staged),
        **({} if quick else {"BDF2 uniform 1 s": ("bdf2", ((horizon, 1.0),)),
                             "BDF2 staged, 2 s after 400 s":
                                 ("bdf2", STAGED_STEPS[:-1] + ((5000.0, 2.0),))}),
        **{f"adaptive {tol:g} K": tol for tol in ((1e-2,) if quick else (1e-2, 3e-3, 1e-3))}}
    rows = []
    snaps = (horizon,)
    for label, how in candidates.items():
        if isinstance(how, float):
            heat = solve_heat_adaptive(graph, area, cell_of_disk, windows, how, horizon, snaps)
        elif how[0] == "bdf":
            heat = solve_heat(graph, area, cell_of_disk, windows, None, snapshot_times=snaps,
                              t_end=horizon, order=how[1], tolerance=how[2])
        else:
            heat = solve_heat(graph, area, cell_of_disk, windows, how[1], how[0], snaps)
        interp = heat.series_at(times)  # the cubic between its steps, as the scene reads it
        err = 100.0 * np.abs(interp - truth).max(axis=0) / TEMPERATURE_SCALE  # %
        rows.append({"setting": label, "error_mean": float(err[0]), "error_a": float(err[1]),
                     "error_b": float(err[2]), "error_max": float(err.max()),
                     "steps": int(len(heat.times) - 1), "online_s": heat.wall_time,
                     "max_over_disks_k": float(np.abs(heat.snapshots[horizon]
                                                      - states[-1]).max())})
        if progress is not None:
            progress(f"dem: {label}")
    return {**summarize(rows, "online_s"), "horizon_s": horizon,
            "explicit": {**explicit, "samples": int(times.size)}}


def run_pareto(quick: bool = False, progress=None, rve: bool | None = None) -> dict:
    """Every stage (module docstring); ``rve`` defaults to ``not quick``."""
    packing = load_packing(default_packing_path())
    db = default_db_path()
    model = choose_model(None, db)
    scene, base = load_scene(BASE_SCENE)
    run_scene(scene, base)  # warm: the first run of a process pays one-off loading
    scorer = Scorer(packing, repeats=1 if quick else 3)
    fvm, surrogate, refused = _fvm_and_surrogate_stages(scorer, model, db, quick, progress)
    stages = {"fvm": summarize(fvm, "online_s"), "surrogate": summarize(surrogate, "online_s")}
    points = fvm + surrogate
    campaigns: list[dict] = []
    if rve if rve is not None else not quick:
        rve_points, campaigns = _rve_stage(scorer, progress)
        stages["rve"] = summarize(rve_points, "total_s")
        points += rve_points
    stages["dem"] = _dem_stage(packing, quick, progress)
    whole = summarize(points, "total_s")
    online = summarize(points, "online_s")
    surrogate_only = summarize([p for p in points if p["k_source"] != "direct"], "total_s")
    return {"points": points, "refused": refused, "front": whole["front"],
            "cost": "total_s",
            "cheapest_within_1_percent": whole["cheapest_within_1_percent"],
            "cheapest_within_2_percent": whole["cheapest_within_2_percent"],
            "online": {key: online[key] for key in
                       ("front", "cheapest_within_1_percent", "cheapest_within_2_percent")},
            "with_a_surrogate": {key: surrogate_only[key] for key in
                                 ("front", "cheapest_within_1_percent",
                                  "cheapest_within_2_percent")},
            "stages": stages, "campaigns": campaigns,
            "dem_reference": "the shipped packing's frozen network, staged BDF2 (the "
                             "validation scene's default)",
            "quick": quick}
