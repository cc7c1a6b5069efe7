"""FVM: fixed steps against the error-controlled steps, run time against error.

The baseline scene (80 × 16, bottom at 100 K, 5000 s) against a converged reference on the
same grid (BDF2, dt = 0.05 s), and the 1-D slab (32 cells, 2000 s) against its series
solution. Errors in K: the largest difference over time at the probes (the reference
interpolated to each run's step times) and over all cells at the output times.

    python benchmarks/fvm_adaptive.py --write
"""
from __future__ import annotations

import argparse
import time
import tomllib
from pathlib import Path

import numpy as np
from _tables import replace_section

from grainheat.clients.fvm.analytic import slab_temperature
from grainheat.clients.fvm.grid import Grid
from grainheat.clients.fvm.operators import BoundaryCondition as BC
from grainheat.clients.fvm.scene import Scene, run_scene
from grainheat.clients.fvm.solver import TransientSolver

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "clients" / "scenes"
RUNS = [("Euler, dt = 1 s", {"dt": 1.0, "scheme": "euler"}),
        ("BDF2, dt = 1 s", {"dt": 1.0, "scheme": "bdf2"}),
        ("Euler, dt = 10 s", {"dt": 10.0, "scheme": "euler"}),
        *[(f"adaptive, {tol:g} K", {"dt": 0.1, "tolerance": tol})
          for tol in (0.3, 0.1, 0.03, 0.01)]]


def baseline(time_spec: dict):
    data = tomllib.loads((SCENES / "baseline_isotropic.toml").read_text())
    data["time"] = {**data["time"], **time_spec}
    t0 = time.perf_counter()
    result = run_scene(Scene.model_validate(data), SCENES, keep_arrays=True)
    return result, time.perf_counter() - t0


def slab(time_spec: dict):
    rho_cp, k, length = 230550.0, 26.0, 0.5077
    grid = Grid.uniform(0.1, length, 1, 32)
    bcs = {"left": BC(), "right": BC(), "top": BC(), "bottom": BC("temperature", 100.0)}
    solver = TransientSolver(grid, rho_cp, [k, k, 0.0], bcs, 0.0, time_spec["dt"],
                             scheme=time_spec.get("scheme", "euler"))
    t0 = time.perf_counter()
    if "tolerance" in time_spec:
        counts = solver.integrate_adaptive(2000.0, time_spec["tolerance"])["counts"]
    else:
        solver.march(int(round(2000.0 / time_spec["dt"])))
        stats = solver.stats  # one back-substitution per step
        counts = {"steps": stats.steps, "solves": stats.steps,
                  "factorizations": stats.factorizations}
    seconds = time.perf_counter() - t0
    exact = slab_temperature(grid.yc, 2000.0, length, k / rho_cp, 100.0)
    return counts, seconds, float(np.max(np.abs(solver.temperature - exact)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true")
    args = parser.parse_args()
    reference, _ = baseline({"dt": 0.05, "scheme": "bdf2"})
    ref = reference["arrays"]
    lines = ["Baseline scene (80 × 16, 5000 s); reference BDF2 at dt = 0.05 s on the same grid. "
             "An adaptive step is three solves (one step of h, two of h/2).", "",
             "| run | steps | solves | factorizations | wall time (s) | probes over time (K) | "
             "cells at outputs (K) |", "|---|---|---|---|---|---|---|"]
    for name, spec in RUNS:
        result, seconds = baseline(spec)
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
    lines += ["", "1-D slab (32 cells, 2000 s) against the series solution (its 32-cell "
              "spatial error included):", "",
              "| run | steps | solves | factorizations | wall time (s) | max error (K) |",
              "|---|---|---|---|---|---|"]
    for name, spec in RUNS:
        counts, seconds, error = slab(spec)
        lines.append(f"| {name} | {counts['steps']} | {counts['solves']} | "
                     f"{counts['factorizations']} | {seconds:.3f} | {error:.2e} |")
    body = "\n".join(lines)
    print(body)
    if args.write:
        replace_section(ROOT / "BENCHMARKS.md", "fvm-adaptive", body)


if __name__ == "__main__":
    main()
