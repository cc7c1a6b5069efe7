"""``grainheat fvm run SCENE.toml`` and ``grainheat bench fvm``."""
from __future__ import annotations

import argparse
from pathlib import Path

from tqdm import tqdm


def register(sub: argparse._SubParsersAction, bench: argparse._SubParsersAction) -> None:
    from grainheat.clients.cli import add_json_flag

    fvm = sub.add_parser("fvm", help="macroscale finite volumes").add_subparsers(
        dest="fvm_command", required=True, metavar="FVM_COMMAND")
    run = fvm.add_parser("run", help="run a scene file (see clients/fvm/scene.py)")
    run.add_argument("scene", type=Path)
    run.add_argument("--out", type=Path, default=None,
                     help="folder for series.csv, profiles.json, maps (PNG) and VTK files")
    add_json_flag(run)
    run.set_defaults(func=cmd_run)


def cmd_run(args: argparse.Namespace) -> dict:
    from .scene import load_scene, run_scene

    scene, base = load_scene(args.scene)
    steps = int(round(scene.time.end / scene.time.dt))
    with tqdm(total=steps, desc="fvm", unit="step", unit_scale=True, leave=False,
              mininterval=0.5) as bar:
        return run_scene(scene, base, args.out, progress=bar.update)
