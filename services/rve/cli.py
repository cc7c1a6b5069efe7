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
                   help="folder for rve.h5 (final packing and contacts), rve.png (Fig. 4) and "
                        "rve_particles.vtu (the disks as VTK particles for ParaView)")
    add_json_flag(p)
    p.set_defaults(func=cmd_rve, human=rve_text)


def cmd_rve(args: argparse.Namespace) -> dict:
    from grainheat.services.cli_common import check_limit, check_out_folder

    check_limit(args.particles, args.max_particles, "--particles", "--max-particles")
    if args.max_steps < 1:
        raise ValueError(f"--max-steps: need >= 1, got {args.max_steps}")
    check_out_folder(args.out)
    result = run_with_bar(args)
    summary = result.summary()
    k = result.spec.material.conductivity
    summary["material_conductivity_w_per_m_k"] = k
    summary["conductivity_w_per_m_k"] = {c: k * v for c, v in
                                         summary["conductivity_dimensionless"].items()}
    if args.out is not None:
        summary["files"] = write_files(result, args.out)
    return summary


def rve_text(r: dict) -> str:
    """The human summary of ``grainheat rve``: what was asked, what came out (η, F, K̃ and
    K in a small table), the counts, steps and times (every figure: ``--json``)."""
    fab, kt, kw, c = r["fabric"], r["conductivity_dimensionless"], r["conductivity_w_per_m_k"], \
        r["counts"]
    steps, t = r["steps"], r["wall_time_s"]
    lines = [f"RVE of {r['particles']} disks, seed {r['seed']}, wall speed ratio {r['ratio']:g}: "
             f"porosity {r['porosity']:.4f} in the hull (target {r['target_porosity']:g}, "
             f"{r['porosity_at_stop']:.4f} at the stop), f = {r['f']:+.4f}",
             "         fabric F    K̃ = K/k    K (W/(m·K))",
             *(f"  {name:<3}  {fab[name]:+10.4f} {kt[name]:+11.4f} {kw[name]:+13.4f}"
               for name in ("xx", "yy", "xy")),
             f"k = {r['material_conductivity_w_per_m_k']:g} W/(m·K); contacts {c['contacts']} "
             f"({c['considered']} considered), internal disks {c['internal']}; hull "
             f"{r['hull_area_m2']:.4g} m²",
             f"steps: approach {steps['approach']:,}, compression {steps['compression']:,}, "
             f"relaxation {steps['relaxation']:,} (dt {r['time_step_s']:.3g} s); "
             f"{'converged' if r['converged'] else 'NOT converged'} (kinetic ratio "
             f"{r['equilibrium']['kinetic_ratio']:.2g}, unbalanced "
             f"{r['equilibrium']['unbalanced_ratio']:.2g})",
             f"time: {t['total']:.3g} s (compression {t['compression']:.3g}, relaxation "
             f"{t['relaxation']:.3g}, homogenization {t['homogenization']:.3g})"]
    if r.get("files"):
        lines.append("files: " + ", ".join(str(v) for v in r["files"].values()))
    return "\n".join(lines)


HOMOGENIZE_TABLE_ROWS = 40  # the human table lists every rectangle up to this many


def register_homogenize(sub: argparse._SubParsersAction) -> None:
    """``grainheat homogenize PACKING --grid NX NY``: any packing's sub-region maps."""
    from grainheat.services.cli_common import add_json_flag

    from .packing_flags import add_packing_flags

    p = sub.add_parser(
        "homogenize",
        help="a packing's sub-region maps: η, F, f, K (and the Love–Weber stress when the "
             "material is known) in each rectangle of an NX × NY grid over its box, by the "
             "validation scene's rules",
        description="Reads our HDF5, a LAMMPS data or dump file, a LIGGGHTS dump or a CSV "
                    "(x, y, r) packing (docs/formats.md) and homogenizes it per rectangle of "
                    "the grid, as `grainheat validate` does its 10 × 2 sub-regions.")
    p.add_argument("packing", type=Path, help="the packing file")
    p.add_argument("--grid", type=int, nargs=2, default=(10, 2), metavar=("NX", "NY"),
                   help="rectangles across and up (default: 10 2, the validation scene's)")
    p.add_argument("--out", type=Path, default=None,
                   help="folder for subregions.npz (an FVM `kind = \"file\"` microstructure "
                        "and `field` conductivity), subregions.csv and scene.toml (default: "
                        "none written)")
    add_packing_flags(p)
    add_json_flag(p)
    p.set_defaults(func=cmd_homogenize, human=homogenize_text)


