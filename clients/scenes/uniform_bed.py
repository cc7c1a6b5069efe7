"""The uniform-bed scene: one RVE drives the macroscale FVM, without and with the surrogate.

The most complete pipeline until the inference service and the validation scene land: make
one RVE by wall compression (docs/method.md §3), homogenize K = k·K̃ (Eq. 17), its porosity and
fabric, then heat the validation box of docs/method.md §6 (80 × 16 cells, bottom at 100 K, other
sides insulated, dt = 1 s, 5000 s) filled uniformly with that microstructure, twice: with
the directly homogenized K ("without ML") and with K from the shipped surrogate fed the
RVE's (η, f) in-process ("with ML"), and compare.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

from grainheat.services.cli_common import add_json_flag
from grainheat.services.rve.runner import run_with_bar, write_files

BASE_SCENE = Path(__file__).with_name("baseline_isotropic.toml")


def register(sub: argparse._SubParsersAction) -> argparse._SubParsersAction:
    """Add ``grainheat scene`` and its uniform-bed scene; returns the scene group."""
    scene = sub.add_parser("scene", help="runnable multiscale scenes").add_subparsers(
        dest="scene_command", required=True, metavar="SCENE")
    p = scene.add_parser("uniform-bed", help="one RVE's K (directly homogenized) heats the "
                                             "validation box (80 × 16 FVM, 5000 s)")
    p.add_argument("--particles", type=int, default=500, help="disks in the RVE")
    p.add_argument("--porosity", type=float, default=0.13,
                   help="target porosity in the hull of the considered contacts")
    p.add_argument("--ratio", type=float, default=1.0,
                   help="horizontal/vertical wall speed ratio: 1 isotropic, 0 horizontal only")
    p.add_argument("--seed", type=int, default=1, help="seed of the radii and the layout")
    p.add_argument("--out", type=Path, default=None, help="folder for the RVE and FVM files")
    add_json_flag(p)
    p.set_defaults(func=cmd_uniform_bed)
    return scene


def cmd_uniform_bed(args: argparse.Namespace) -> dict:
    # the dispatcher imports this module at --help to register the command: numpy, the FVM and
    # the database (h5py) are imported here
    from grainheat.clients.fvm.scene import ConductivitySpec, MicrostructureSpec, load_scene  # noqa: PLC0415 (start-up of --help)
    from grainheat.clients.fvm.simulation import run_scene  # noqa: PLC0415 (start-up of --help)

    t0 = time.perf_counter()
    rve = run_with_bar(args)
    spec = rve.spec
    t_rve = time.perf_counter() - t0
    h = rve.homogenized
    k = spec.material.conductivity
    tensor = {"kxx": k * float(h.conductivity[0, 0]), "kyy": k * float(h.conductivity[1, 1]),
              "kxy": k * float(h.conductivity[0, 1])}
    scene, base = load_scene(BASE_SCENE)
    scene = scene.model_copy(update={
        "microstructure": MicrostructureSpec(kind="uniform", porosity=h.porosity,
                                             fabric=h.scalar_fabric),
        "conductivity": ConductivitySpec(provider="field", **tensor)})
    fvm = run_scene(scene, base, args.out / "fvm" if args.out else None)
    result = {"rve": rve.summary(), "conductivity_w_per_m_k": tensor, "fvm": fvm}
    from grainheat.services.inference.registry import default_model_path  # noqa: PLC0415 (start-up of --help)

    if default_model_path().exists():
        ml_scene = scene.model_copy(update={"conductivity": ConductivitySpec(provider="onnx")})
        ml = run_scene(ml_scene, base, args.out / "fvm_ml" if args.out else None)
        deltas = [abs(ml["mean_temperature_k"][t] - fvm["mean_temperature_k"][t])
                  for t in fvm["mean_temperature_k"]]
        deltas += [abs(ml["probes_k"][p][t] - fvm["probes_k"][p][t])
                   for p in fvm["probes_k"] for t in fvm["probes_k"][p]]
        result["with_ml"] = {"fvm": ml,
                             "max_abs_difference_k": max(deltas),  # mean T and probes, outputs
                             "inside_validity_region": ml["coupling"]["cells_outside_validity"]
                             == 0}
    result["wall_time_s"] = {"rve": t_rve, "fvm": fvm["wall_time_s"],
                             "total": time.perf_counter() - t0}
    if args.out is not None:
        result["rve"]["files"] = write_files(rve, args.out)
    return result
