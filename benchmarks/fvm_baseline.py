"""The 80 × 16, 5000-step FVM scene: grainheat side by side with OpenFOAM's laplacianFoam.

Both run as whole processes, alternately, ``--repeats`` times: ``grainheat fvm run
clients/scenes/baseline_isotropic.toml --json`` and laplacianFoam on the anchor's case (PCG
tol 1e-6, its tutorial setting). Per-step times: grainheat's from its own report;
laplacianFoam's as (run − 1-step run)/4999.

    python benchmarks/fvm_baseline.py --repeats 5 --write
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _tables import replace_section

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "clients/scenes/baseline_isotropic.toml"


def time_grainheat(scene: Path = SCENE) -> tuple[float, dict]:
    """Whole-process wall time (s) and the JSON of ``grainheat fvm run scene``."""
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "grainheat.clients.cli", "fvm", "run",
                          str(scene), "--json"], capture_output=True, text=True, check=True)
    return time.perf_counter() - t0, json.loads(out.stdout)


def openfoam_case(anchor: Path, work: Path, name: str, *opts: str) -> Path:
    case = work / name
    subprocess.run([sys.executable, str(anchor / "openfoam/make_case.py"), str(case), *opts],
                   check=True, capture_output=True)
    _foam("blockMesh", case)
    return case


def _foam(cmd: str, case: Path) -> float:
    script = (f"source /usr/share/openfoam/etc/bashrc >/dev/null 2>&1; cd '{case}' && "
              f"rm -rf postProcessing [1-9]* && {cmd} > log.{cmd} 2>&1")
    t0 = time.perf_counter()
    subprocess.run(["bash", "-c", script], check=True)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--anchors", type=Path, default=ROOT / "benchmarks" / "peers" / "fvm")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--write", action="store_true")
    args = parser.parse_args()
    have_foam = Path("/usr/share/openfoam/etc/bashrc").exists()
    ours, step_ours, foam, foam_one = [], [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        if have_foam:
            stock = openfoam_case(args.anchors, Path(tmp), "stock", "--tol", "1e-6")
            one = openfoam_case(args.anchors, Path(tmp), "one", "--tol", "1e-6",
                                "--end-time", "1", "--write-interval", "1")
        for _ in range(args.repeats):
            wall, result = time_grainheat()
            ours.append(wall)
            step_ours.append(result["solver"]["time_per_step_s"])
            if have_foam:
                foam.append(_foam("laplacianFoam", stock))
                foam_one.append(_foam("laplacianFoam", one))
    med = statistics.median
    res = {"grainheat_process_s": med(ours), "grainheat_per_step_s": med(step_ours),
           "runs": ours, "cpu": os.cpu_count()}
    if foam:
        per_step = (med(foam) - med(foam_one)) / 4999
        res.update({"laplacianfoam_process_s": med(foam), "laplacianfoam_1step_s": med(foam_one),
                    "laplacianfoam_per_step_s": per_step,
                    "process_ratio": med(ours) / med(foam),
                    "per_step_ratio": med(step_ours) / per_step})
    print(json.dumps(res, indent=1))
    if args.write:
        rows = ["| code | whole process (median) | per step |", "|---|---|---|",
                "| grainheat `fvm run` (implicit Euler, LAPACK banded Cholesky) | "
                 f"{res['grainheat_process_s']:.2f} s"
                f" | {res['grainheat_per_step_s'] * 1e6:.0f} µs |"]
        if foam:
            rows.append(f"| OpenFOAM v1912 laplacianFoam (PCG 1e-6) | "
                        f"{res['laplacianfoam_process_s']:.2f} s | "
                        f"{res['laplacianfoam_per_step_s'] * 1e6:.0f} µs |")
            ratio = res["process_ratio"]
            rows.append(f"\n**grainheat / laplacianFoam: whole process {ratio:.2f}×, "
                        f"per step {res['per_step_ratio']:.2f}×** (medians of {args.repeats} "
                        "alternating runs; < 1 means grainheat is faster)")
        replace_section(ROOT / "BENCHMARKS.md", "fvm-baseline", "\n".join(rows))


if __name__ == "__main__":
    main()
