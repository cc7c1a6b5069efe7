"""Frozen-network heat: run time against error for the time step and scheme.

13 500-disk lattice packing (``services.rve.bench.heated_lattice``) in the docs/method.md §6 box,
bottom wall 100 K, 5000 s. The reference is BDF2 at dt = 0.25 s; the error is the largest
|T − T_ref| over all disks at t = 500, 1000, 2000 and 5000 s (those up to ``end``).

    python benchmarks/suite.py heat-frozen --write
"""
from __future__ import annotations

import time

import numpy as np

from grainheat.services.dem.thermal import FrozenNetwork
from grainheat.services.rve.bench import heated_lattice

TIMES = (500.0, 1000.0, 2000.0, 5000.0)
DTS = (0.5, 1.0, 2.0, 5.0, 10.0, 50.0)


def measure(particles: int = 13500, end: float = 5000.0, dts: tuple[float, ...] = DTS,
            reference_dt: float = 0.25) -> str:
    sim = heated_lattice(particles)
    q = sim.particles
    graph = sim.conductance_graph()
    times = np.array([t for t in TIMES if t < end] + [end])
    _, reference = FrozenNetwork(graph).integrate(np.zeros(q.n), end, reference_dt, "bdf2",
                                                  times)
    lines = [f"{q.n} disks, {len(graph.pairs)} contacts, {end:g} s; reference BDF2 dt = "
             f"{reference_dt:g} s.", "", "| scheme | dt (s) | wall time (s) | max error (K) |",
             "|---|---|---|---|"]
    for scheme in ("euler", "bdf2"):
        for dt in dts:
            t0 = time.perf_counter()
            _, temps = FrozenNetwork(graph).integrate(np.zeros(q.n), end, dt, scheme, times)
            seconds = time.perf_counter() - t0
            lines.append(f"| {scheme} | {dt:g} | {seconds:.2f} | "
                         f"{float(np.max(np.abs(temps - reference))):.2e} |")
    return "\n".join(lines)


if __name__ == "__main__":
    from suite import script_main

    script_main("heat-frozen")
