"""The representativeness study of docs/method.md §3: volumetric conductivity and contact-normal
roses versus the number of particles per RVE, over seeds, isotropic compression.

Jobs run on local processes (one thread each, all cores), largest first; the coordinator
collects the summaries and writes the table, the JSON and the figures.
"""
from __future__ import annotations

import json
import os
import time
from concurrent.futures import as_completed
from pathlib import Path

import numpy as np
from tqdm import tqdm

from grainheat.services.executor import make_executor
from grainheat.services.rve.figures import plot_representativeness, plot_roses, rose_histogram
from grainheat.services.rve.protocol import ProtocolSettings, RveSpec, run_rve

ROSE_BINS = 18
ROSE_PARTICLES = (100, 300, 500, 1000, 1500)


def _job(spec_json: str) -> dict:
    """Run one RVE; return its summary and rose counts (all, considered)."""
    spec = RveSpec.model_validate_json(spec_json)
    result = run_rve(spec)
    geometry = result.contact_geometry()
    _, all_counts = rose_histogram(geometry["normals"], ROSE_BINS)
    _, considered = rose_histogram(geometry["normals"][geometry["considered"]], ROSE_BINS)
    summary = result.summary()
    summary["rose_all"] = all_counts.tolist()
    summary["rose_considered"] = considered.tolist()
    return summary


def representativeness(particles: list[int], seeds: int, porosity: float, out: Path,
                       workers: int | None = None,
                       settings: ProtocolSettings | None = None) -> dict:
    """Run N × seeds RVEs and write ``representativeness.{json,md}`` and the figures in ``out``."""
    settings = settings or ProtocolSettings()
    specs = [RveSpec(particles=n, porosity=porosity, ratio=1.0, seed=seed, protocol=settings)
             for n in sorted(particles, reverse=True) for seed in range(1, seeds + 1)]
    workers = workers or os.cpu_count() or 1
    t0 = time.perf_counter()
    runs: list[dict] = []
    failures: list[dict] = []
    with make_executor(workers) as (pool, _):
        futures = {pool.submit(_job, s.model_dump_json()): s for s in specs}
        with tqdm(total=len(futures), desc="representativeness", unit="rve") as bar:
            for future in as_completed(futures):
                spec = futures[future]
                try:
                    runs.append(future.result())
                except Exception as err:  # noqa: BLE001 - recorded, the study goes on
                    failures.append({"particles": spec.particles, "seed": spec.seed,
                                     "error": f"{type(err).__name__}: {err}"})
                bar.set_postfix(failed=len(failures))
                bar.update()
    wall = time.perf_counter() - t0
    k = RveSpec().material.conductivity
    table = []
    for n in sorted(particles):
        rows = [r for r in runs if r["particles"] == n]
        if not rows:
            continue
        vol = np.array([k * 0.5 * (r["conductivity_dimensionless"]["xx"]
                                   + r["conductivity_dimensionless"]["yy"]) for r in rows])
        table.append({
            "particles": n, "seeds": len(rows), "target_porosity": porosity,
            "mean_k": float(vol.mean()), "std_k": float(vol.std(ddof=1)) if len(vol) > 1 else 0.0,
            "relative_std": float(vol.std(ddof=1) / vol.mean()) if len(vol) > 1 else 0.0,
            "mean_porosity": float(np.mean([r["porosity"] for r in rows])),
            "mean_abs_f": float(np.mean([abs(r["f"]) for r in rows])),
            "converged": sum(r["converged"] for r in rows),
            "mean_wall_time_s": float(np.mean([r["wall_time_s"]["total"] for r in rows])),
        })
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = {"json": str(out / "representativeness.json"),
             "table": str(out / "representativeness.md")}
    if table:
        files["figure_k"] = str(plot_representativeness(table, out / "representativeness_k.png"))
        columns = []
        for n in ROSE_PARTICLES:
            rows = [r for r in runs if r["particles"] == n]
            if rows:
                columns.append((f"N = {n}", np.sum([r["rose_all"] for r in rows], axis=0),
                                np.sum([r["rose_considered"] for r in rows], axis=0)))
        if columns:
            files["figure_roses"] = str(plot_roses(columns, out / "representativeness_roses.png"))
    command = (f"grainheat study representativeness --particles {' '.join(map(str, particles))}"
               f" --seeds {seeds} --porosity {porosity}")
    result = {"command": command, "table": table, "failures": failures,
              "wall_time_s": wall, "workers": workers, "files": files}
    Path(files["json"]).write_text(json.dumps({**result, "runs": runs}, indent=1))
    Path(files["table"]).write_text(_markdown(table, command, wall, workers))
    return result


def _markdown(table: list[dict], command: str, wall: float, workers: int) -> str:
    lines = [f"Made by `{command}` ({wall:.0f} s on {workers} processes).", "",
             "| N | seeds | mean K (W/(m·K)) | std K | relative std | mean η | mean abs f |"
             " converged | wall time per RVE (s, one of the processes) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in table:
        lines.append(f"| {r['particles']} | {r['seeds']} | {r['mean_k']:.3f} | {r['std_k']:.3f} | "
                     f"{r['relative_std']:.2%} | {r['mean_porosity']:.4f} | "
                     f"{r['mean_abs_f']:.3f} | {r['converged']}/{r['seeds']} | "
                     f"{r['mean_wall_time_s']:.2f} |")
    return "\n".join(lines) + "\n"
