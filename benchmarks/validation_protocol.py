"""Validation packing: do the sub-region maps depend on the wall speed after the fast approach?

Full-size reference packings (13 500 disks) for seeds × slow-phase wall speeds (0.02 m/s, the
shipped protocol; 0.005 m/s, SPEC.md §3's speed, the mean radius per second), their 10 × 2
sub-region maps (η, f, Kxx, Kyy), and the RMS differences between maps: same seed, other speed
(the protocol's effect) against same speed, other seed (the seed-to-seed scatter); and the
validation scene's errors on each packing. Packings are kept in ``--dir`` and reused.

    python benchmarks/validation_protocol.py --write     # about 12 min on one core
"""
from __future__ import annotations

import argparse
import itertools
import time
from pathlib import Path

import numpy as np
from _tables import replace_section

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
SPEEDS = (0.02, 0.005)
QUANTITIES = ("η", "f", "Kxx (W/(m·K))", "Kyy (W/(m·K))")


def maps_of(packing) -> np.ndarray:
    m = homogenize_subregions(packing.position, packing.radius, packing.pairs,
                              packing.spec.box, 2, 10)
    k = packing.spec.material.conductivity
    return np.stack([m.porosity, m.scalar_fabric, k * m.conductivity[..., 0],
                     k * m.conductivity[..., 1]])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dir", type=Path, default=ROOT / "out" / "validation_protocol")
    parser.add_argument("--write", action="store_true")
    args = parser.parse_args()
    args.dir.mkdir(parents=True, exist_ok=True)
    runs, times, paths = {}, {}, {}
    for seed, speed in itertools.product(SEEDS, SPEEDS):
        if seed == 3 and speed != SPEEDS[0]:
            continue  # a third seed at the shipped speed only: a second scatter estimate
        path = args.dir / f"packing_seed{seed}_v{speed:g}.h5"
        if not path.exists():
            t0 = time.perf_counter()
            save_packing(make_packing(PackingSpec(seed=seed, wall_speed=speed)), path)
            print(f"seed {seed} speed {speed}: {time.perf_counter() - t0:.0f} s", flush=True)
        packing = load_packing(path)
        paths[seed, speed] = path
        runs[seed, speed] = maps_of(packing)
        times[seed, speed] = packing.provenance["wall_time_s"]["total"]

    def rms(a, b):
        return np.sqrt(np.mean((a - b) ** 2, axis=(1, 2)))

    protocol = [rms(runs[s, SPEEDS[0]], runs[s, SPEEDS[1]]) for s in SEEDS if (s, SPEEDS[1])
                in runs]
    scatter = [rms(runs[a, v], runs[b, v]) for v in SPEEDS for a, b in
               itertools.combinations(SEEDS, 2) if (a, v) in runs and (b, v) in runs]
    lines = ["Full-size packings (13 500 disks, the shipped protocol but for the slow-phase "
             "wall speed); RMS over the 20 sub-regions of the difference between two maps.",
             "", "| pair of packings | " + " | ".join(QUANTITIES) + " |",
             "|---|" + "---|" * len(QUANTITIES)]
    for label, rows in (("same seed, 0.02 vs 0.005 m/s (protocol)", protocol),
                        ("same speed, two seeds (scatter)", scatter)):
        for row in rows:
            lines.append(f"| {label} | " + " | ".join(f"{v:.4f}" for v in row) + " |")
    mean_p, mean_s = np.mean(protocol, axis=0), np.mean(scatter, axis=0)
    lines.append("| **mean, protocol** | " + " | ".join(f"**{v:.4f}**" for v in mean_p) + " |")
    lines.append("| **mean, scatter** | " + " | ".join(f"**{v:.4f}**" for v in mean_s) + " |")
    lines += ["", "Wall time to make each packing (s, one core): " + ", ".join(
        f"seed {s} at {v:g} m/s: {t:.0f}" for (s, v), t in times.items()) + "."]
    lines += ["", "The validation scene on each packing (`run_validation`, the shipped model): "
              "max over time of |T_FVM − T_DEM| / 100 K, %, and the DEM's temperatures at "
              "1000 s.", "",
              "| packing | without ML: A | B | mean | with ML: A | B | mean | "
              "DEM mean at 1000 s (K) | DEM A at 1000 s (K) |", "|---|" + "---|" * 8]
    for (seed, speed), path in paths.items():
        r = run_validation(load_packing(path), default_model_path(),
                           ValidationSettings(coupled_steps=10))
        e = r["errors_percent"]
        lines.append(f"| seed {seed}, {speed:g} m/s | " + " | ".join(
            f"{e[run][k]:.2f}" for run in ("without_ml", "with_ml") for k in ("A", "B", "mean"))
            + f" | {r['dem']['mean_temperature_k']['1000']:.2f} | "
              f"{r['dem']['probes_k']['A']['1000']:.2f} |")
    body = "\n".join(lines)
    print(body)
    if args.write:
        replace_section(ROOT / "BENCHMARKS.md", "validation-protocol", body)


if __name__ == "__main__":
    main()
