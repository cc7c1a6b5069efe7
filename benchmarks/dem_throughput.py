"""DEM throughput side by side with LAMMPS on the anchor's 500-disk compression scene.

Runs ``grainheat bench dem --packing <anchor packing.csv> --json`` and LAMMPS
(``lmp -in in.compress2d -var nsteps -1``, one rank) alternately, ``repeats`` times each:
the medians and their ratio. Without ``lmp`` on the PATH the LAMMPS row is left out.

    python benchmarks/suite.py dem-throughput --write     # peer inputs: benchmarks/peers/dem
"""
from __future__ import annotations

import json
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ANCHORS = ROOT / "benchmarks" / "peers" / "dem"


def run_grainheat(packing: Path, steps: int | None = None) -> dict:
    """``grainheat bench dem`` on ``packing`` (to box porosity 0.16 unless ``steps``)."""
    out = subprocess.run([sys.executable, "-m", "grainheat.clients.cli", "bench", "dem",
                          "--packing", str(packing), "--json",
                          *(["--steps", str(steps)] if steps else [])],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def run_lammps(anchor: Path, steps: int | None = None) -> dict:
    """LAMMPS on the anchor's input (to porosity 0.16 unless ``steps``): its loop time."""
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp) / "lammps"
        shutil.copytree(anchor / "lammps", work)
        out = subprocess.run(["lmp", "-in", "in.compress2d", "-var", "nsteps",
                              str(steps or -1), "-log", "none"], cwd=work, capture_output=True,
                             text=True, check=True).stdout
    loop = re.search(r"Loop time of ([\d.eE+-]+) on \d+ procs for (\d+) steps with (\d+) atoms",
                     out)
    if loop is None:
        raise RuntimeError(f"no loop time in LAMMPS' output: {out[-500:]}")
    seconds, n_steps, atoms = float(loop.group(1)), int(loop.group(2)), int(loop.group(3))
    split = {m.group(1): float(m.group(2)) for m in
             re.finditer(r"^(Pair|Neigh|Modify|Comm|Output|Other)\s*\|\s*[\d.eE+-]+\s*\|\s*"
                         r"([\d.eE+-]+)", out, re.M)}
    return {"wall_time_s": seconds, "steps": n_steps,
            "particle_steps_per_s": atoms * n_steps / seconds, "split_s": split}


def measure(repeats: int = 3, steps: int | None = None, anchors: Path = ANCHORS) -> str:
    ours, peer = [], []
    for _ in range(repeats):
        ours.append(run_grainheat(anchors / "packing.csv", steps))
        if shutil.which("lmp"):
            peer.append(run_lammps(anchors, steps))

    def med(rows: list[dict], key: str) -> float:
        return statistics.median(r[key] for r in rows)

    rows = ["| code | steps | loop time (median) | particle-steps/s | split |",
            "|---|---|---|---|---|",
            f"| grainheat (numba, 1 thread) | {ours[0]['steps']} | "
            f"{med(ours, 'wall_time_s'):.2f} s | {med(ours, 'particle_steps_per_s'):.3g} | "
            + ", ".join(f"{k} {v:.0%}" for k, v in ours[-1]["share"].items()) + " |"]
    if peer:
        split = peer[-1]["split_s"]
        total = sum(split.values()) or 1.0
        rows.append(f"| LAMMPS 29Sep2021 (1 rank) | {peer[0]['steps']} | "
                    f"{med(peer, 'wall_time_s'):.2f} s | "
                    f"{med(peer, 'particle_steps_per_s'):.3g} | " + ", ".join(
                        f"{k} {v / total:.0%}" for k, v in split.items() if v > 0) + " |")
        speedup = med(peer, "wall_time_s") / med(ours, "wall_time_s")
        rows.append(f"\n**grainheat / LAMMPS speed-up: {speedup:.2f}×** (medians of {repeats} "
                    "alternating runs each, same session)")
    else:
        rows.append("\nLAMMPS (`lmp`) is not installed here: grainheat's side only.")
    return "\n".join(rows)


if __name__ == "__main__":
    from suite import script_main

    script_main("dem-throughput")
