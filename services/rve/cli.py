"""``grainheat rve`` (one RVE) and ``grainheat study representativeness``."""
from __future__ import annotations

import argparse
from pathlib import Path

from .runner import run_with_bar, write_files


def register(sub: argparse._SubParsersAction) -> None:
    from grainheat.services.cli_common import add_json_flag

    p = sub.add_parser("rve", help="make one RVE: place, compress to a hull porosity, relax, "
                                   "homogenize (η, F, f, K̃)")
    p.add_argument("--particles", type=int, default=500, help="number of disks (default 500)")
    p.add_argument("--porosity", type=float, default=0.13,
                   help="target porosity in the hull of the considered contacts (default 0.13)")
    p.add_argument("--ratio", type=float, default=1.0,
                   help="horizontal/vertical wall speed ratio: 1 isotropic, 0 horizontal only")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--out", type=Path, default=None,
                   help="folder for rve.h5 (final packing and contacts) and rve.png (Fig. 4)")
    add_json_flag(p)
    p.set_defaults(func=cmd_rve)

    study = sub.add_parser("study", help="parameter studies").add_subparsers(
        dest="study_command", required=True, metavar="STUDY")
    s = study.add_parser("representativeness",
                         help="volumetric K and rose diagrams versus particles per RVE")
    s.add_argument("--particles", type=int, nargs="+",
                   default=[100, 200, 300, 500, 750, 1000, 1500])
    s.add_argument("--seeds", type=int, default=10, help="seeds per N (default 10)")
    s.add_argument("--porosity", type=float, default=0.13)
    s.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    s.add_argument("--out", type=Path, default=Path("docs/figures"),
                   help="folder for representativeness.{json,md} and the figures")
    add_json_flag(s)
    s.set_defaults(func=cmd_representativeness)


def cmd_rve(args: argparse.Namespace) -> dict:
    result = run_with_bar(args)
    summary = result.summary()
    if args.out is not None:
        summary["files"] = write_files(result, args.out)
    return summary


def cmd_representativeness(args: argparse.Namespace) -> dict:
    from .protocol import ProtocolSettings
    from .study import representativeness

    if any(n < 10 for n in args.particles) or args.seeds < 1:
        raise ValueError("need every --particles >= 10 and --seeds >= 1")
    return representativeness(args.particles, args.seeds, args.porosity, args.out,
                              workers=args.workers, settings=ProtocolSettings())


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

    packing = np.loadtxt(args.packing) if args.packing else None
    return run_dem_benchmark(steps=args.steps, packing=packing)


def cmd_bench_heat(args: argparse.Namespace) -> dict:
    from .bench import run_heat_benchmark

    return run_heat_benchmark(n=args.particles, t_end=args.t_end, dt=args.dt,
                              explicit_window=args.explicit_window)
