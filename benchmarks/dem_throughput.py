"""DEM throughput side by side with LAMMPS on the anchor's 500-disk compression scene.

Runs ``grainheat bench dem --packing <anchor packing.csv> --json`` and LAMMPS
(``lmp -in in.compress2d -var nsteps -1``, one rank) alternately, ``--repeats`` times each,
and prints (and with ``--write`` puts into BENCHMARKS.md) the medians and their ratio.

    python benchmarks/dem_throughput.py --repeats 3 --write   # peer inputs: benchmarks/peers/dem
"""
from __future__ import annotations

import argparse
import json
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from _tables import replace_section

ROOT = Path(__file__).resolve().parents[1]


def run_grainheat(packing: Path) -> dict:
    out = subprocess.run([sys.executable, "-m", "grainheat.clients.cli", "bench", "dem",
                          "--packing", str(packing), "--json"],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def run_lammps(anchor: Path) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp) / "lammps"
        shutil.copytree(anchor / "lammps", work)
        out = subprocess.run(["lmp", "-in", "in.compress2d", "-var", "nsteps", "-1",
                              "-log", "none"], cwd=work, capture_output=True, text=True,
                             check=True).stdout
    loop = re.search(r"Loop time of ([\d.eE+-]+) on \d+ procs for (\d+) steps with (\d+) atoms",
                     out)
    seconds, steps, atoms = float(loop.group(1)), int(loop.group(2)), int(loop.group(3))
    split = {m.group(1): float(m.group(2)) for m in
             re.finditer(r"^(Pair|Neigh|Modify|Comm|Output|Other)\s*\|\s*[\d.eE+-]+\s*\|\s*"
                         r"([\d.eE+-]+)", out, re.M)}
    return {"wall_time_s": seconds, "steps": steps,
            "particle_steps_per_s": atoms * steps / seconds, "split_s": split}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--anchors", type=Path, default=ROOT / "benchmarks" / "peers" / "dem")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--write", action="store_true", help="update BENCHMARKS.md")
    args = parser.parse_args()
    ours, peer = [], []
    for _ in range(args.repeats):
        ours.append(run_grainheat(args.anchors / "packing.csv"))
        if shutil.which("lmp"):
            peer.append(run_lammps(args.anchors))
    med = lambda rows, key: statistics.median(r[key] for r in rows)  # noqa: E731
    result = {"grainheat": {"median_wall_time_s": med(ours, "wall_time_s"),
                            "median_particle_steps_per_s": med(ours, "particle_steps_per_s"),
                            "steps": ours[0]["steps"], "share": ours[-1]["share"],
                            "runs": [r["wall_time_s"] for r in ours]}}
    if peer:
        result["lammps"] = {"median_wall_time_s": med(peer, "wall_time_s"),
                            "median_particle_steps_per_s": med(peer, "particle_steps_per_s"),
                            "steps": peer[0]["steps"], "split_s": peer[-1]["split_s"],
                            "runs": [r["wall_time_s"] for r in peer]}
        result["speedup_vs_lammps"] = (result["lammps"]["median_wall_time_s"]
                                       / result["grainheat"]["median_wall_time_s"])
    print(json.dumps(result, indent=1))
    if args.write:
        g = result["grainheat"]
        rows = ["| code | steps | loop time (median) | particle-steps/s | split |",
                "|---|---|---|---|---|",
                f"| grainheat (numba, 1 thread) | {g['steps']} | {g['median_wall_time_s']:.2f} s | "
                f"{g['median_particle_steps_per_s']:.3g} | " + ", ".join(
                    f"{k} {v:.0%}" for k, v in g["share"].items()) + " |"]
        if peer:
            p = result["lammps"]
            total = sum(p["split_s"].values()) or 1.0
            rows.append(f"| LAMMPS 29Sep2021 (1 rank) | {p['steps']} | "
                        f"{p['median_wall_time_s']:.2f} s | "
                        f"{p['median_particle_steps_per_s']:.3g} | " + ", ".join(
                            f"{k} {v / total:.0%}" for k, v in p["split_s"].items() if v > 0)
                        + " |")
            rows.append(f"\n**grainheat / LAMMPS speed-up: {result['speedup_vs_lammps']:.2f}×** "
                        f"(medians of {args.repeats} alternating runs each, same session)")
        replace_section(ROOT / "BENCHMARKS.md", "dem-throughput", "\n".join(rows))


if __name__ == "__main__":
    main()
