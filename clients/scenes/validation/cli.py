"""``grainheat validate``: the validation scene from the shipped packing, database and model,
through the real inference service (started on a free loopback port, stopped after)."""
from __future__ import annotations

import argparse
import importlib.util
import logging
import time
from pathlib import Path

from grainheat.services.cli_common import add_json_flag, from_flags
from grainheat.services.rve.packing_flags import add_packing_flags

RECOMMENDED_FVM_TOLERANCE = 0.1  # K: the FVM's local error per step by default (the front of
# docs/benchmarks.md: the same errors against the DEM as the method's dt = 1 s, 39× fewer steps)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "validate",
        help="the validation scene: a 13 500-disk DEM reference box heated from below "
             "against the FVM without ML (direct K) and with ML (the service)")
    p.add_argument("--db", type=Path, default=None,
                   help="database whose newest model is used (default: the shipped one)")
    p.add_argument("--model", type=Path, default=None,
                   help="the .onnx surrogate (default: with --db, the newest in that "
                        "database; else the shipped state-aware db/data/surrogate_state.onnx, "
                        "which takes the sub-regions' stress and coordination too)")
    p.add_argument("--packing", type=Path, default=None,
                   help="the reference packing: our HDF5, a LAMMPS data/dump file, a "
                        "LIGGGHTS dump or a CSV, any origin (docs/formats.md; default: the "
                        "shipped db/data/validation_packing.h5)")
    p.add_argument("--regenerate", action="store_true",
                   help="remake the reference packing by DEM first (about 1.5 min at full "
                        "size) and write it to --packing")
    p.add_argument("--particles", type=int, default=None,
                   help="with --regenerate: number of disks (default 13 500); the box keeps "
                        "the paper's 5 : 1 shape and its box porosity")
    p.add_argument("--seed", type=int, default=None, help="with --regenerate: the seed")
    p.add_argument("--wall-speed", type=float, default=None,
                   help="with --regenerate: wall speed after the fast approach, m/s "
                        "(default 0.02)")
    p.add_argument("--preparation", choices=("equal_speeds", "equal_strain_rates"),
                   default=None,
                   help="with --regenerate: the strain path, equal wall speeds (the shipped "
                        "packing's) or wall speeds in proportion to the box sides (another "
                        "stress anisotropy; default equal_speeds)")
    steps = p.add_mutually_exclusive_group()
    steps.add_argument("--tolerance", type=float, default=None, metavar="K",
                       help="error-controlled FVM steps with this local error per step "
                            f"(default {RECOMMENDED_FVM_TOLERANCE:g} K, the cheapest setting "
                            "on the front of docs/benchmarks.md that matches dt = 1 s)")
    steps.add_argument("--dt", type=float, default=None, metavar="S",
                       help="fixed implicit Euler steps of S s instead (the method's: --dt 1)")
    p.add_argument("--heat-tolerance", type=float, default=None, metavar="K",
                   help="local error per step of the DEM heat on the frozen network "
                        "(error-controlled BDF4; default 3e-4 K, within 1e-3 K of a reference "
                        "of 47 000 fine steps)")
    p.add_argument("--no-wall-resistance", dest="wall_resistance", action="store_false",
                   help="hold the heated wall at 100 K instead of 100 K behind the packing's "
                        "wall-layer resistance (measured from its steady network, "
                        "docs/method.md §6)")
    p.add_argument("--wall-rule", choices=("columns", "layer", "half_excess"), default=None,
                   help="the wall layer's resistance: up to the plane two mean diameters "
                        "in, per sub-region column (default) or over the whole wall, or half "
                        "the whole box's steady excess")
    grading = p.add_mutually_exclusive_group()
    grading.add_argument("--grade-first", type=float, default=None, metavar="M",
                         help="the FVM's first cell at the heated wall, m, graded up to the "
                              "uniform cell (default 0.008)")
    grading.add_argument("--uniform-grid", action="store_true",
                         help="the uniform 80 × 16 grid, no wall layer")
    p.add_argument("--grade-ratio", type=float, default=None, metavar="R",
                   help="growth of consecutive cells in the wall layer (default 1.4)")
    p.add_argument("--coupled-timing", action="store_true",
                   help="also time the explicit coupled DEM of the source for the speed-up "
                        "figure (compiles the whole DEM engine once after an install, ~8 s; "
                        "always with --out)")
    p.add_argument("--out", type=Path, default=None,
                   help="write the report there: validation.md and figures/validation_*.png "
                        "(the shipped report: --out docs)")
    p.add_argument("--suite", action="store_true",
                   help="run the scene on every packing of the shipped suite (the default "
                        "one and db/data/packings: three seeds × two preparations) and "
                        "report each and the worst case (not with --packing, --regenerate, "
                        "--out)")
    add_packing_flags(p)
    add_json_flag(p)
    p.set_defaults(func=cmd_validate, human=summary_text)


