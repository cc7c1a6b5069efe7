"""Running an FVM scene (the format: :mod:`.scene`): its online updates in time order, the
fixed-step and error-controlled marchers between them, and :func:`run_scene`, which returns
the probes, the mean temperature, the profiles and the coupling report."""
from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np

from .coupling import (
    Microstructure,
    MissingInput,
    OnlineCoupling,
    OutsideValidity,
    ValidityWatch,
)
from .grid import Grid
from .maximum_principle import maximum_principle
from .operators import SIDES, BoundaryCondition
from .output import write_outputs
from .scene import ProfileSpec, Scene, SceneError, microstructure_of, provider_of

CHUNK_STEPS = 1000  # steps per compiled call between progress updates
SHOWN_CELLS = 20    # flagged cells listed by index in a report

log = logging.getLogger(__name__)


def validity_report(watch: ValidityWatch, grid: Grid) -> dict:
    """Where and how far outside the surrogate's validity region the flagged cells lie:
    their count (of all cells), the first indices, the box of their centres (m), and the
    farthest one with its position, inputs, the region's nearest point and distance."""
    cells = watch.cells
    x, y = grid.centres()
    report = {"policy": watch.policy, "cells": int(cells.size), "of_cells": grid.n,
              "answers": watch.answers, "cell_indices": cells[:SHOWN_CELLS].tolist()}
    if cells.size:
        report["x_m"] = [float(x[cells].min()), float(x[cells].max())]
        report["y_m"] = [float(y[cells].min()), float(y[cells].max())]
    if watch.worst is not None:
        c = watch.worst["cell"]
        report["farthest"] = {**watch.worst, "x_m": float(x[c]), "y_m": float(y[c])}
        report["max_distance"] = watch.worst["distance"]
    return report


def validity_message(report: dict) -> str:
    """One line: how many cells, where, how far, what K they got and how to refuse."""
    far = report.get("farthest")
    where = (f"x ∈ [{report['x_m'][0]:.4g}, {report['x_m'][1]:.4g}] m, y ∈ "
             f"[{report['y_m'][0]:.4g}, {report['y_m'][1]:.4g}] m") if "x_m" in report else ""
    text = (f"{report['cells']} of {report['of_cells']} cells lie outside the surrogate's "
            f"validity region (the (η, f) hull of its training data), {where}")
    if far is not None:
        text += (f"; the farthest, cell {far['cell']} at ({far['x_m']:.4g}, {far['y_m']:.4g}) "
                 f"m with η = {far['porosity']:.4g}, f = {far['f']:.4g}")
        if far["distance"] is not None:
            near = far["nearest"]
            text += (f", is {far['distance']:.3g} from the region (its nearest point: "
                     f"η = {near['porosity']:.4g}, f = {near['f']:.4g})")
        else:
            text += " (the provider does not say how far from the region)"
    policy = report["policy"]
    if policy == "clamp":
        text += ("; their K is the surrogate's at the region's nearest point (outside = "
                 "'clamp'), not an answer the data supports")
    elif policy == "extrapolate":
        text += "; their K is the network's extrapolation (outside = 'extrapolate')"
    return text + "; [conductivity] outside = 'reject' refuses such a scene"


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
    if len({f.stress is None for f in frames}) > 1:
        raise SceneError("evolution.maps: give the stress in every map or in none "
                         "(microstructure.stress)")
    if len({f.coordination is None for f in frames}) > 1:
        raise SceneError("evolution.maps: give the coordination in every map or in none "
                         "(microstructure.coordination)")

    def at(t: float) -> Microstructure:
        i = int(np.searchsorted(keys, t, side="right")) - 1
        if i >= len(keys) - 1:
            return frames[-1]
        w = (t - keys[i]) / (keys[i + 1] - keys[i])
        a, b = frames[i], frames[i + 1]
        stress = None if a.stress is None or b.stress is None \
            else (1 - w) * a.stress + w * b.stress  # p > 0 at both ends: so between
        z = None if a.coordination is None or b.coordination is None \
            else (1 - w) * a.coordination + w * b.coordination  # ≥ 0 at both ends: so between
        return Microstructure((1 - w) * a.porosity + w * b.porosity,
                              (1 - w) * a.fabric + w * b.fabric,
                              (1 - w) * a.conductivity + w * b.conductivity, stress, z)

    count = int(np.floor(scene.time.end / evo.every + 1e-9))
    times = [i * evo.every for i in range(count + 1) if i * evo.every < scene.time.end]
    return [_Event(t, partial(at, t)) for t in times]