def cmd_homogenize(args: argparse.Namespace) -> dict:
    from grainheat.services.cli_common import check_out_folder

    from .importers import read_packing_from_flags
    from .packing_flags import material_stated
    from .packing_maps import maps_summary, material_source, packing_maps, write_maps

    nx, ny = args.grid
    if nx < 1 or ny < 1:
        raise ValueError(f"--grid: NX and NY must be >= 1, got {nx} {ny}")
    check_out_folder(args.out)
    packing = read_packing_from_flags(args.packing, args)
    stated = material_stated(args)
    source = material_source(packing, stated)
    known = not source.startswith("the reference material")
    maps = packing_maps(packing, nx, ny, stress=known)
    summary = maps_summary(packing, maps, source)
    if args.out is not None:
        summary["files"] = write_maps(args.out, packing, maps)
    return summary


def homogenize_text(r: dict) -> str:
    """The human summary: the packing, then one line per rectangle (or, past
    HOMOGENIZE_TABLE_ROWS rectangles, the range of each quantity)."""
    p, g, m = r["packing"], r["grid"], r["material"]
    b = p["box_m"]
    lines = [f"packing: {p['particles']} disks ({p['format']}, {p['file']}), box x "
             f"{b[0]:.6g} … {b[1]:.6g} m, y {b[2]:.6g} … {b[3]:.6g} m "
             f"({p['width_m']:.6g} m × {p['height_m']:.6g} m, from {p['box_from']})",
             f"contacts: {p['contacts']} ({p['contacts_from']}); box porosity "
             f"{p['box_porosity']:.4f}; material: k = {m['conductivity']:g} W/(m·K), E = "
             f"{m['young_modulus']:.3g} Pa ({m['source']})",
             f"grid {g['nx']} × {g['ny']}: rectangles {g['rectangle_m'][0]:.4g} m × "
             f"{g['rectangle_m'][1]:.4g} m; {g['rows']}; K in W/(m·K), σ in kPa "
             "(compression > 0)"]
    stress = r["stress_pa"]
    kw = r["k_w_per_m_k"]

    def cell(row: int, col: int) -> str:
        f = r["f"][row][col]
        text = (f"{row:4d} {col:4d}  {r['porosity'][row][col]:6.4f} "
                f"{'   —   ' if f is None else f'{f:+7.4f}'} "
                f"{kw['kxx'][row][col]:8.3f} {kw['kyy'][row][col]:8.3f} "
                f"{kw['kxy'][row][col]:+8.3f} {r['contacts'][row][col]:8d}")
        if stress is not None:
            text += "".join(f" {stress[k][row][col] / 1e3:9.3g}" for k in ("sxx", "syy", "sxy"))
        return text

    if g["nx"] * g["ny"] <= HOMOGENIZE_TABLE_ROWS:
        lines.append(" row  col       η        f      Kxx      Kyy      Kxy contacts"
                     + ("       σxx       σyy       σxy" if stress is not None else ""))
        lines.extend(cell(row, col) for row in range(g["ny"]) for col in range(g["nx"]))
    else:
        lines.append(f"{g['nx'] * g['ny']} rectangles (every one: --json or --out):"
                     "   min      mean       max")
        series = {"η": r["porosity"], "f": r["f"], "Kxx": kw["kxx"], "Kyy": kw["kyy"],
                  "Kxy": kw["kxy"], "contacts": r["contacts"]}
        if stress is not None:
            series.update({f"{k} (kPa)": [[v / 1e3 for v in row] for row in stress[k]]
                           for k in ("sxx", "syy", "sxy")})
        for name, table in series.items():
            values = [v for row in table for v in row if v is not None]
            if values:
                lines.append(f"  {name:12s} {min(values):10.4g} "
                             f"{sum(values) / len(values):10.4g} {max(values):10.4g}")
    mean = r["means"]
    lines.append(f"means: η {mean['porosity']:.4f}, Kxx {mean['kxx_w_per_m_k']:.3f}, Kyy "
                 f"{mean['kyy_w_per_m_k']:.3f} W/(m·K)")
    if stress is None:
        lines.append(f"stress: {r['stress_note']}")
    lines.extend(f"warning: {w}" for w in r["warnings"])
    if "files" in r:
        lines.append("files: " + ", ".join(r["files"].values()))
    return "\n".join(lines)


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
    h.add_argument("--particles", type=int, default=13500, help="disks in the packing")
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
