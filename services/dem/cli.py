"""DEM subcommands: ``grainheat dem compress``, ``grainheat bench dem``, ``grainheat bench heat``."""
from __future__ import annotations

import argparse
import time

import numpy as np
from tqdm import tqdm

from .params import Material, RunSettings, SizeDistribution, validated


def register(sub: argparse._SubParsersAction) -> None:
    from grainheat.clients.cli import add_json_flag

    dem = sub.add_parser("dem", help="DEM engine runs").add_subparsers(
        dest="dem_command", required=True, metavar="DEM_COMMAND")
    p = dem.add_parser("compress", help="place disks at random and compress them by four walls")
    p.add_argument("--particles", type=int, default=500, help="number of disks (default 500)")
    p.add_argument("--porosity", type=float, default=0.16,
                   help="target box porosity at which the walls stop (default 0.16)")
    p.add_argument("--ratio", type=float, default=1.0,
                   help="horizontal/vertical wall speed ratio, 1 isotropic, 0 horizontal only")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--initial-porosity", type=float, default=0.6)
    p.add_argument("--relax-steps", type=int, default=20000,
                   help="steps with the walls fixed after the compression (default 20000)")
    add_json_flag(p)
    p.set_defaults(func=cmd_compress)

    bench = sub.add_parser("bench", help="benchmarks").add_subparsers(
        dest="bench_command", required=True, metavar="BENCH")
    b = bench.add_parser("dem", help="500-disk compression throughput, one core")
    b.add_argument("--steps", type=int, default=None,
                   help="steps to run (default: to box porosity 0.16, 445 815 steps)")
    b.add_argument("--packing", default=None,
                   help="x y r CSV (m) to use instead of the generated layout, e.g. the "
                        "anchor's packing.csv")
    add_json_flag(b)
    b.set_defaults(func=cmd_bench_dem)
    h = bench.add_parser("heat", help="frozen-network heat on a 13 500-disk packing")
    h.add_argument("--particles", type=int, default=13500)
    h.add_argument("--t-end", type=float, default=5000.0, help="heating time, s")
    h.add_argument("--dt", type=float, default=2.0,
                   help="frozen-network BDF2 step, s (default 2; BENCHMARKS.md has error vs dt)")
    h.add_argument("--explicit-window", type=float, default=100.0,
                   help="seconds also integrated explicitly to compare (default 100)")
    add_json_flag(h)
    h.set_defaults(func=cmd_bench_heat)


def cmd_compress(args: argparse.Namespace) -> dict:
    from .compression import compression_scene, steps_to_box_porosity

    material, sizes = Material(), SizeDistribution()
    settings = validated(RunSettings)
    if not 0.0 < args.porosity < args.initial_porosity < 1.0:
        raise ValueError(f"need 0 < --porosity ({args.porosity}) < --initial-porosity "
                         f"({args.initial_porosity}) < 1")
    t0 = time.perf_counter()
    sim = compression_scene(n=args.particles, initial_porosity=args.initial_porosity,
                            seed=args.seed, ratio=args.ratio, material=material, sizes=sizes,
                            settings=settings)
    n_compress = steps_to_box_porosity(sim, args.porosity)
    with tqdm(total=n_compress + args.relax_steps, desc="compress", unit="step",
              unit_scale=True, leave=False) as bar:
        sim.run(n_compress, progress=bar.update)
        sim.walls.velocity[:] = 0.0
        bar.set_description("relax")
        sim.run(args.relax_steps, progress=bar.update)
    pairs, _ = sim.contacts()
    x, r = sim.particles.position, sim.particles.radius
    d = np.hypot(*(x[pairs[:, 1]] - x[pairs[:, 0]]).T)
    overlap = (r[pairs[:, 0]] + r[pairs[:, 1]] - d) / np.minimum(r[pairs[:, 0]], r[pairs[:, 1]])
    w = sim.walls.position
    lengths = np.array([w[3] - w[2], w[3] - w[2], w[1] - w[0], w[1] - w[0]])
    energy = sim.energy()
    return {
        "particles": sim.particles.n,
        "seed": args.seed,
        "ratio": args.ratio,
        "target_box_porosity": args.porosity,
        "box_porosity": sim.box_porosity(),
        "box_size_m": [float(w[1] - w[0]), float(w[3] - w[2])],
        "contacts": int(len(pairs)),
        "coordination_number": 2.0 * len(pairs) / sim.particles.n,
        "max_overlap_fraction": float(overlap.max()) if len(pairs) else 0.0,
        "mean_overlap_fraction": float(overlap.mean()) if len(pairs) else 0.0,
        "wall_stress_pa": dict(zip(("x_lo", "x_hi", "y_lo", "y_hi"),
                                   (sim.wall_load / lengths).tolist())),
        "kinetic_energy_j": energy["kinetic"] + energy["rotational"],
        "time_step_s": sim.dt,
        "steps": sim.steps,
        "simulated_time_s": sim.time,
        "wall_time_s": time.perf_counter() - t0,
    }


def cmd_bench_dem(args: argparse.Namespace) -> dict:
    from .bench import run_dem_benchmark

    packing = np.loadtxt(args.packing) if args.packing else None
    return run_dem_benchmark(steps=args.steps, packing=packing)


def cmd_bench_heat(args: argparse.Namespace) -> dict:
    from .bench import run_heat_benchmark

    return run_heat_benchmark(n=args.particles, t_end=args.t_end, dt=args.dt,
                              explicit_window=args.explicit_window)
