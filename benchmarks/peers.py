"""The peers side by side in one run (issue 12): LAMMPS on the DEM speed scene and OpenFOAM's
laplacianFoam on the FVM baseline, each alternating with grainheat, so every ratio is
measured in the same session. Writes the "peers" section of docs/benchmarks.md.

- DEM: the anchor's 500-disk wall compression (445 815 steps, ``benchmarks/peers/dem``):
  ``grainheat bench dem`` against ``lmp -in in.compress2d`` (one rank), loop times.
- FVM: the 80 × 16 baseline scene, 5000 s, whole processes: ``grainheat fvm run`` at the
  method's implicit Euler dt = 1 s, and with the error-controlled steps at 0.1 K (the
  recommended setting, docs/benchmarks.md), against laplacianFoam (PCG 1e-6, dt = 1 s).

A peer that is not installed (Debian: ``apt-get install lammps openfoam``) is left out and the
section says so.

    python benchmarks/peers.py --write        # ~2 min
"""
from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

from _tables import replace_section
from dem_throughput import run_grainheat, run_lammps
from fvm_baseline import SCENE, _foam, openfoam_case, time_grainheat

ROOT = Path(__file__).resolve().parents[1]
PEERS = ROOT / "benchmarks" / "peers"
FOAM = Path("/usr/share/openfoam/etc/bashrc")


def lammps_version() -> str | None:
    """"29 Sep 2021 - Update 2" from ``lmp -h``'s banner, or None without LAMMPS."""
    if not shutil.which("lmp"):
        return None
    out = subprocess.run(["lmp", "-h"], capture_output=True, text=True).stdout
    banner = next((ln for ln in out.splitlines() if "Simulator - " in ln), "")
    return banner.split("Simulator - ", 1)[-1].strip() or "(version unknown)"


def dem(repeats: int) -> dict:
    ours, peer = [], []
    for _ in range(repeats):
        ours.append(run_grainheat(PEERS / "dem" / "packing.csv")["wall_time_s"])
        if shutil.which("lmp"):
            peer.append(run_lammps(PEERS / "dem")["wall_time_s"])
    out = {"grainheat_s": statistics.median(ours), "grainheat_runs": ours}
    if peer:
        out.update(lammps_s=statistics.median(peer), lammps_runs=peer,
                   ratio=statistics.median(peer) / statistics.median(ours),
                   lammps_version=lammps_version())
    return out


def fvm(repeats: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        adaptive = Path(tmp) / "baseline_adaptive.toml"
        text = SCENE.read_text().replace('scheme = "euler"', 'scheme = "euler"\ntolerance = 0.1')
        adaptive.write_text(text)
        have = FOAM.exists()
        case = openfoam_case(PEERS / "fvm", Path(tmp), "stock", "--tol", "1e-6") if have \
            else None
        fixed, adapt, foam, probes = [], [], [], {}
        for _ in range(repeats):
            wall, r = time_grainheat(SCENE)
            fixed.append(wall)
            probes["fixed"] = r["probes_k"]
            wall, r = time_grainheat(adaptive)
            adapt.append(wall)
            probes["adaptive"], steps = r["probes_k"], r["steps"]
            if case is not None:
                foam.append(_foam("laplacianFoam", case))
    med = statistics.median
    out = {"fixed_s": med(fixed), "adaptive_s": med(adapt), "adaptive_steps": steps,
           "probes_k": probes}
    if foam:
        out.update(laplacianfoam_s=med(foam), fixed_ratio=med(fixed) / med(foam),
                   adaptive_ratio=med(adapt) / med(foam))
    return out


def document(result: dict, repeats: int) -> str:
    d, f = result["dem"], result["fvm"]
    rows = ["| scene | grainheat | peer | peer / grainheat |", "|---|---|---|---|"]
    if "lammps_s" in d:
        rows.append(f"| DEM: 500-disk wall compression, 445 815 steps (loop time) | "
                    f"{d['grainheat_s']:.2f} s (numba, 1 thread) | {d['lammps_s']:.2f} s "
                    f"(LAMMPS {d['lammps_version']}, 1 rank) | **{d['ratio']:.2f}×** |")
    else:
        rows.append(f"| DEM: 500-disk wall compression | {d['grainheat_s']:.2f} s | LAMMPS "
                    "not installed | |")
    if "laplacianfoam_s" in f:
        rows.append(f"| FVM: 80 × 16 baseline, Euler dt = 1 s, 5000 steps (whole process) | "
                    f"{f['fixed_s']:.2f} s | {f['laplacianfoam_s']:.2f} s (OpenFOAM v1912 "
                    f"laplacianFoam, PCG 1e-6) | **{1 / f['fixed_ratio']:.2f}×** |")
        rows.append(f"| FVM: the same, grainheat's error-controlled steps at 0.1 K "
                    f"({f['adaptive_steps']} steps) | {f['adaptive_s']:.2f} s | "
                    f"{f['laplacianfoam_s']:.2f} s (dt = 1 s) | "
                    f"**{1 / f['adaptive_ratio']:.2f}×** |")
    else:
        rows.append(f"| FVM: 80 × 16 baseline | {f['fixed_s']:.2f} s (adaptive 0.1 K: "
                    f"{f['adaptive_s']:.2f} s) | OpenFOAM not installed | |")
    a, b = f["probes_k"]["fixed"]["A"]["5000"], f["probes_k"]["adaptive"]["A"]["5000"]
    return "\n".join([
        f"Regenerate: `cd benchmarks && ../.venv/bin/python peers.py --write` (about "
        f"{result['wall_time_s'] / 60:.0f} min; the peers from Debian: `apt-get install "
        "lammps openfoam`; their inputs are in `benchmarks/peers/`).", "",
        f"Medians of {repeats} DEM and {repeats + 2} FVM runs, grainheat and the peer "
        "alternating, in one session on this "
        "2-core machine. Ratios above 1: grainheat is faster.", "", *rows, "",
        f"The two FVM settings agree at probe A at 5000 s to {abs(a - b):.3f} K "
        f"({a:.3f} K against {b:.3f} K).", ""])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--write", action="store_true")
    args = parser.parse_args()
    t0 = time.perf_counter()
    result = {"dem": dem(args.repeats), "fvm": fvm(args.repeats + 2)}
    result["wall_time_s"] = time.perf_counter() - t0
    print(json.dumps(result, indent=1))
    if args.write:
        replace_section(ROOT / "docs" / "benchmarks.md", "peers",
                        document(result, args.repeats))


if __name__ == "__main__":
    main()