PACKING_FLAGS = {"particles": "--particles", "seed": "--seed", "wall_speed": "--wall-speed",
                 "preparation": "--preparation"}
SETTINGS_FLAGS = {"fvm_tolerance": "--tolerance", "fvm_dt": "--dt",
                  "heat_tolerance": "--heat-tolerance",
                  "wall_resistance": "--no-wall-resistance", "wall_rule": "--wall-rule",
                  "grade_first": "--grade-first", "grade_ratio": "--grade-ratio"}


def packing_spec(particles: int | None, seed: int | None, wall_speed: float | None,
                 preparation: str | None = None):
    """The default (paper) spec, or a smaller box of the same shape and box porosity."""
    from grainheat.services.rve.packing import PackingSpec  # the DEM: not at --help

    base = PackingSpec()
    update: dict = {}
    if particles is not None:
        scale = (max(particles, 1) / base.particles) ** 0.5
        update.update(particles=particles, width=base.width * scale,
                      height=base.height * scale)
    if seed is not None:
        update["seed"] = seed
    if wall_speed is not None:
        update["wall_speed"] = wall_speed
    if preparation is not None:
        update["preparation"] = preparation
    return from_flags(PackingSpec, PACKING_FLAGS, **{**base.model_dump(), **update})


class StepBar:
    """tqdm bar over steps, one phase at a time (stderr)."""

    def __init__(self, desc: str):
        from tqdm import tqdm

        self.bar = tqdm(desc=desc, unit="step", unit_scale=True, leave=False)

    def phase(self, phase: str, steps: int) -> None:
        self.bar.set_postfix_str(phase, refresh=False)
        self.bar.update(steps)

    def heat(self, step: int, total: int) -> None:
        if self.bar.total != total:
            self.bar.reset(total)
        self.bar.update(step - self.bar.n)

    def close(self) -> None:
        self.bar.close()


