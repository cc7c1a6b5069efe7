"""The command-line flags of a packing file (``homogenize``, ``validate --packing``): its format,
units, box, snapshot and material. Light on purpose (argparse only): the commands register
them at ``--help``; :func:`.importers.read_packing_from_flags` does the reading."""
from __future__ import annotations

import argparse
from pathlib import Path

FORMATS = ("auto", "h5", "lammps-data", "lammps-dump", "liggghts", "csv")
UNITS_HELP = ("si/m, cgs/cm, mm, micro/um, nano/nm, real/metal/angstrom, electron (LAMMPS "
              "styles or lengths)")


def add_packing_flags(parser: argparse.ArgumentParser) -> None:
    """--format, --units, --box, --frame and the material flags (docs/formats.md)."""
    g = parser.add_argument_group("the packing file (docs/formats.md)")
    g.add_argument("--format", choices=FORMATS, default="auto",
                   help="the packing file's format; auto: from its first bytes, else its "
                        "suffix (default: auto)")
    g.add_argument("--units", default=None,
                   help=f"length unit of a LAMMPS/LIGGGHTS/CSV file, converted to metres: "
                        f"{UNITS_HELP} (default: what the file states, else si = metres)")
    g.add_argument("--box", type=float, nargs=4, default=None,
                   metavar=("X0", "X1", "Y0", "Y1"),
                   help="the walls, in the file's unit, instead of the file's box (default: "
                        "the file's box; a CSV without one: the disks' bounding box)")
    g.add_argument("--frame", type=int, default=-1,
                   help="which snapshot of a dump, 0 the first (default: -1, the last)")
    m = parser.add_argument_group(
        "the material (default: the reference material of docs/method.md §1, or an HDF5 "
        "packing's own; a packing file stores none)")
    m.add_argument("--material", type=Path, default=None, metavar="FILE",
                   help="a TOML or JSON table of material fields (density, young_modulus, "
                        "stiffness_ratio, friction_angle, conductivity, heat_capacity, …; "
                        "default: none)")
    m.add_argument("--density", type=float, default=None,
                   help="particle density ρs, kg/m³ (default: 2650)")
    m.add_argument("--young-modulus", type=float, default=None,
                   help="Young's modulus E, Pa: the contact forces of the Love–Weber stress "
                        "(default: 6e8)")
    m.add_argument("--conductivity", type=float, default=None,
                   help="particle thermal conductivity k, W/(m·K) (default: 100)")
    m.add_argument("--heat-capacity", type=float, default=None,
                   help="particle specific heat capacity cp, J/(kg·K) (default: 100)")


def material_stated(args: argparse.Namespace) -> bool:
    """Whether the command line states a material (a file or any material flag)."""
    return args.material is not None or any(
        getattr(args, k) is not None for k in ("density", "young_modulus", "conductivity",
                                               "heat_capacity"))
