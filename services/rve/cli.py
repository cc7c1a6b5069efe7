"""``grainheat rve``: make one RVE by wall compression and print what it measured."""
from __future__ import annotations

import argparse
import time

import numpy as np
from tqdm import tqdm

from ..dem.params import Material, RunSettings, SizeDistribution
from .compression import compression_scene, steps_to_box_porosity
from .homogenize import homogenize


def register(sub: argparse._SubParsersAction) -> None:
    from grainheat.clients.cli import add_json_flag

    p = sub.add_parser("rve", help="place disks at random, compress them by four walls, "
                                   "relax and homogenize (η, F, f, K̃)")
    p.add_argument("--particles", type=int, default=500, help="number of disks (default 500)")
    p.add_argument("--porosity", type=float, default=0.16,
                   help="box porosity at which the walls stop (default 0.16)")
    p.add_argument("--ratio", type=float, default=1.0,
                   help="horizontal/vertical wall speed ratio, 1 isotropic, 0 horizontal only")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--initial-porosity", type=float, default=0.6)
    p.add_argument("--relax-steps", type=int, default=20000,
                   help="steps with the walls fixed after the compression (default 20000)")
    add_json_flag(p)
    p.set_defaults(func=cmd_rve)


def cmd_rve(args: argparse.Namespace) -> dict:
    if not 0.0 < args.porosity < args.initial_porosity < 1.0:
        raise ValueError(f"need 0 < --porosity ({args.porosity}) < --initial-porosity "
                         f"({args.initial_porosity}) < 1")
    if args.particles < 3 or args.relax_steps < 0:
        raise ValueError("need --particles >= 3 and --relax-steps >= 0")
    t0 = time.perf_counter()
    sim = compression_scene(n=args.particles, initial_porosity=args.initial_porosity,
                            seed=args.seed, ratio=args.ratio, material=Material(),
                            sizes=SizeDistribution(), settings=RunSettings())
    n_compress = steps_to_box_porosity(sim, args.porosity)
    with tqdm(total=n_compress + args.relax_steps, desc="compress", unit="step",
              unit_scale=True, leave=False) as bar:
        sim.run(n_compress, progress=bar.update)
        t_compress = time.perf_counter() - t0
        sim.walls.velocity[:] = 0.0
        bar.set_description("relax")
        sim.run(args.relax_steps, progress=bar.update)
    pairs, _ = sim.contacts()
    x, r = sim.particles.position, sim.particles.radius
    h = homogenize(x, r, sim.walls.position, pairs)
    d = np.hypot(*(x[pairs[:, 1]] - x[pairs[:, 0]]).T)
    overlap = (r[pairs[:, 0]] + r[pairs[:, 1]] - d) / np.minimum(r[pairs[:, 0]], r[pairs[:, 1]])
    energy = sim.energy()
    return {
        "particles": sim.particles.n,
        "seed": args.seed,
        "ratio": args.ratio,
        "target_box_porosity": args.porosity,
        "box_porosity": sim.box_porosity(),
        "porosity": h.porosity,
        "fabric": {"xx": h.fabric[0, 0], "yy": h.fabric[1, 1], "xy": h.fabric[0, 1]},
        "f": h.scalar_fabric,
        "conductivity_dimensionless": {"xx": h.conductivity[0, 0], "yy": h.conductivity[1, 1],
                                       "xy": h.conductivity[0, 1]},
        "counts": h.counts,
        "hull_area_m2": h.hull_area,
        "coordination_number": 2.0 * len(pairs) / sim.particles.n,
        "max_overlap_fraction": float(overlap.max()) if len(pairs) else 0.0,
        "kinetic_energy_j": energy["kinetic"] + energy["rotational"],
        "time_step_s": sim.dt,
        "steps": sim.steps,
        "wall_time_s": {"compression": t_compress, "total": time.perf_counter() - t0},
    }