def cmd_validate(args: argparse.Namespace) -> dict:
    started = time.perf_counter()  # the stages' clock: wall_time_s adds up to its total
    # the DEM, the database and the service: imported when the command runs, not at --help
    from grainheat.db.store import default_db_path, default_packing_path
    from grainheat.services.inference.registry import choose_model, state_model_path
    from grainheat.services.rve.importers import read_packing_from_flags
    from grainheat.services.rve.packing import command_line, make_packing, save_packing

    from .scene import Laps, ValidationSettings, run_validation

    log = logging.getLogger("grainheat.validate")
    if args.suite and (args.packing or args.regenerate):
        raise ValueError("--suite runs the shipped packings: not with --packing or "
                         "--regenerate")
    path = args.packing or default_packing_path()
    if not args.regenerate and (args.particles, args.seed, args.wall_speed,
                                args.preparation) != (None,) * 4:
        raise ValueError("--particles, --seed, --wall-speed and --preparation need "
                         "--regenerate")
    if args.out is not None:
        if importlib.util.find_spec("matplotlib") is None:
            raise ValueError("--out draws the figures and needs the plots extra: "
                             "pip install 'grainheat[plots]' (or -e '.[plots]')")
    tolerance = RECOMMENDED_FVM_TOLERANCE if args.tolerance is None else args.tolerance
    stepping = {"fvm_dt": args.dt} if args.dt is not None else {"fvm_tolerance": tolerance}
    if args.heat_tolerance is not None:
        stepping["heat_tolerance"] = args.heat_tolerance
    stepping["wall_resistance"] = args.wall_resistance
    for name in ("wall_rule", "grade_first", "grade_ratio"):
        if getattr(args, name) is not None:
            stepping[name] = getattr(args, name)
    if args.uniform_grid:
        stepping["grade_first"] = None
    settings = from_flags(ValidationSettings, SETTINGS_FLAGS,
                          resolution_check=args.out is not None,
                          coupled_timing=args.coupled_timing or args.out is not None,
                          **stepping)
    model = args.model or (choose_model(None, args.db) if args.db is not None
                           else state_model_path())
    if not Path(model).is_file():
        raise ValueError(f"no model file at {model}")
    if args.suite:
        suite = _run_suite(settings.model_copy(update={"resolution_check": False,
                                                       "coupled_timing": False}),
                           Path(model), args.db or default_db_path())
        if args.out is not None:
            from .report import write_suite  # noqa: PLC0415 (only when writing)

            suite["files"] = write_suite(Path(args.out), suite, command_line())
        return suite
    laps = Laps(started)
    laps.lap("start")  # imports, settings, the model's choice
    made = None
    if args.regenerate:
        spec = packing_spec(args.particles, args.seed, args.wall_speed, args.preparation)
        log.info("making the reference packing: %d disks in %.4g m × %.4g m", spec.particles,
                 spec.width, spec.height)
        bar = StepBar("packing")
        try:
            packing = make_packing(spec, bar.phase, command=command_line())
        finally:
            bar.close()
        save_packing(packing, path)
        made = packing.provenance
    else:  # any format, any origin: the scene's frame is the box's (probes relative to it)
        packing = read_packing_from_flags(path, args).shifted_to_origin()
        if packing.wall_contacts()[2] == 0 or packing.provenance["source"].get("bounding_box"):
            raise ValueError(f"{path}: no disk overlaps the bottom wall, which the scene heats "
                             "(walls from the disks' bounding box only touch them): give the "
                             "walls the packing was made in (--box, or a CSV's '# box x0 x1 "
                             "y0 y1')")
    laps.lap("packing")
    bar = StepBar("dem heat")
    try:
        run = run_validation(packing, Path(model), settings, progress=bar.heat,
                             db=args.db or default_db_path(), laps=laps)
    finally:
        bar.close()
    result, arrays = run.summary, run.arrays
    result["packing"]["file"] = _relative(path)
    result["packing"]["provenance"] = packing.provenance
    if made is not None:
        result["packing"]["made_now"] = True
    if args.out is not None:
        from .report import write_report  # matplotlib: only for --out

        result["files"] = write_report(Path(args.out), result, arrays, packing)
        laps.lap("report")
    walls = result["wall_time_s"]  # laps.walls: the stages in order, the total last
    walls.pop("total")
    walls["total"] = laps.total()
    return result


STAGE_LABELS = {"start": "start (imports, settings)", "packing": "packing", "subregions":
                "sub-regions", "setup": "DEM set-up", "dem_heat": "DEM heat", "sampling":
                "DEM sampling", "wall_layer": "wall layer", "checks": "checks",
                "fvm_without_ml": "FVM without ML", "service_start": "service wait",
                "service_query": "service query", "fvm_with_ml": "FVM with ML",
                "service_stop": "service stop", "comparison": "comparison",
                "uncertainty_band": "σ band (2 FVM runs)",
                "resolution_check": "resolution check", "summary": "summary",
                "report": "report"}


