"""Campaign throughput with 1 and 2 local worker processes (the same 8 RVEs of 500 disks at
η = 0.15, 8 wall-speed ratios), each into a fresh database.

    python benchmarks/suite.py campaign-workers --write
"""
from __future__ import annotations

import tempfile
from pathlib import Path

from grainheat.db.store import Store
from grainheat.services.executor import make_executor
from grainheat.services.rve.protocol import ProtocolSettings
from grainheat.services.worker.campaign import Campaign
from grainheat.services.worker.coordinator import run_campaign


def measure(particles: int = 500, rves: int = 8, workers: tuple[int, ...] = (1, 2)) -> str:
    # the method's protocol (no fast approach), as the table was measured for issue 4
    campaign = Campaign(name="bench", particles=particles, seed=50, porosities=[0.15],
                        ratios={"count": rves}, protocol=ProtocolSettings(approach_speed=None))
    rows = []
    for n in workers:
        with tempfile.TemporaryDirectory() as tmp, Store(Path(tmp) / "db.sqlite") as store:
            store.enqueue(campaign.specs(), campaign.name)
            with make_executor(n) as (executor, where):
                result = run_campaign(store, executor, where=where)
            rows.append((n, result["wall_time_s"], result["median_rve_wall_time_s"]))
    lines = [f"{rves} RVEs of {particles} disks (η = 0.15, {rves} ratios), fresh database "
             "each:", "", "| workers | campaign wall time (s) | median RVE (s) |", "|---|---|---|"]
    lines += [f"| {n} | {wall:.1f} | {rve:.2f} |" for n, wall, rve in rows]
    if len(rows) > 1:
        (n1, w1, _), (n2, w2, _) = rows[0], rows[-1]
        lines.append(f"\n**{n2} workers / {n1} worker{'s' if n1 > 1 else ''}: {w1 / w2:.2f}× "
                     "faster** (2 cores; each RVE slows when both cores are busy)")
    return "\n".join(lines)


if __name__ == "__main__":
    from suite import script_main

    script_main("campaign-workers")
