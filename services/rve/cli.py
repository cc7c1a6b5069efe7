"""``grainheat rve`` (one RVE), ``bench dem`` and ``bench heat``."""
from __future__ import annotations

import argparse
from pathlib import Path

from grainheat.services.contracts.limits import MAX_PARTICLES, MAX_RVE_STEPS

from .runner import run_with_bar, write_files


def register(sub: argparse._SubParsersAction) -> None:
    from grainheat.services.cli_common import add_json_flag

    p = sub.add_parser("rve", help="make one RVE: place, compress to a hull porosity, relax, "
                                   "homogenize (η, F, f, K̃)")
    p.add_argument("--particles", type=int, default=500, help="number of disks (default 500)")
    p.add_argument("--max-particles", type=int, default=MAX_PARTICLES,
                   help=f"refuse more disks than this (default {MAX_PARTICLES})")
    p.add_argument("--porosity", type=float, default=0.13,
                   help="target porosity in the hull of the considered contacts (default 0.13)")
    p.add_argument("--ratio", type=float, default=1.0,
                   help="horizontal/vertical wall speed ratio: 1 isotropic, 0 horizontal only")
    p.add_argument("--seed", type=int, default=1, help="seed of the radii and the layout, "
                                                       "0 … 2⁶³ − 1 (default 1)")
    p.add_argument("--max-steps", type=int, default=MAX_RVE_STEPS,
                   help=f"step budget: refuse an RVE whose estimated DEM steps (approach, "
                        f"compression, relaxation cap) exceed this, before any work, and stop "
                        f"one that goes past it (default {MAX_RVE_STEPS:,})")
    p.add_argument("--out", type=Path, default=None,
                   help="folder for rve.h5 (final packing and contacts) and rve.png (Fig. 4)")
    add_json_flag(p)
    p.set_defaults(func=cmd_rve)


def cmd_rve(args: argparse.Namespace) -> dict:
    from grainheat.services.cli_common import check_limit, check_out_folder

    check_limit(args.particles, args.max_particles, "--particles", "--max-particles")
    if args.max_steps < 1:
        raise ValueError(f"--max-steps: need >= 1, got {args.max_steps}")
    check_out_folder(args.out)
    result = run_with_bar(args)
    summary = result.summary()
    if args.out is not None:
        summary["files"] = write_files(result, args.out)
    return summary


def register_bench(bench: argparse._SubParsersAction) -> None:
    """``grainheat bench dem`` and ``grainheat bench heat`` (the engine on RVE scenes)."""
    from grainheat.services.cli_common import add_json_flag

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
    h.add_argument("--max-particles", type=int, default=MAX_PARTICLES,
                   help=f"refuse more disks than this (default {MAX_PARTICLES})")
    h.add_argument("--t-end", type=float, default=5000.0, help="heating time, s")
    h.add_argument("--dt", type=float, default=2.0,
                   help="frozen-network BDF2 step, s (default 2; BENCHMARKS.md has error vs dt)")
    h.add_argument("--explicit-window", type=float, default=100.0,
                   help="seconds also integrated explicitly to compare (default 100)")
    add_json_flag(h)
    h.set_defaults(func=cmd_bench_heat)


def cmd_bench_dem(args: argparse.Namespace) -> dict:
    import numpy as np

    from .bench import run_dem_benchmark

    if args.steps is not None and args.steps < 1:
        raise ValueError(f"--steps: need >= 1, got {args.steps}")
    packing = None
    if args.packing:
        try:
            packing = np.loadtxt(args.packing, ndmin=2)
        except (OSError, ValueError) as err:
            raise ValueError(f"--packing: cannot read {args.packing} as x y r columns "
                             f"({err})") from None
        if packing.shape[1] != 3 or not np.all(np.isfinite(packing)) \
                or np.any(packing[:, 2] <= 0):
            raise ValueError(f"--packing: {args.packing} must hold rows of x y r (m), r > 0")
    return run_dem_benchmark(steps=args.steps, packing=packing)


def cmd_bench_heat(args: argparse.Namespace) -> dict:
    from grainheat.services.cli_common import check_limit

    from .bench import run_heat_benchmark

    if args.particles < 10:
        raise ValueError(f"--particles: need >= 10, got {args.particles}")
    check_limit(args.particles, args.max_particles, "--particles", "--max-particles")
    if not (0 < args.explicit_window <= args.t_end):
        raise ValueError(f"--explicit-window: need 0 < window <= --t-end ({args.t_end:g} s), "
                         f"got {args.explicit_window:g}")
    return run_heat_benchmark(n=args.particles, t_end=args.t_end, dt=args.dt,
                              explicit_window=args.explicit_window)
