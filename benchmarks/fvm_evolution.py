"""The evolving-microstructure scene (clients/scenes/compaction.toml) through the real
service: the cost of one online update (query + re-assembly + re-factorization) on 80 × 16
and 800 × 160 cells, updates every 10 s of simulated time, tolerance 0 and 0.002.

    python benchmarks/suite.py fvm-evolution --write

The 800 × 160 runs are cut to 200 s (20 updates) to bound the benchmark; the 80 × 16 runs go
the full 5000 s (500 updates).
"""
from __future__ import annotations

import time
import tomllib
from pathlib import Path

from grainheat.clients.fvm.scene import Scene
from grainheat.clients.fvm.simulation import run_scene
from grainheat.services.inference.launch import start_service, stop_service
from grainheat.services.inference.registry import default_model_path

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "clients" / "scenes"
CASES = (((80, 16), 5000.0), ((800, 160), 200.0))  # (grid, simulated s)
TOLERANCES = (0.0, 0.002)


def scene(nx: int, ny: int, end: float, tolerance: float, url: str) -> Scene:
    data = tomllib.loads((SCENES / "compaction.toml").read_text())
    data["conductivity"]["url"] = url
    data["grid"] = {"nx": nx, "ny": ny}
    data["time"]["end"] = end
    data["output"]["times"] = [end]
    data["evolution"]["tolerance"] = tolerance
    return Scene.model_validate(data)


def measure(cases: tuple[tuple[tuple[int, int], float], ...] = CASES,
            tolerances: tuple[float, ...] = TOLERANCES) -> str:
    proc, url = start_service(default_model_path())
    lines = ["Through `grainheat serve` on loopback (HTTP, JSON or binary by batch size); "
             "fixed implicit Euler, dt = 1 s; per update after the start, means in ms "
             "(the largest in brackets).", "",
             "| grid | simulated | tolerance | updates | with cells sent | cells sent | "
             "query | assembly | factorization | overhead | run (s) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    try:
        for (nx, ny), end in cases:
            for tolerance in tolerances:
                t0 = time.perf_counter()
                result = run_scene(scene(nx, ny, end, tolerance, url), SCENES)
                seconds = time.perf_counter() - t0
                c = result["coupling"]["online_updates"]
                lines.append(
                    f"| {nx} × {ny} | {end:g} s | {tolerance:g} | {c['count']} | "
                    f"{c['with_cells_sent']} | {c['cells_sent_mean']:.0f} | "
                    f"{1e3 * c['query_s_mean']:.2f} | {1e3 * c['assembly_s_mean']:.2f} | "
                    f"{1e3 * c['factorization_s_mean']:.2f} | "
                    f"{1e3 * c['overhead_s_mean']:.2f} ({1e3 * c['overhead_s_max']:.1f}) | "
                    f"{seconds:.2f} |")
    finally:
        stop_service(proc)
    lines += ["", "Per update *that sends cells* the overhead is the mean × updates / "
              "updates with cells sent."]
    return "\n".join(lines)


if __name__ == "__main__":
    from suite import script_main

    script_main("fvm-evolution")