def _run_suite(settings, model: Path, db: Path) -> dict:
    """The scene on every packing of the suite: per packing the three error views (max over
    all times, after one cell's diffusion time) without and with ML, and the worst case."""
    from grainheat.db.store import suite_packing_paths
    from grainheat.services.rve.packing import load_packing

    from .scene import run_validation

    rows = []
    for path in suite_packing_paths():
        packing = load_packing(path)
        r = run_validation(packing, model, settings, db=db).summary
        mechanics = packing.provenance.get("mechanics", {})
        rows.append({"packing": _relative(path),
                     "preparation": packing.spec.preparation, "seed": packing.spec.seed,
                     "wall_stress_ratio_yy_xx": mechanics.get("wall_stress_ratio_yy_xx"),
                     "errors_percent": {k: {q: r["errors_percent"][k][q]
                                            for q in ("A", "B", "mean")}
                                        for k in ("without_ml", "with_ml")},
                     "errors_percent_resolved": {
                         k: r["errors_percent_resolved"][k] for k in ("without_ml",
                                                                      "with_ml")},
                     "errors_percent_at_output_times": {
                         k: r["errors_percent_at_output_times"][k] for k in ("without_ml",
                                                                             "with_ml")},
                     "uncertainty": r.get("uncertainty"),
                     "grid": {k: r["grid"][k] for k in ("nx", "ny", "cells_y", "graded",
                                                          "first_cell_m", "wall_resistance")},
                     "wall_time_s": {k: r["wall_time_s"][k] for k in ("fvm_without_ml",
                                                                       "fvm_with_ml")},
                     "resolved_after_s": r["errors_percent_resolved"]["after_s"]})
    def worst(view: str) -> dict:
        return {k: {q: max(row[view][k][q] for row in rows) for q in ("A", "B", "mean")}
                for k in ("without_ml", "with_ml")}

    return {"suite": rows, "worst_percent": worst("errors_percent"),
            "worst_percent_resolved": worst("errors_percent_resolved"),
            "worst_percent_at_output_times": worst("errors_percent_at_output_times"),
            "model": _relative(model)}


SUITE_VIEWS = (("errors_percent", "max over all times"),
               ("errors_percent_resolved", "after one cell's diffusion time"),
               ("errors_percent_at_output_times", "at the output times 500/1000/2000/5000 s"))


def suite_text(r: dict) -> str:
    """The suite's table, |T_FVM − T_DEM| / 100 K in %, three readings (max over all
    times, after one cell's diffusion time, at the output times) side by side."""
    lines = []
    grids = {(g["nx"], g["cells_y"], g["graded"], g["wall_resistance"])
             for g in (row["grid"] for row in r["suite"])}
    for nx, cells_y, graded, wall in sorted(grids):
        how = "graded at the heated wall" if graded else "uniform"
        heated = "behind the wall layer's resistance" if wall else "held at 100 K"
        lines.append(f"grid {nx} × {cells_y} {how}; heated wall {heated}")
    for view, label in SUITE_VIEWS:
        lines.append(f"{label}:")
        lines.append("  packing                                      σyy/σxx   without ML: A"
                     "     B  mean    with ML: A     B  mean")
        for row in r["suite"]:
            e = row[view]
            ratio = row["wall_stress_ratio_yy_xx"]
            lines.append(f"  {row['packing']:<44} "
                         f"{ratio if ratio is None else f'{ratio:7.2f}'}   "
                         + "  ".join(f"{e['without_ml'][q]:5.2f}" for q in ("A", "B", "mean"))
                         + "       " + "  ".join(f"{e['with_ml'][q]:5.2f}"
                                                 for q in ("A", "B", "mean")))
        w = r["worst_" + view.replace("errors_", "")]
        lines.append("  worst: without ML " + " / ".join(
            f"{q} {w['without_ml'][q]:.2f}" for q in ("A", "B", "mean")) + " %; with ML "
            + " / ".join(f"{q} {w['with_ml'][q]:.2f}" for q in ("A", "B", "mean")) + " %")
    return "\n".join(lines)


