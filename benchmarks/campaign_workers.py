"""Campaign throughput with 1 and 2 local worker processes (the same 8 RVEs of 500 disks at
η = 0.15, 8 wall-speed ratios), each into a fresh database.

    python benchmarks/campaign_workers.py --write
"""
from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from _tables import replace_section

from grainheat.db.store import Store
from grainheat.services.executor import make_executor
from grainheat.services.rve.protocol import ProtocolSettings
from grainheat.services.worker.campaign import Campaign
from grainheat.services.worker.coordinator import run_campaign

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true")
    args = parser.parse_args()
    # the method's protocol (no fast approach), as the table was measured for issue 4
    campaign = Campaign(name="bench", particles=500, seed=50, porosities=[0.15],
                        ratios={"count": 8}, protocol=ProtocolSettings(approach_speed=None))
    rows = []
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as tmp, Store(Path(tmp) / "db.sqlite") as store:
            store.enqueue(campaign.specs(), campaign.name)
            with make_executor(workers) as (executor, where):
                result = run_campaign(store, executor, where=where)
            rows.append({"workers": workers, "wall_time_s": result["wall_time_s"],
                         "median_rve_s": result["median_rve_wall_time_s"],
                         "done": result["counts"]["done"]})
    speedup = rows[0]["wall_time_s"] / rows[1]["wall_time_s"]
    print(json.dumps({"rows": rows, "speedup_2_over_1": speedup}, indent=1))
    if args.write:
        lines = ["8 RVEs of 500 disks (η = 0.15, 8 ratios), fresh database each:", "",
                 "| workers | campaign wall time (s) | median RVE (s) |", "|---|---|---|"]
        lines += [f"| {r['workers']} | {r['wall_time_s']:.1f} | {r['median_rve_s']:.2f} |"
                  for r in rows]
        lines.append(f"\n**2 workers / 1 worker: {speedup:.2f}× faster** (2 cores; each RVE "
                     "slows when both cores are busy)")
        replace_section(ROOT / "BENCHMARKS.md", "campaign-workers", "\n".join(lines))


if __name__ == "__main__":
    main()
