"""FVM: fixed steps against the error-controlled steps, run time against error.

The baseline scene (80 × 16, bottom at 100 K, 5000 s) against a converged reference on the
same grid (BDF2, dt = 0.05 s), and the 1-D slab (32 cells, 2000 s) against its series
solution. Errors in K: the largest difference over time at the probes (the reference
interpolated to each run's step times) and over all cells at the output times.

    python benchmarks/suite.py fvm-adaptive --write
"""
from __future__ import annotations

import time
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from grainheat.clients.fvm.analytic import slab_temperature
from grainheat.clients.fvm.grid import Grid
from grainheat.clients.fvm.operators import BoundaryCondition as BC
from grainheat.clients.fvm.scene import Scene
from grainheat.clients.fvm.simulation import run_scene
from grainheat.clients.fvm.solver import TransientSolver

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "clients" / "scenes"
RUNS: list[tuple[str, dict[str, Any]]] = [
    ("Euler, dt = 1 s", {"dt": 1.0, "scheme": "euler"}),
    ("BDF2, dt = 1 s", {"dt": 1.0, "scheme": "bdf2"}),
    ("Euler, dt = 10 s", {"dt": 10.0, "scheme": "euler"}),
    *[(f"adaptive, {tol:g} K", {"dt": 0.1, "tolerance": tol}) for tol in (0.3, 0.1, 0.03, 0.01)]]


def baseline(time_spec: dict, end: float = 5000.0) -> tuple[dict, float]:
    """The baseline scene cut to ``end`` s with ``time_spec``: its answer and wall time."""
    data = tomllib.loads((SCENES / "baseline_isotropic.toml").read_text())
    data["time"] = {**data["time"], **time_spec, "end": end}
    data["output"]["times"] = [t for t in data["output"]["times"] if t < end] + [end]
    t0 = time.perf_counter()
    result = run_scene(Scene.model_validate(data), SCENES, keep_arrays=True)
    return result, time.perf_counter() - t0


def slab(time_spec: dict, end: float = 2000.0) -> tuple[dict, float, float]:
    """The 1-D slab to ``end`` s: step counts, wall time and the largest error (K)."""
    rho_cp, k, length = 230550.0, 26.0, 0.5077
    grid = Grid.uniform(0.1, length, 1, 32)
    bcs = {"left": BC(), "right": BC(), "top": BC(), "bottom": BC("temperature", 100.0)}
    solver = TransientSolver(grid, rho_cp, [k, k, 0.0], bcs, 0.0, time_spec["dt"],
                             scheme=time_spec.get("scheme", "euler"))
    t0 = time.perf_counter()
    if "tolerance" in time_spec:
        counts = solver.integrate_adaptive(end, time_spec["tolerance"])["counts"]
    else:
        solver.march(int(round(end / time_spec["dt"])))
        stats = solver.stats  # one back-substitution per step
        counts = {"steps": stats.steps, "solves": stats.steps,
                  "factorizations": stats.factorizations}
    seconds = time.perf_counter() - t0
    exact = slab_temperature(grid.yc, end, length, k / rho_cp, 100.0)
    return counts, seconds, float(np.max(np.abs(solver.temperature - exact)))


def measure(end: float = 5000.0, slab_end: float = 2000.0, reference_dt: float = 0.05) -> str:
    reference, _ = baseline({"dt": reference_dt, "scheme": "bdf2"}, end)
    ref = reference["arrays"]
    lines = [f"Baseline scene (80 × 16, {end:g} s); reference BDF2 at dt = {reference_dt:g} s "
             "on the same grid. "
             "An adaptive step is three solves (one step of h, two of h/2).", "",
             "| run | steps | solves | factorizations | wall time (s) | probes over time (K) | "
             "cells at outputs (K) |", "|---|---|---|---|---|---|---|"]
    for name, spec in RUNS:
        result, seconds = baseline(spec, end)
        a = result["arrays"]
        probes = max(np.max(np.abs(series - np.interp(a["times"], ref["times"],
                                                      ref["probes"][p])))
                     for p, series in a["probes"].items())
        cells = max(np.max(np.abs(a["snapshots"][t] - ref["snapshots"][t]))
                    for t in a["snapshots"])
        counts = result["stepping"]
        lines.append(f"| {name} | {counts['steps']} | {counts.get('solves', counts['steps'])} "
                     f"| {result['solver']['factorizations']} | {seconds:.3f} | {probes:.1e} | "
                     f"{cells:.1e} |")
    lines += ["", f"1-D slab (32 cells, {slab_end:g} s) against the series solution (its 32-cell "
              "spatial error included):", "",
              "| run | steps | solves | factorizations | wall time (s) | max error (K) |",
              "|---|---|---|---|---|---|"]
    for name, spec in RUNS:
        counts, seconds, error = slab(spec, slab_end)
        lines.append(f"| {name} | {counts['steps']} | {counts['solves']} | "
                     f"{counts['factorizations']} | {seconds:.3f} | {error:.2e} |")
    return "\n".join(lines)


if __name__ == "__main__":
    from suite import script_main

    script_main("fvm-adaptive")
