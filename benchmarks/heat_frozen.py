"""Frozen-network heat: run time against error for the time step and scheme.

13 500-disk lattice packing (``services.rve.bench.heated_lattice``) in the docs/method.md §6 box,
bottom wall 100 K, 5000 s. The reference is BDF2 at dt = 0.25 s; the error is the largest
|T − T_ref| over all disks at t = 500, 1000, 2000 and 5000 s.

    python benchmarks/heat_frozen.py --write
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from _tables import replace_section

from grainheat.services.dem.thermal import FrozenNetwork
from grainheat.services.rve.bench import heated_lattice

ROOT = Path(__file__).resolve().parents[1]
TIMES = [500.0, 1000.0, 2000.0, 5000.0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true")
    parser.add_argument("--particles", type=int, default=13500)
    args = parser.parse_args()
    sim = heated_lattice(args.particles)
    q = sim.particles
    graph = sim.conductance_graph()
    _, reference = FrozenNetwork(graph).integrate(np.zeros(q.n), 5000.0, 0.25, "bdf2", TIMES)
    rows = []
    for scheme in ("euler", "bdf2"):
        for dt in (0.5, 1.0, 2.0, 5.0, 10.0, 50.0):
            t0 = time.perf_counter()
            _, temps = FrozenNetwork(graph).integrate(np.zeros(q.n), 5000.0, dt, scheme, TIMES)
            seconds = time.perf_counter() - t0
            rows.append({"scheme": scheme, "dt_s": dt, "wall_time_s": seconds,
                         "max_error_k": float(np.max(np.abs(temps - reference)))})
    print(json.dumps(rows, indent=1))
    if args.write:
        lines = [f"{q.n} disks, {len(graph.pairs)} contacts, 5000 s; reference BDF2 dt = 0.25 s.",
                 "", "| scheme | dt (s) | wall time (s) | max error (K) |", "|---|---|---|---|"]
        lines += [f"| {r['scheme']} | {r['dt_s']:g} | {r['wall_time_s']:.2f} | "
                  f"{r['max_error_k']:.2e} |" for r in rows]
        replace_section(ROOT / "BENCHMARKS.md", "heat-frozen", "\n".join(lines))


if __name__ == "__main__":
    main()
