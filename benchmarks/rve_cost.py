"""RVE cost: one 500-disk RVE on one core split by phase, and the representativeness study's
run time against the error it buys (seed-to-seed scatter of the volumetric K), read from
``docs/figures/representativeness.json`` (made by ``grainheat study representativeness``).

    python benchmarks/suite.py rve-cost --write
"""
from __future__ import annotations

import json
import statistics
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "docs" / "figures" / "representativeness.json"


def measure(seeds: int = 3, particles: int = 500, study: Path = STUDY) -> str:
    from grainheat.services.rve.protocol import ProtocolSettings, RveSpec, run_rve

    run_rve(RveSpec(particles=60, porosity=0.13))  # load the compiled kernels
    method = ProtocolSettings(approach_speed=None)  # the method's protocol, as for issue 3
    runs = [run_rve(RveSpec(particles=particles, porosity=0.13, seed=seed,
                            protocol=method)).summary() for seed in range(1, seeds + 1)]
    med = {k: statistics.median(r["wall_time_s"][k] for r in runs)
           for k in ("compression", "relaxation", "homogenization", "total")}
    steps = statistics.median(r["steps"]["compression"] + r["steps"]["relaxation"] for r in runs)
    lines = [f"{particles} disks, target η = 0.13, isotropic, method §1 material "
             f"(docs/method.md), the method's protocol, dt = {runs[0]['time_step_s']:.3g} s; "
             f"median of {seeds} seeds, one core:", "",
             "| phase | wall time (s) |", "|---|---|"]
    lines += [f"| {k} | {v:.2f} |" for k, v in med.items()]
    lines.append(f"\n{steps:.0f} steps in all; goal ≤ 10 s (the anchor notes LAMMPS needs about "
                 "20 s for the compression alone to 16 %).")
    if study.exists():
        data = json.loads(study.read_text())
        lines += ["", f"Representativeness study (`{data['command']}`, "
                  f"{data['wall_time_s']:.0f} s on {data['workers']} processes): cost of one "
                  "RVE against the scatter of its volumetric K = (Kxx + Kyy)/2 over seeds. The "
                  "wall times were taken with both cores busy (two study processes, other work "
                  "on the machine), so they run higher than the quiet figure above.", "",
                  "| N | wall time per RVE (s) | std of K (W/(m·K)) | relative std | "
                  "std / √seeds (error of the mean) |", "|---|---|---|---|---|"]
        for row in data["table"]:
            lines.append(f"| {row['particles']} | {row['mean_wall_time_s']:.2f} | "
                         f"{row['std_k']:.3f} | {row['relative_std']:.2%} | "
                         f"{row['std_k'] / row['seeds'] ** 0.5:.3f} |")
    return "\n".join(lines)


if __name__ == "__main__":
    from suite import script_main

    script_main("rve-cost")
