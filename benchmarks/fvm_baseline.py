"""The 80 × 16, 5000-step FVM scene: grainheat side by side with OpenFOAM's laplacianFoam.

Both run as whole processes, alternately, ``repeats`` times: ``grainheat fvm run
clients/scenes/baseline_isotropic.toml --json`` and laplacianFoam on the anchor's case (PCG
tol 1e-6, its tutorial setting). Per-step times: grainheat's from its own report;
laplacianFoam's as (run − 1-step run)/(steps − 1). Without OpenFOAM
(``/usr/share/openfoam/etc/bashrc``) its row is left out.

    python benchmarks/suite.py fvm-baseline --write
"""
from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "clients/scenes/baseline_isotropic.toml"
ANCHORS = ROOT / "benchmarks" / "peers" / "fvm"
FOAM = Path("/usr/share/openfoam/etc/bashrc")
END = 5000.0  # s, the scene's end at dt = 1 s


def baseline_scene(folder: Path, end: float = END, tolerance: float | None = None) -> Path:
    """The baseline scene file, or a copy in ``folder`` cut to ``end`` s (outputs up to it)
    and with the error-controlled steps at ``tolerance`` K."""
    if end == END and tolerance is None:
        return SCENE
    text = SCENE.read_text()
    edits = {f"end = {END}": f"end = {end!r}",
             "times = [500.0, 1000.0, 2000.0, 5000.0]":
                 f"times = {[t for t in (500.0, 1000.0, 2000.0) if t < end] + [end]}"}
    if tolerance is not None:
        edits['scheme = "euler"'] = f'scheme = "euler"\ntolerance = {tolerance!r}'
    for old, new in edits.items():
        if text.count(old) != 1:
            raise RuntimeError(f"{SCENE}: expected one {old!r} to edit")
        text = text.replace(old, new)
    path = folder / f"baseline_{end:g}_{tolerance or 0:g}.toml"
    path.write_text(text)
    return path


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
    foam("blockMesh", case)
    return case


def foam(cmd: str, case: Path) -> float:
    """Wall time (s) of one OpenFOAM command on ``case``."""
    script = (f"source {FOAM} >/dev/null 2>&1; cd '{case}' && "
              f"rm -rf postProcessing [1-9]* && {cmd} > log.{cmd} 2>&1")
    t0 = time.perf_counter()
    subprocess.run(["bash", "-c", script], check=True)
    return time.perf_counter() - t0


def measure(repeats: int = 5, end: float = END, anchors: Path = ANCHORS) -> str:
    steps = int(round(end))  # dt = 1 s
    ours, step_ours, runs, runs_one = [], [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        scene = baseline_scene(Path(tmp), end)
        if FOAM.exists():
            stock = openfoam_case(anchors, Path(tmp), "stock", "--tol", "1e-6", "--end-time",
                                  f"{end:g}", "--write-interval", str(steps))
            one = openfoam_case(anchors, Path(tmp), "one", "--tol", "1e-6",
                                "--end-time", "1", "--write-interval", "1")
        for _ in range(repeats):
            wall, result = time_grainheat(scene)
            ours.append(wall)
            step_ours.append(result["solver"]["time_per_step_s"])
            if FOAM.exists():
                runs.append(foam("laplacianFoam", stock))
                runs_one.append(foam("laplacianFoam", one))
    med = statistics.median
    rows = ["| code | whole process (median) | per step |", "|---|---|---|",
            f"| grainheat `fvm run` (implicit Euler, LAPACK banded Cholesky) | {med(ours):.2f} s"
            f" | {med(step_ours) * 1e6:.0f} µs |"]
    if runs:
        per_step = (med(runs) - med(runs_one)) / max(steps - 1, 1)
        rows.append(f"| OpenFOAM v1912 laplacianFoam (PCG 1e-6) | {med(runs):.2f} s | "
                    f"{per_step * 1e6:.0f} µs |")
        rows.append(f"\n**grainheat / laplacianFoam: whole process {med(ours) / med(runs):.2f}×, "
                    f"per step {med(step_ours) / per_step:.2f}×** (medians of {repeats} "
                    "alternating runs; < 1 means grainheat is faster)")
    else:
        rows.append("\nOpenFOAM (laplacianFoam) is not installed here: grainheat's side only.")
    return "\n".join(rows)


if __name__ == "__main__":
    from suite import script_main

    script_main("fvm-baseline")
