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

    python benchmarks/suite.py peers --write        # ~2 min
"""
from __future__ import annotations

import shutil
import statistics
import subprocess
import tempfile
from pathlib import Path
from typing import Any

from _tables import command
from dem_throughput import run_grainheat, run_lammps
from fvm_baseline import END, FOAM, baseline_scene, foam, openfoam_case, time_grainheat

ROOT = Path(__file__).resolve().parents[1]
PEERS = ROOT / "benchmarks" / "peers"


def lammps_version() -> str | None:
    """"29 Sep 2021 - Update 2" from ``lmp -h``'s banner, or None without LAMMPS."""
    if not shutil.which("lmp"):
        return None
    out = subprocess.run(["lmp", "-h"], capture_output=True, text=True).stdout
    banner = next((ln for ln in out.splitlines() if "Simulator - " in ln), "")
    return banner.split("Simulator - ", 1)[-1].strip() or "(version unknown)"


def dem(repeats: int, steps: int | None = None) -> dict:
    ours, peer = [], []
    for _ in range(repeats):
        run = run_grainheat(PEERS / "dem" / "packing.csv", steps)
        ours.append(run["wall_time_s"])
        if shutil.which("lmp"):
            peer.append(run_lammps(PEERS / "dem", steps)["wall_time_s"])
    out = {"grainheat_s": statistics.median(ours), "grainheat_runs": ours,
           "steps": run["steps"]}
    if peer:
        out.update(lammps_s=statistics.median(peer), lammps_runs=peer,
                   ratio=statistics.median(peer) / statistics.median(ours),
                   lammps_version=lammps_version())
    return out


def fvm(repeats: int, end: float = END) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        fixed_scene = baseline_scene(Path(tmp), end)
        adaptive = baseline_scene(Path(tmp), end, tolerance=0.1)
        case = openfoam_case(PEERS / "fvm", Path(tmp), "stock", "--tol", "1e-6", "--end-time",
                             f"{end:g}", "--write-interval", f"{end:g}") if FOAM.exists() \
            else None
        fixed, adapt, peer, probes = [], [], [], {}
        for _ in range(repeats):
            wall, r = time_grainheat(fixed_scene)
            fixed.append(wall)
            probes["fixed"] = r["probes_k"]
            wall, r = time_grainheat(adaptive)
            adapt.append(wall)
            probes["adaptive"], steps = r["probes_k"], r["steps"]
            if case is not None:
                peer.append(foam("laplacianFoam", case))
    med = statistics.median
    out = {"fixed_s": med(fixed), "adaptive_s": med(adapt), "adaptive_steps": steps,
           "probes_k": probes, "end": end}
    if peer:
        out.update(laplacianfoam_s=med(peer), fixed_ratio=med(fixed) / med(peer),
                   adaptive_ratio=med(adapt) / med(peer))
    return out


def document(result: dict, repeats: int, fvm_repeats: int) -> str:
    d, f = result["dem"], result["fvm"]
    rows = ["| scene | grainheat | peer | peer / grainheat |", "|---|---|---|---|"]
    if "lammps_s" in d:
        steps = f"{d['steps']:,}".replace(",", " ")
        rows.append(f"| DEM: 500-disk wall compression, {steps} steps (loop time) | "
                    f"{d['grainheat_s']:.2f} s (numba, 1 thread) | {d['lammps_s']:.2f} s "
                    f"(LAMMPS {d['lammps_version']}, 1 rank) | **{d['ratio']:.2f}×** |")
    else:
        rows.append(f"| DEM: 500-disk wall compression | {d['grainheat_s']:.2f} s | LAMMPS "
                    "not installed | |")
    if "laplacianfoam_s" in f:
        rows.append(f"| FVM: 80 × 16 baseline, Euler dt = 1 s, {f['end']:g} steps (whole "
                    "process) | "
                    f"{f['fixed_s']:.2f} s | {f['laplacianfoam_s']:.2f} s (OpenFOAM v1912 "
                    f"laplacianFoam, PCG 1e-6) | **{1 / f['fixed_ratio']:.2f}×** |")
        rows.append(f"| FVM: the same, grainheat's error-controlled steps at 0.1 K "
                    f"({f['adaptive_steps']} steps) | {f['adaptive_s']:.2f} s | "
                    f"{f['laplacianfoam_s']:.2f} s (dt = 1 s) | "
                    f"**{1 / f['adaptive_ratio']:.2f}×** |")
    else:
        rows.append(f"| FVM: 80 × 16 baseline | {f['fixed_s']:.2f} s (adaptive 0.1 K: "
                    f"{f['adaptive_s']:.2f} s) | OpenFOAM not installed | |")
    at = f"{f['end']:g}"
    a, b = f["probes_k"]["fixed"]["A"][at], f["probes_k"]["adaptive"]["A"][at]
    return "\n".join([
        f"Regenerate: `{command('peers')}` (about "
        f"{result['wall_time_s'] / 60:.0f} min; the peers from Debian: `apt-get install "
        "lammps openfoam`; their inputs are in `benchmarks/peers/`).", "",
        f"Medians of {repeats} DEM and {fvm_repeats} FVM runs, grainheat and the peer "
        "alternating, in one session on this "
        "2-core machine. Ratios above 1: grainheat is faster.", "", *rows, "",
        f"The two FVM settings agree at probe A at {at} s to {abs(a - b):.3f} K "
        f"({a:.3f} K against {b:.3f} K).", ""])


def measure(repeats: int = 3, steps: int | None = None, end: float = END,
            fvm_repeats: int | None = None) -> str:
    """``repeats`` DEM runs (to box porosity 0.16 unless ``steps``) and ``fvm_repeats``
    (default ``repeats`` + 2) FVM runs of the baseline to ``end`` s, each alternating with its
    peer."""
    import time

    t0 = time.perf_counter()
    n_fvm = repeats + 2 if fvm_repeats is None else fvm_repeats
    result: dict[str, Any] = {"dem": dem(repeats, steps), "fvm": fvm(n_fvm, end)}
    result["wall_time_s"] = time.perf_counter() - t0
    return document(result, repeats, n_fvm)


if __name__ == "__main__":
    from suite import script_main

    script_main("peers")