def conductivity_used(start: np.ndarray, end: np.ndarray) -> dict:
    """The K the cells used, W/(m·K): min, mean and max of Kxx, Kyy, Kxy over the cells at
    the start and, where an online update changed it, at the end (``start``, ``end``: [n, 3]
    or [3])."""

    def ranges(k: np.ndarray) -> dict:
        k = np.atleast_2d(k)
        return {name: {"min": float(k[:, c].min()), "mean": float(k[:, c].mean()),
                       "max": float(k[:, c].max())} for c, name in enumerate(("kxx", "kyy", "kxy"))}

    report = {"start": ranges(start)}
    if np.shape(start) != np.shape(end) or not np.array_equal(start, end):
        report["end"] = ranges(end)
    return report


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
    grid = scene.grid.build(scene.domain.lx, scene.domain.ly)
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
    try:
        loop = OnlineCoupling.start(provider, micro, mat.density, mat.heat_capacity,
                                    grid=grid, bcs=bcs,
                                    temperature=scene.initial["temperature"],
                                    dt=scene.time.dt, scheme=scene.time.scheme)
    except OutsideValidity as err:
        raise _refusal(err, grid) from None
    except MissingInput as err:  # names microstructure.stress or .coordination
        raise SceneError(str(err)) from None
    solver = loop.solver
    k_start = np.array(solver.conductivity, dtype=float, copy=True)
    probes = {p.name: grid.nearest_cell(p.x, p.y) for p in scene.probes}
    cells = np.array(list(probes.values()), dtype=np.int64)
    diagonal = not np.any(solver.conductivity[:, 2])
    evolution = scene.evolution

    def update(event: _Event) -> None:
        nonlocal diagonal
        try:
            loop.update(event.micro(), tolerance=evolution.tolerance if evolution else 0.0,
                        resend_all=bool(evolution and evolution.resend_all),
                        factorize=not adaptive)
        except OutsideValidity as err:
            raise _refusal(err, grid, event.time) from None
        except MissingInput as err:
            raise SceneError(f"{err} (at t = {event.time:g} s)") from None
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
    warnings = []
    watch = getattr(provider, "validity", None)
    validity = validity_report(watch, grid) if watch is not None else None
    if validity is not None and validity["cells"]:
        warnings.append(validity_message(validity))
    warnings += solver.stats.warnings
    for warning in warnings:
        log.warning("%s", warning)
    at = {t: int(np.argmin(np.abs(times - t))) for t in scene.output["times"]}
    profiles = {p.name: _profile(grid, p, snapshots) for p in scene.profiles}
    result = {
        "warnings": warnings,  # what to trust less, first: the human output starts with it
        "cells": grid.n, "steps": counts["steps"], "dt_s": scene.time.dt,
        "scheme": f"adaptive, {scene.time.tolerance:g} K" if adaptive else scene.time.scheme,
        "stepping": counts,
        "maximum_principle": bounded,
        "conductivity_w_per_m_k": conductivity_used(k_start, solver.conductivity),
        "final_mean_temperature_k": float(mean_series[-1]),
        "mean_temperature_k": {f"{t:g}": float(mean_series[at[t]])
                               for t in scene.output["times"]},
        "probes_k": {name: {f"{t:g}": float(series[at[t]])
                            for t in scene.output["times"]} for name, series in
                     probe_series.items()},
        "coupling": {"provider": scene.conductivity.provider,
                     "cells_outside_validity": getattr(provider, "cells_outside", 0),
                     "outside_validity": validity,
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
        result["files"] = write_outputs(Path(out), grid, solver, times, mean_series,
                                        probe_series, snapshots, profiles, micro)
    if keep_arrays:
        result["arrays"] = {"times": times, "mean": mean_series, "probes": probe_series,
                            "snapshots": snapshots}
    result["wall_time_s"] = time.perf_counter() - t_start
    return result


def _refusal(err: OutsideValidity, grid: Grid, at: float = 0.0) -> SceneError:
    """``outside = "reject"``: the scene is refused, saying which cells, where and how far."""
    report = validity_report(err.watch, grid)
    detail = validity_message(report).removesuffix(
        "; [conductivity] outside = 'reject' refuses such a scene")
    if not report["cells"]:  # the service refused without saying which cells
        detail = "the cells sent at this update lie outside the validity region"
    return SceneError(f"{err} at t = {at:g} s: {detail} (cells {report['cell_indices']}"
                      f"{' …' if report['cells'] > SHOWN_CELLS else ''}; outside = 'clamp' "
                      "answers at the region's nearest point and warns)")


def _profile(grid: Grid, spec: ProfileSpec, snapshots: dict) -> dict:
    if spec.x is not None:
        i = int(np.argmin(np.abs(grid.xc - spec.x) + 1e-12 * np.arange(grid.nx)))
        coord, cells = grid.yc, np.arange(grid.ny) * grid.nx + i
    else:
        j = int(np.argmin(np.abs(grid.yc - spec.y) + 1e-12 * np.arange(grid.ny)))
        coord, cells = grid.xc, j * grid.nx + np.arange(grid.nx)
    return {"coordinate_m": coord.tolist(), "axis": "y" if spec.x is not None else "x",
            "temperature_k": {f"{t:g}": snap[cells].tolist() for t, snap in snapshots.items()}}

