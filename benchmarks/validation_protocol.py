"""Validation packing: do the sub-region maps depend on the wall speed after the fast approach?

Full-size reference packings (13 500 disks) for seeds × slow-phase wall speeds (0.02 m/s, the
shipped protocol; 0.005 m/s, SPEC.md §3's speed, the mean radius per second), their 10 × 2
sub-region maps (η, f, Kxx, Kyy), and the RMS differences between maps: same seed, other speed
(the protocol's effect) against same speed, other seed (the seed-to-seed scatter); and the
validation scene's errors on each packing. Packings are kept in ``directory`` and reused
(None: a temporary folder, made afresh); fewer ``particles`` shrink the box to keep the
packing density.

    python benchmarks/suite.py validation-protocol --write   # ~12 min on one core
"""
from __future__ import annotations

import itertools
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from grainheat.clients.scenes.validation.scene import ValidationSettings, run_validation
from grainheat.services.inference.registry import default_model_path
from grainheat.services.rve.packing import (
    PackingSpec,
    load_packing,
    make_packing,
    save_packing,
)
from grainheat.services.rve.subregions import homogenize_subregions

ROOT = Path(__file__).resolve().parents[1]
SEEDS = (1, 2, 3)
SPEEDS = (0.02, 0.005)  # m/s: the shipped slow-phase speed first, then the others
PACKINGS = ROOT / "out" / "validation_protocol"
QUANTITIES = ("η", "f", "Kxx (W/(m·K))", "Kyy (W/(m·K))")


def maps_of(packing) -> np.ndarray:
    m = homogenize_subregions(packing.position, packing.radius, packing.pairs,
                              packing.spec.box, 2, 10)
    k = packing.spec.material.conductivity
    return np.stack([m.porosity, m.scalar_fabric, k * m.conductivity[..., 0],
                     k * m.conductivity[..., 1]])


def measure(particles: int = 13_500, seeds: tuple[int, ...] = SEEDS,
            speeds: tuple[float, ...] = SPEEDS, directory: Path | None = PACKINGS,
            t_end: float = 5000.0, checks: bool = True) -> str:
    if directory is None:
        with tempfile.TemporaryDirectory(prefix="grainheat-validation-protocol-") as tmp:
            return measure(particles, seeds, speeds, Path(tmp), t_end, checks)
    directory.mkdir(parents=True, exist_ok=True)
    scale = math.sqrt(particles / 13_500)  # the paper's box at the same density
    base = PackingSpec()
    box = {} if particles == base.particles else {"width": base.width * scale,
                                                  "height": base.height * scale}
    runs, times, paths = {}, {}, {}
    for seed, speed in itertools.product(seeds, speeds):
        if len(seeds) > 2 and seed == seeds[-1] and speed != speeds[0]:
            continue  # the last seed at the shipped speed only: a second scatter estimate
        size = "" if particles == base.particles else f"_n{particles}"
        path = directory / f"packing{size}_seed{seed}_v{speed:g}.h5"
        if not path.exists():
            t0 = time.perf_counter()
            save_packing(make_packing(PackingSpec(particles=particles, seed=seed,
                                                  wall_speed=speed, **box)), path)
            print(f"seed {seed} speed {speed}: {time.perf_counter() - t0:.0f} s", flush=True)
        packing = load_packing(path)
        paths[seed, speed] = path
        runs[seed, speed] = maps_of(packing)
        times[seed, speed] = packing.provenance["wall_time_s"]["total"]

    def rms(a, b):
        return np.sqrt(np.mean((a - b) ** 2, axis=(1, 2)))

    slow = speeds[1:]
    protocol = [rms(runs[s, speeds[0]], runs[s, v]) for s in seeds for v in slow
                if (s, speeds[0]) in runs and (s, v) in runs]
    scatter = [rms(runs[a, v], runs[b, v]) for v in speeds for a, b in
               itertools.combinations(seeds, 2) if (a, v) in runs and (b, v) in runs]
    pair = " vs ".join(f"{v:g}" for v in speeds)
    lines = [f"Packings of {particles} disks (the shipped protocol but for the slow-phase "
             "wall speed); RMS over the 20 sub-regions of the difference between two maps.",
             "", "| pair of packings | " + " | ".join(QUANTITIES) + " |",
             "|---|" + "---|" * len(QUANTITIES)]
    for label, rows in ((f"same seed, {pair} m/s (protocol)", protocol),
                        ("same speed, two seeds (scatter)", scatter)):
        for row in rows:
            lines.append(f"| {label} | " + " | ".join(f"{v:.4f}" for v in row) + " |")
    for label, rows in (("protocol", protocol), ("scatter", scatter)):
        if rows:
            lines.append(f"| **mean, {label}** | " + " | ".join(
                f"**{v:.4f}**" for v in np.mean(rows, axis=0)) + " |")
    lines += ["", "Wall time to make each packing (s, one core): " + ", ".join(
        f"seed {s} at {v:g} m/s: {t:.0f}" for (s, v), t in times.items()) + "."]
    lines += ["", "The validation scene on each packing (`run_validation`, the shipped model): "
              "max over time of |T_FVM − T_DEM| / 100 K, %, and the DEM's temperatures at "
              "1000 s.", "",
              "| packing | without ML: A | B | mean | with ML: A | B | mean | "
              "DEM mean at 1000 s (K) | DEM A at 1000 s (K) |", "|---|" + "---|" * 8]
    settings = ValidationSettings(coupled_steps=10, t_end=t_end, checks=checks)
    for (seed, speed), path in paths.items():
        r = run_validation(load_packing(path), default_model_path(), settings).summary
        e = r["errors_percent"]
        lines.append(f"| seed {seed}, {speed:g} m/s | " + " | ".join(
            f"{e[run][k]:.2f}" for run in ("without_ml", "with_ml") for k in ("A", "B", "mean"))
            + f" | {r['dem']['mean_temperature_k']['1000']:.2f} | "
              f"{r['dem']['probes_k']['A']['1000']:.2f} |")
    return "\n".join(lines)


if __name__ == "__main__":
    from suite import script_main

    script_main("validation-protocol")
