"""Validation scene, DEM heat on the frozen network: run time against error for the steps.

The shipped 13 500-disk packing, bottom wall 100 K, 5000 s: fixed BDF2 steps and the
error-controlled extrapolated Euler (``solve_heat_adaptive``) at three tolerances. The
reference: the stages 1/128 s to 4 s, 1/16 s to 40 s, 0.25 s to 400 s and 0.5 s after (the
former default, ``heat.DEFAULT_STEPS`` with 2 s after 400 s, ``refine`` = 4 × finer). Errors: the
largest |T − T_ref| over all disks at 500, 1000, 2000 and 5000 s, and over time for the mean
and the probe cells A and B (the reference interpolated linearly to each run's step times),
in K.

    python benchmarks/suite.py validation-heat-steps --write
"""
from __future__ import annotations

import math
import time

import numpy as np

from grainheat.clients.fvm.grid import Grid
from grainheat.clients.scenes.validation.sampling import CellSampler
from grainheat.clients.scenes.validation.scene import OUTPUT_TIMES, ValidationSettings, probe_points
from grainheat.db.store import default_packing_path
from grainheat.services.rve.heating import (
    DEFAULT_STEPS,
    heated_graph,
    solve_heat,
    solve_heat_adaptive,
)
from grainheat.services.rve.packing import load_packing

CANDIDATES = {
    "staged (default, 5 s after 400 s)": DEFAULT_STEPS,
    "uniform 1 s": ((5000.0, 1.0),),
    "uniform 2 s": ((5000.0, 2.0),),
    "uniform 5 s": ((5000.0, 5.0),),
    "staged, 2 s after 400 s (the former default)": DEFAULT_STEPS[:-1] + ((5000.0, 2.0),),
}
# the reference: the former default stages, every step ``refine`` × finer
FORMER = ((4.0, 1.0 / 32.0), (40.0, 0.25), (400.0, 1.0), (5000.0, 2.0))
TOLERANCES = (1e-2, 3e-3, 1e-3)  # K, local error per step of the adaptive runs


def clip(steps: tuple[tuple[float, float], ...], end: float) -> tuple[tuple[float, float], ...]:
    """The stages ((until s, dt s), ...) up to ``end`` s."""
    out = []
    for until, dt in steps:
        out.append((min(until, end), dt))
        if until >= end:
            break
    return tuple(out)


def small_packing(particles: int):
    """A fresh packing of ``particles`` disks in the paper's box shrunk to their density."""
    from grainheat.services.rve.packing import PackingSpec, make_packing

    base = PackingSpec()
    scale = math.sqrt(particles / base.particles)
    return make_packing(PackingSpec(particles=particles, width=base.width * scale,
                                    height=base.height * scale))


def measure(end: float = 5000.0, tolerances: tuple[float, ...] = TOLERANCES,
            refine: int = 4, particles: int | None = None) -> str:
    """``particles``: a fresh packing of that many disks instead of the shipped one (its grid
    shrunk alike)."""
    packing = load_packing(default_packing_path()) if particles is None else \
        small_packing(particles)
    w, h = packing.spec.width, packing.spec.height
    scale = w / 2.5384
    grid = Grid.uniform(w, h, max(10, round(80 * scale)), max(2, round(16 * scale)))
    cells = np.array([grid.nearest_cell(*p) for p in
                      probe_points(w, h, ValidationSettings()).values()])
    area = np.pi * packing.radius**2
    sampler = CellSampler(packing.position, area, grid.x_faces, grid.y_faces)
    graph = heated_graph(packing, packing.spec.material, 100.0)
    outputs = tuple(t for t in OUTPUT_TIMES if t < end) + (end,)

    def run(steps):
        t0 = time.perf_counter()
        if isinstance(steps, float):
            heat = solve_heat_adaptive(graph, area, sampler.cell, cells, steps, end,
                                       snapshot_times=outputs)
        else:
            heat = solve_heat(graph, area, sampler.cell, cells, clip(steps, end), "bdf2",
                              outputs)
        return heat, time.perf_counter() - t0

    reference, _ = run(tuple((until, dt / refine) for until, dt in FORMER))
    lines = [f"{packing.n} disks, {len(graph.pairs)} contacts, {end:g} s; reference: the "
             f"former staged BDF2 steps (2 s after 400 s) {refine} × finer.", "",
             "| steps | steps taken | factorizations | wall time (s) | max over disks (K) | "
             "mean over time (K) | A over time (K) | B over time (K) |",
             "|---|---|---|---|---|---|---|---|"]
    candidates = {**{f"BDF2 {name}": steps for name, steps in CANDIDATES.items()},
                  **{f"adaptive, tolerance {tol:g} K": tol for tol in tolerances}}
    for name, steps in candidates.items():
        heat, seconds = run(steps)
        disks = max(np.abs(heat.snapshots[t] - reference.snapshots[t]).max() for t in outputs)
        errs = [np.abs(own - np.interp(heat.times, reference.times, ref)).max()
                for own, ref in ((heat.mean, reference.mean),
                                 (heat.cells[:, 0], reference.cells[:, 0]),
                                 (heat.cells[:, 1], reference.cells[:, 1]))]
        factorizations = heat.counts["factorizations"] if heat.counts else \
            2 * len(heat.steps)
        lines.append(f"| {name} | {len(heat.times) - 1} | {factorizations} | {seconds:.2f} | "
                     f"{disks:.1e} | " + " | ".join(f"{e:.1e}" for e in errs) + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    from suite import script_main

    script_main("validation-heat-steps")
