"""RVE cost: one 500-disk RVE on one core split by phase, and the representativeness study's
run time against the error it buys (seed-to-seed scatter of the volumetric K).

    python benchmarks/rve_cost.py --seeds 3 --write     # after `grainheat study representativeness`
"""
from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

from _tables import replace_section

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--study", type=Path,
                        default=ROOT / "docs/figures/representativeness.json")
    parser.add_argument("--write", action="store_true")
    args = parser.parse_args()
    from grainheat.services.rve.protocol import ProtocolSettings, RveSpec, run_rve

    run_rve(RveSpec(particles=60, porosity=0.13))  # load the compiled kernels
    method = ProtocolSettings(approach_speed=None)  # the method's protocol, as for issue 3
    runs = []
    for seed in range(1, args.seeds + 1):
        r = run_rve(RveSpec(particles=500, porosity=0.13, seed=seed,
                            protocol=method)).summary()
        runs.append(r)
    med = {k: statistics.median(r["wall_time_s"][k] for r in runs)
           for k in ("compression", "relaxation", "homogenization", "total")}
    steps = statistics.median(r["steps"]["compression"] + r["steps"]["relaxation"] for r in runs)
    out = {"one_rve_500": med, "steps": steps, "seeds": args.seeds}
    lines = [f"500 disks, target η = 0.13, isotropic, method §1 material (docs/method.md), "
             f"the method's protocol, dt = {runs[0]['time_step_s']:.3g} s; median of "
             f"{args.seeds} seeds, one core:", "",
             "| phase | wall time (s) |", "|---|---|"]
    lines += [f"| {k} | {v:.2f} |" for k, v in med.items()]
    lines.append(f"\n{steps:.0f} steps in all; goal ≤ 10 s (the anchor notes LAMMPS needs about "
                 "20 s for the compression alone to 16 %).")
    if args.study.exists():
        study = json.loads(args.study.read_text())
        seconds = study["wall_time_s"]
        lines += ["", f"Representativeness study (`{study['command']}`, {seconds:.0f} s"
                  f" on {study['workers']} processes): cost of one RVE against the scatter of "
                  "its volumetric K = (Kxx + Kyy)/2 over seeds. The wall times were taken "
                  "with both cores busy (two study processes, other work on the machine), so "
                  "they run higher than the quiet figure above.", "",
                  "| N | wall time per RVE (s) | std of K (W/(m·K)) | relative std | "
                  "std / √seeds (error of the mean) |", "|---|---|---|---|---|"]
        for row in study["table"]:
            lines.append(f"| {row['particles']} | {row['mean_wall_time_s']:.2f} | "
                         f"{row['std_k']:.3f} | {row['relative_std']:.2%} | "
                         f"{row['std_k'] / row['seeds'] ** 0.5:.3f} |")
        out["study"] = study["table"]
    print(json.dumps(out, indent=1))
    if args.write:
        replace_section(ROOT / "BENCHMARKS.md", "rve-cost", "\n".join(lines))


if __name__ == "__main__":
    main()
