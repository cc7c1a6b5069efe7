"""DEM benchmark subcommands: ``grainheat bench dem`` and ``grainheat bench heat``."""
from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> argparse._SubParsersAction:
    """Add the bench subcommands; returns the ``bench`` group for other components."""
    from grainheat.clients.cli import add_json_flag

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
    return bench


def cmd_bench_dem(args: argparse.Namespace) -> dict:
    import numpy as np

    from .bench import run_dem_benchmark

    packing = np.loadtxt(args.packing) if args.packing else None
    return run_dem_benchmark(steps=args.steps, packing=packing)


def cmd_bench_heat(args: argparse.Namespace) -> dict:
    from .bench import run_heat_benchmark

    return run_heat_benchmark(n=args.particles, t_end=args.t_end, dt=args.dt,
                              explicit_window=args.explicit_window)
