"""Validation scene, DEM heat on the frozen network: run time against error for the steps.

The shipped 13 500-disk packing, bottom wall 100 K, 5000 s: the default error-controlled BDF4
(``solve_heat`` without stages: one solve per step, local error ≤ the tolerance per step) at
three tolerances, BDF3, the former staged BDF2 (``heating.STAGED_STEPS``), uniform BDF2 steps
and the extrapolated Euler controller (``solve_heat_adaptive``, three solves per step). The
reference: the staged BDF2 of 2 s after 400 s (1/32 s to 4 s, 0.25 s to 40 s, 1 s to 400 s)
with every step ``refine`` × finer (16: 1/512 s at the start, 47 000 steps; 8 × finer differs
from it by 2e-4 K at most, so its own error is ~5e-5 K). Errors: the largest |T − T_ref| over
all disks at 100, 500, 1000, 2000 and 5000 s; and over time for the mean and the probe
windows A and B (3 × 3 cells of the 80 × 16 grid, as the scene reads them), each run's series
read at every step of the reference (the cubic through its four nearest steps, as the
scene's comparison reads it), in K.

    python benchmarks/suite.py validation-heat-steps --write
"""
from __future__ import annotations

import math
import time

import numpy as np

from grainheat.clients.scenes.validation.scene import (
    OUTPUT_TIMES,
    ValidationSettings,
    probe_layout,
)
from grainheat.db.store import default_packing_path
from grainheat.services.rve.heating import (
    HEAT_TOLERANCE,
    STAGED_STEPS,
    heated_graph,
    solve_heat,
    solve_heat_adaptive,
)
from grainheat.services.rve.packing import load_packing

FORMER = STAGED_STEPS[:-1] + ((5000.0, 2.0),)  # the reference's stages, ``refine`` × finer
TOLERANCES = (1e-3, HEAT_TOLERANCE, 1e-4)  # K, local error per step of the BDF4 controller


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
            refine: int = 16, particles: int | None = None) -> str:
    """``particles``: a fresh packing of that many disks instead of the shipped one (its grid
    shrunk alike)."""
    packing = load_packing(default_packing_path()) if particles is None else \
        small_packing(particles)
    w = packing.spec.width
    scale = w / 2.5384
    settings = ValidationSettings(nx=max(10, round(80 * scale)), ny=max(2, round(16 * scale)))
    _, _, windows, cell_of_disk = probe_layout(packing, settings)
    area = np.pi * packing.radius**2
    graph = heated_graph(packing, packing.spec.material, 100.0)
    outputs = tuple(t for t in (settings.explicit_window, *OUTPUT_TIMES) if t < end) + (end,)

    def run(how):
        t0 = time.perf_counter()
        if isinstance(how, float):  # the extrapolated Euler controller
            heat = solve_heat_adaptive(graph, area, cell_of_disk, windows, how, end,
                                       snapshot_times=outputs)
        elif how[0] == "bdf":
            heat = solve_heat(graph, area, cell_of_disk, windows, None, snapshot_times=outputs,
                              t_end=end, order=how[1], tolerance=how[2])
        else:
            heat = solve_heat(graph, area, cell_of_disk, windows, clip(how[1], end), "bdf2",
                              outputs)
        return heat, time.perf_counter() - t0

    reference, _ = run(("bdf2", tuple((until, dt / refine) for until, dt in FORMER)))
    truth = np.column_stack([reference.mean, reference.cells])
    lines = [f"{packing.n} disks, {len(graph.pairs)} contacts, {end:g} s; reference: staged "
             f"BDF2 (2 s after 400 s) {refine} × finer, {len(reference.times) - 1} steps.", "",
             "| steps | steps taken | solves | factorizations | wall time (s) | "
             "max over disks (K) | mean over time (K) | A over time (K) | B over time (K) |",
             "|---|---|---|---|---|---|---|---|---|"]
    candidates = {
        **{f"BDF4 error-controlled, {tol:g} K" + (" (default)" if tol == HEAT_TOLERANCE
                                                  else ""): ("bdf", 4, tol)
           for tol in tolerances},
        "BDF3 error-controlled, 1e-4 K": ("bdf", 3, 1e-4),
        "BDF2 staged (the former default, 5 s after 400 s)": ("bdf2", STAGED_STEPS),
        "BDF2 uniform 2 s": ("bdf2", ((5000.0, 2.0),)),
        "BDF2 uniform 5 s": ("bdf2", ((5000.0, 5.0),)),
        "extrapolated Euler, tolerance 0.003 K": 3e-3}
    for name, how in candidates.items():
        heat, seconds = run(how)
        disks = max(np.abs(heat.snapshots[t] - reference.snapshots[t]).max() for t in outputs)
        errs = np.abs(heat.series_at(reference.times) - truth).max(axis=0)
        counts = heat.counts or {"solves": len(heat.times) - 1,
                                 "factorizations": 2 * len(heat.steps)}
        lines.append(f"| {name} | {len(heat.times) - 1} | {counts['solves']} | "
                     f"{counts['factorizations']} | {seconds:.2f} | {disks:.1e} | "
                     + " | ".join(f"{e:.1e}" for e in errs) + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    from suite import script_main

    script_main("validation-heat-steps")
