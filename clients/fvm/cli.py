"""``grainheat fvm run SCENE.toml`` and ``grainheat bench fvm``."""
from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction, bench: argparse._SubParsersAction) -> None:
    from grainheat.services.cli_common import add_json_flag
    from grainheat.services.contracts.limits import MAX_CELLS, MAX_MEMORY_GIB, MAX_STEPS

    fvm = sub.add_parser("fvm", help="macroscale finite volumes").add_subparsers(
        dest="fvm_command", required=True, metavar="FVM_COMMAND")
    run = fvm.add_parser("run", help="run a scene file (format: docs/formats.md, Scenes)")
    run.add_argument("scene", type=Path, metavar="SCENE.toml",
                     help="the scene (TOML; docs/formats.md, Scenes; the shipped examples are "
                          "in the installed grainheat/clients/scenes/)")
    run.add_argument("--out", type=Path, default=None,
                     help="folder for series.csv, profiles.json, maps (PNG) and VTK files")
    run.add_argument("--max-cells", type=int, default=MAX_CELLS,
                     help=f"refuse a grid of more cells (default {MAX_CELLS})")
    run.add_argument("--max-steps", type=int, default=MAX_STEPS,
                     help=f"refuse more time steps, end / dt (default {MAX_STEPS})")
    run.add_argument("--max-memory", type=float, default=MAX_MEMORY_GIB, metavar="GIB",
                     help=f"refuse a run whose memory estimate is larger (default "
                          f"{MAX_MEMORY_GIB:g} GiB)")
    add_json_flag(run)
    run.set_defaults(func=cmd_run, human=run_text)
    b = bench.add_parser("fvm", help="the 80 × 16, 5000-step scene of docs/method.md §6 (isotropic "
                                     "baseline): time per step and in each part")
    b.add_argument("--repeats", type=int, default=3, help="in-process repeats (median)")
    add_json_flag(b)
    b.set_defaults(func=cmd_bench)


def cmd_run(args: argparse.Namespace) -> dict:
    from grainheat.services.cli_common import check_out_folder, progress_bar

    from .scene import load_scene
    from .simulation import run_scene

    check_out_folder(args.out)
    scene, base = load_scene(args.scene)
    scene.check_limits(args.max_cells, args.max_steps, args.max_memory)
    adaptive = scene.time.tolerance is not None  # the bar counts simulated seconds then
    with progress_bar(total=scene.time.end if adaptive else scene.time.steps(), desc="fvm",
                      unit="s" if adaptive else "step", unit_scale=True, leave=False,
                      mininterval=0.5) as bar:
        return run_scene(scene, base, args.out, progress=bar.update)


def spread(values) -> str:
    """A long list in one phrase: count, min, mean, max (``--json`` keeps every value)."""
    values = list(values)
    if not values:
        return "none"
    if len(values) == 1:
        return f"{values[0]:g}"
    return (f"{len(values)} values, min {min(values):g}, mean {sum(values) / len(values):.4g}, "
            f"max {max(values):g}")


def run_text(r: dict) -> str:
    """The human summary of ``grainheat fvm run``: the warnings first, the K the cells used,
    probes and mean temperature at the output times, steps and costs (every figure:
    ``--json``)."""
    lines = [f"warning: {w}" for w in r["warnings"]]
    lines.append(f"{r['cells']} cells, {r['steps']} steps ({r['scheme']}, dt {r['dt_s']:g} s), "
                 f"{r['wall_time_s']:.3g} s")
    k = r["conductivity_w_per_m_k"]
    lines.append("K of the cells, W/(m·K)         min        mean         max")
    for when, ranges in k.items():  # "end" only where an online update changed K
        for name, v in ranges.items():
            label = f"{name} (at the {when})" if len(k) > 1 else name
            lines.append(f"  {label:<20} {v['min']:11.5g} {v['mean']:11.5g} {v['max']:11.5g}")
    times = list(r["mean_temperature_k"])
    rows = {"mean": r["mean_temperature_k"], **r["probes_k"]}
    width = max(len("T (K) at t (s)"), *(len(name) for name in rows))
    lines.append(f"{'T (K) at t (s)':<{width}}" + "".join(f" {t:>10}" for t in times))
    lines.extend(f"{name:<{width}}" + "".join(f" {series[t]:10.4f}" for t in times)
                 for name, series in rows.items())
    mp = r["maximum_principle"]
    if mp.get("checked"):
        lines.append(f"maximum principle: {'held' if mp.get('held') else 'NOT held'}, T in "
                     f"[{mp['min_k']:.6g}, {mp['max_k']:.6g}] K (bounds "
                     f"[{mp['bounds_k'][0]:g}, {mp['bounds_k'][1]:g}] K)")
    c, s = r["coupling"], r["solver"]
    lines.append(f"K from {c['provider']}: {c['updates']} update(s), {c['queries']} "
                 f"query(ies), {c['cells_sent']} cells sent (per update: "
                 f"{spread(c['cells_sent_per_update'])}), {c['cells_outside_validity']} "
                 "outside the validity region")
    lines.append(f"solver: {s['factorizations']} factorization(s), {s['assemblies']} "
                 f"assembly(ies), {s['time_per_step_s'] * 1e3:.3g} ms a step")
    files = r.get("files")
    if files:
        lines.append(f"files in {Path(files['series']).parent}: series.csv, profiles.json, "
                     f"{len(files['maps'])} maps, {len(files['vtk'])} .vtu + "
                     f"{Path(files['pvd']).name}")
    return "\n".join(lines)


def cmd_bench(args: argparse.Namespace) -> dict:
    import statistics

    from .scene import load_scene
    from .simulation import run_scene

    scene_file = Path(__file__).resolve().parents[1] / "scenes" / "baseline_isotropic.toml"
    scene, base = load_scene(scene_file)
    runs = [run_scene(scene, base) for _ in range(max(1, args.repeats) + 1)][1:]  # 1st warms
    per_step = [r["solver"]["time_per_step_s"] for r in runs]
    return {"scene": str(scene_file), "cells": runs[0]["cells"], "steps": runs[0]["steps"],
            "median_time_per_step_s": statistics.median(per_step),
            "median_run_s": statistics.median(r["wall_time_s"] for r in runs),
            "factorization_s": runs[-1]["solver"]["time_factorization_s"],
            "assembly_s": runs[-1]["solver"]["time_assembly_s"],
            "mean_temperature_at_5000_s_k": runs[-1]["mean_temperature_k"]["5000"]}
