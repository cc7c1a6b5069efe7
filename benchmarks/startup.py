"""Process start-up: the whole wall time of short ``grainheat`` commands, and the import floor
of the numerical stack under them (numpy, scipy.sparse, scipy.linalg, pydantic), ``runs``
times each, one after the other.

    python benchmarks/suite.py startup --write
"""
from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fvm_baseline import END, baseline_scene

FLOOR = "import numpy, scipy.sparse, scipy.linalg, pydantic"


def _grainheat() -> list[str]:
    """The console script beside this interpreter (what a user runs), else ``-m``."""
    script = Path(sys.executable).with_name("grainheat")
    return [str(script)] if script.exists() else [sys.executable, "-m",
                                                  "grainheat.clients.cli"]


def _wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    return time.perf_counter() - t0


def measure(runs: int = 4, end: float = END) -> str:
    """``runs`` of each command; the FVM scene cut to ``end`` s."""
    with tempfile.TemporaryDirectory() as tmp:
        scene = baseline_scene(Path(tmp), end)
        fvm = ("`grainheat fvm run clients/scenes/baseline_isotropic.toml --json` (5000 steps)"
               if end == END else f"`grainheat fvm run` on the baseline cut to {end:g} s "
               f"({int(end)} steps)")
        commands = [
            (f"`python -c \"{FLOOR}\"` (the import floor)", [sys.executable, "-c", FLOOR]),
            ("`grainheat --help`", [*_grainheat(), "--help"]),
            (fvm, [*_grainheat(), "fvm", "run", str(scene), "--json"])]
        walls = {label: [_wall(cmd) for _ in range(runs)] for label, cmd in commands}
    lines = ["| command | runs | fastest – slowest (s) | median (s) |", "|---|---|---|---|"]
    lines += [f"| {label} | {len(w)} | {min(w):.2f} – {max(w):.2f} | "
              f"{statistics.median(w):.2f} |" for label, w in walls.items()]
    return "\n".join(lines)


if __name__ == "__main__":
    from suite import script_main

    script_main("startup")
