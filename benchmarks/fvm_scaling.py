"""FVM cost against size, and run time against error.

1. Scaling: square-ish grids of 10³…10⁶ cells (aspect 5:1 like the validation box), diagonal
   K, implicit Euler, 20 steps: assembly + factorization time, time per step, peak memory
   (each size in its own process; ru_maxrss). Linear solver: the banded fast path where it
   applies (bandwidth ≤ 64), SuperLU beyond, and AMG-preconditioned CG (pyamg) at 10⁶ cells.
2. Error against cost on the 1D slab (fixed bottom, insulated top, series solution) at
   t = 2000 s: grid refinement (BDF2, dt = 0.5 s) and time-step refinement (implicit Euler,
   256 cells).

    python benchmarks/suite.py fvm-scaling --write
"""
from __future__ import annotations

import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SIZES = ((70, 14), (224, 45), (707, 141), (2236, 447))
SPACE = (8, 16, 32, 64, 128)  # cells of the slab, BDF2 at dt = 0.5 s
TIME = (100.0, 50.0, 20.0, 10.0, 5.0, 1.0)  # s, implicit Euler on 256 cells


def one_size(nx: int, ny: int, solver_kind: str, steps: int = 20) -> dict:
    from grainheat.clients.fvm.grid import Grid
    from grainheat.clients.fvm.operators import BoundaryCondition as BC
    from grainheat.clients.fvm.solver import TransientSolver

    grid = Grid.uniform(2.5384, 0.5077, nx, ny)
    bcs = {"left": BC(), "right": BC(), "top": BC(), "bottom": BC("temperature", 100.0)}
    t0 = time.perf_counter()
    s = TransientSolver(grid, 230550.0, [26.0, 26.0, 0.0], bcs, 0.0, 1.0,
                        linear_solver=solver_kind)
    s.march(1)
    setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    s.march(steps)
    per_step = (time.perf_counter() - t0) / steps
    path = "banded" if s._banded else solver_kind
    return {"cells": grid.n, "nx": nx, "ny": ny, "solver": path, "setup_s": setup,
            "per_step_s": per_step,
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def slab_tables(space: tuple[int, ...] = SPACE, times: tuple[float, ...] = TIME,
                end: float = 2000.0) -> tuple[list, list]:
    from grainheat.clients.fvm.analytic import slab_temperature
    from grainheat.clients.fvm.grid import Grid
    from grainheat.clients.fvm.operators import BoundaryCondition as BC
    from grainheat.clients.fvm.solver import TransientSolver

    bcs = {"left": BC(), "right": BC(), "top": BC(), "bottom": BC("temperature", 100.0)}

    def run(ny, dt, scheme):
        grid = Grid.uniform(0.1, 0.5077, 1, ny)
        s = TransientSolver(grid, 230550.0, [26.0, 26.0, 0.0], bcs, 0.0, dt, scheme=scheme)
        t0 = time.perf_counter()
        s.march(int(round(end / dt)))
        seconds = time.perf_counter() - t0
        exact = slab_temperature(grid.yc, end, 0.5077, 26.0 / 230550.0)
        return float(np.max(np.abs(s.temperature - exact))), seconds

    run(8, 100.0, "euler")  # load the compiled kernels outside the timings
    by_space = [{"ny": ny, "dt_s": 0.5, "scheme": "bdf2",
                 **dict(zip(("error_k", "time_s"), run(ny, 0.5, "bdf2")))} for ny in space]
    by_time = [{"ny": 256, "dt_s": dt, "scheme": "euler",
                **dict(zip(("error_k", "time_s"), run(256, dt, "euler")))} for dt in times]
    return by_space, by_time


def measure(sizes: tuple[tuple[int, int], ...] = SIZES, steps: int = 20,
            space: tuple[int, ...] = SPACE, times: tuple[float, ...] = TIME,
            end: float = 2000.0) -> str:
    rows = []
    for nx, ny in sizes:
        kind = "splu" if nx * ny < 500_000 else "amg"
        out = subprocess.run([sys.executable, __file__, "--one", str(nx), str(ny), kind,
                              str(steps)], capture_output=True, text=True, check=True)
        rows.append(json.loads(out.stdout))
    by_space, by_time = slab_tables(tuple(space), tuple(times), end)
    lines = ["| cells | grid | linear solver | set-up (s) | per step (ms) | peak memory (MB) |",
             "|---|---|---|---|---|---|"]
    lines += [f"| {r['cells']} | {r['nx']}×{r['ny']} | {r['solver']} | {r['setup_s']:.3f} | "
              f"{r['per_step_s'] * 1e3:.3f} | {r['peak_rss_mb']:.0f} |" for r in rows]
    lines += ["", f"1D slab at t = {end:g} s, error against the series solution:", "",
              "| refinement | cells | dt (s) | scheme | max error (K) | run time (s) |",
              "|---|---|---|---|---|---|"]
    lines += [f"| space | {r['ny']} | {r['dt_s']:g} | {r['scheme']} | {r['error_k']:.2e} | "
              f"{r['time_s']:.3f} |" for r in by_space]
    lines += [f"| time | {r['ny']} | {r['dt_s']:g} | {r['scheme']} | {r['error_k']:.2e} | "
              f"{r['time_s']:.3f} |" for r in by_time]
    if len(by_space) > 1 and len(by_time) > 1:
        order_s = np.polyfit(np.log([1 / r["ny"] for r in by_space]),
                             np.log([r["error_k"] for r in by_space]), 1)[0]
        coarse = by_time[:4]  # dt ≥ 10 s, where the time error dominates
        order_t = np.polyfit(np.log([r["dt_s"] for r in coarse]),
                             np.log([r["error_k"] for r in coarse]), 1)[0]
        lines.append(f"\nObserved orders: space {order_s:.2f}, time {order_t:.2f} (implicit "
                     "Euler, dt ≥ 10 s where the time error dominates).")
    return "\n".join(lines)


if __name__ == "__main__":
    if sys.argv[1:2] == ["--one"]:  # one size in its own process (its peak memory alone)
        nx, ny, kind, steps = sys.argv[2:6]
        print(json.dumps(one_size(int(nx), int(ny), kind, int(steps))))
    else:
        from suite import script_main

        script_main("fvm-scaling")
