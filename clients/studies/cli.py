"""``grainheat study representativeness`` and ``grainheat bench pareto``: the studies across
the pipeline."""
from __future__ import annotations

import argparse
import time
from pathlib import Path

from grainheat.services.cli_common import add_json_flag
from grainheat.services.contracts.limits import MAX_PARTICLES


def register(sub: argparse._SubParsersAction) -> None:
    study = sub.add_parser("study", help="parameter studies").add_subparsers(
        dest="study_command", required=True, metavar="STUDY")
    s = study.add_parser("representativeness",
                         help="volumetric K and rose diagrams versus particles per RVE")
    s.add_argument("--particles", type=int, nargs="+",
                   default=[100, 200, 300, 500, 750, 1000, 1500],
                   help="the RVE sizes N, disks per RVE")
    s.add_argument("--max-particles", type=int, default=MAX_PARTICLES,
                   help=f"refuse more disks than this (default {MAX_PARTICLES})")
    s.add_argument("--seeds", type=int, default=10, help="seeds per N (default 10)")
    s.add_argument("--porosity", type=float, default=0.13,
                   help="the target porosity of every RVE (method §3: 13 %%)")
    s.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    s.add_argument("--out", type=Path, default=Path("docs/figures"),
                   help="folder for representativeness.{json,md} and the figures")
    add_json_flag(s)
    s.set_defaults(func=cmd_representativeness)
    d = study.add_parser("descriptors",
                         help="which inputs the surrogate needs: (η, f) against the stress "
                              "descriptors, by test R² and by the validation scene's errors")
    d.add_argument("--db", type=Path, default=None,
                   help="the RVE database (default: the shipped one)")
    d.add_argument("--packing", type=Path, nargs="+", default=None,
                   help="packings to run the scene on (default: the shipped one)")
    d.add_argument("--seed", type=int, default=0, help="seed of the split and the fits")
    d.add_argument("--epochs", type=int, default=5000, help="most epochs per fit")
    d.add_argument("--out", type=Path, default=None,
                   help="folder for descriptors.md and descriptors.json (default: none)")
    add_json_flag(d)
    d.set_defaults(func=cmd_descriptors)


def cmd_representativeness(args: argparse.Namespace) -> dict:
    from grainheat.services.cli_common import check_limit, check_out_folder
    from grainheat.services.rve.protocol import ProtocolSettings
    from grainheat.services.rve.runner import make_spec

    from .representativeness import representativeness

    if any(n < 10 for n in args.particles) or args.seeds < 1:
        raise ValueError("need every --particles >= 10 and --seeds >= 1")
    check_limit(max(args.particles), args.max_particles, "--particles", "--max-particles")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers: need >= 1, got {args.workers}")
    check_out_folder(args.out)
    make_spec(particles=min(args.particles), porosity=args.porosity)  # names a bad field
    return representativeness(args.particles, args.seeds, args.porosity, args.out,
                              workers=args.workers, settings=ProtocolSettings())


def cmd_descriptors(args: argparse.Namespace) -> dict:
    import sys

    from grainheat.db.store import default_db_path, default_packing_path
    from grainheat.services.rve.packing import command_line

    from .descriptors import run_descriptor_study, write

    if args.epochs < 1:
        raise ValueError(f"--epochs: need >= 1, got {args.epochs}")
    packings = args.packing or [default_packing_path()]
    for path in packings:
        if not Path(path).is_file():
            raise ValueError(f"--packing: no file at {path}")
    result = run_descriptor_study(args.db or default_db_path(), packings, seed=args.seed,
                                  epochs=args.epochs,
                                  progress=lambda m: print(m, file=sys.stderr, flush=True))
    if args.out is not None:
        result["files"] = write(result, args.out, command_line())
    return result


def register_bench(bench: argparse._SubParsersAction) -> None:
    b = bench.add_parser("pareto", help="run time against error on the validation scene: FVM "
                                        "settings, surrogates, RVE size and protocol, the DEM "
                                        "reference's steps (the fronts)")
    b.add_argument("--quick", action="store_true",
                   help="the FVM at three settings, the four K sources at one, the DEM "
                        "reference over 100 s, no RVE campaigns (about 30 s; the full run "
                        "takes about 15 min)")
    add_json_flag(b)
    b.set_defaults(func=cmd_bench_pareto, human=pareto_text)


def cmd_bench_pareto(args: argparse.Namespace) -> dict:
    import sys

    from .pareto import run_pareto

    t0 = time.perf_counter()
    return run_pareto(quick=args.quick, progress=lambda label: print(
        f"[{time.perf_counter() - t0:6.1f} s] {label}", file=sys.stderr, flush=True))


def pareto_text(result: dict) -> str:
    lines = ["stage      setting                                    K          A %    B %  "
             "mean %  online s  total s  front"]
    front = {(p["stage"], p["setting"], p["k_source"]) for p in result["front"]}
    for p in sorted(result["points"], key=lambda p: p["total_s"]):
        lines.append(f"{p['stage']:<10} {p['setting']:<42} {p['k_source']:<9} "
                     f"{p['error_a']:5.2f}  {p['error_b']:5.2f}  {p['error_mean']:5.2f}  "
                     f"{p['online_s']:8.3f}  {p['total_s']:7.1f}  "
                     f"{'*' if (p['stage'], p['setting'], p['k_source']) in front else ''}")
    for bound in ("1", "2"):
        for what, part in (("offline + online", result), ("online", result["online"])):
            best = part[f"cheapest_within_{bound}_percent"]
            lines.append(f"cheapest ({what}) within {bound} % at A, B and the mean: "
                         + (f"{best['setting']}, K {best['k_source']}" if best else "none"))
    dem = result["stages"]["dem"]
    lines.append(f"DEM reference against the explicit pipe model over {dem['horizon_s']:g} s:")
    for p in dem["points"]:
        lines.append(f"  {p['setting']:<32} A {p['error_a']:.4f}  B {p['error_b']:.4f}  "
                     f"mean {p['error_mean']:.4f} %  {p['online_s']:.2f} s")
    for r in result["refused"]:
        lines.append(f"refused: {r['stage']}: {r['setting']}: {r['reason']}")
    return "\n".join(lines)