def summary_text(r: dict) -> str:
    """The human summary of a validation run (``--json`` prints everything)."""
    if "suite" in r:
        return suite_text(r)
    p, sub, dem = r["packing"], r["subregions"], r["dem"]
    times = ("500", "1000", "2000", "5000")
    lines = [f"packing: {p['particles']} disks, {p['width_m']:.4f} m × {p['height_m']:.4f} m, "
             f"mean porosity {p['porosity']:.4f}, relaxed: {p['converged']} ({p['file']})",
             "sub-regions (bottom row, then top row):"]
    for key, fmt in (("porosity", "{:6.3f}"), ("f", "{:+6.3f}"), ("kyy", "{:6.1f}")):
        for row in (0, 1):
            lines.append(f"  {key:8s} " + " ".join(fmt.format(v) for v in sub[key][row]))
    lines.append(f"  outside the surrogate's validity region: {sub['outside_validity']} "
                 f"({sub['outside_action']})")
    lines.append("temperatures (K) at " + " / ".join(f"{t} s" for t in times) + ":")
    for label, block in (("DEM", dem), ("FVM without ML", r["fvm"]["without_ml"]),
                         ("FVM with ML", r["fvm"]["with_ml"])):
        for what, series in (("mean", block["mean_temperature_k"]),
                             ("A", block["probes_k"]["A"]), ("B", block["probes_k"]["B"])):
            lines.append(f"  {label:15s} {what:4s} " + " ".join(f"{series[t]:7.3f}"
                                                               for t in times))
    lines.append("max over time |T_FVM − T_DEM| / 100 K (%):     A      B   mean")
    for run, e in r["errors_percent"].items():
        lines.append(f"  {run:42s} {e['A']:6.2f} {e['B']:6.2f} {e['mean']:6.2f}")
    late = r["errors_percent_resolved"]
    for run in ("without_ml", "with_ml"):
        e = late[run]
        lines.append(f"  {run + ', after ' + format(late['after_s'], '.1f') + ' s':42s} "
                     f"{e['A']:6.2f} {e['B']:6.2f} {e['mean']:6.2f}")
    outputs = r.get("errors_percent_at_output_times") or {}
    for run in ("without_ml", "with_ml") if outputs else ():
        e = outputs[run]
        lines.append(f"  {run + ', at the output times':42s} "
                     f"{e['A']:6.2f} {e['B']:6.2f} {e['mean']:6.2f}")
    band = r.get("uncertainty")
    if band and "band_percent" in band:
        b, inside = band["band_percent"], band["dem_inside_at_worst_time"]
        lines.append(f"  with ML, band of K ± σ (σ {band['sigma_percent_of_k']['kxx']:.1f} % of "
                     f"Kxx, {band['sigma_percent_of_k']['kyy']:.1f} % of Kyy)  "
                     f"{b['A']:6.2f} {b['B']:6.2f} {b['mean']:6.2f}; the DEM inside it at the "
                     "worst time: " + ", ".join(f"{q} {'yes' if inside[q] else 'no'}"
                                                for q in ("A", "B", "mean")))
    w = dict(r["wall_time_s"])
    total = w.pop("total")
    stages = " + ".join(f"{STAGE_LABELS.get(k, k)} {v:.2f}" for k, v in w.items())
    lines.append(f"wall time (s): {stages} = total {total:.2f}")
    coupled = dem.get("coupled_dem")
    if coupled:
        lines.append("the explicit coupled DEM of the source, extrapolated to 5000 s of heating: "
                     f"{coupled['extrapolated_5000_s_heating_s']:.3g} s")
    if "files" in r:
        lines.append(f"report: {r['files']['report']}")
    else:
        lines.append("the report with figures: grainheat validate --out docs; everything: --json")
    return "\n".join(lines)


def _relative(path: Path) -> str:
    try:
        return str(Path(path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)
