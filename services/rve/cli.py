"""``grainheat rve`` (one RVE) and ``grainheat study representativeness``."""
from __future__ import annotations

import argparse
from pathlib import Path



def register(sub: argparse._SubParsersAction) -> None:
    from grainheat.clients.cli import add_json_flag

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


def make_spec(**values):
    """An :class:`RveSpec`, with a bad value reported as :class:`ParameterError`."""
    from pydantic import ValidationError

    from ..dem.params import ParameterError, describe_validation_error
    from .protocol import RveSpec

    try:
        return RveSpec(**values)
    except ValidationError as err:
        raise ParameterError(describe_validation_error(RveSpec, err)) from None


class PhaseBar:
    """tqdm bar of steps with the phase and the porosity now / target."""

    def __init__(self, target: float, desc: str = "rve"):
        from tqdm import tqdm

        self.target = target
        self.bar = tqdm(desc=desc, unit="step", unit_scale=True, leave=False)

    def __call__(self, phase: str, steps: int, eta: float | None) -> None:
        now = "not armed" if eta is None else f"{eta:.4f}"
        self.bar.set_postfix_str(f"{phase}, η {now} → {self.target:.4f}", refresh=False)
        self.bar.update(steps)

    def close(self) -> None:
        self.bar.close()


def run_with_bar(args: argparse.Namespace):
    """The RVE of ``--particles --porosity --ratio --seed``, with the phase progress bar."""
    from .protocol import run_rve

    spec = make_spec(particles=args.particles, porosity=args.porosity, ratio=args.ratio,
                     seed=args.seed)
    bar = PhaseBar(spec.porosity)
    try:
        return run_rve(spec, progress=bar)
    finally:
        bar.close()


def write_files(result, out: Path) -> dict:
    """``out/rve.h5`` (final packing, contacts) and ``out/rve.png`` (Fig. 4)."""
    from grainheat.db.h5 import save_rve

    from .figures import plot_rve

    return {"packing": str(save_rve(out / "rve.h5", result)),
            "figure": str(plot_rve(result, out / "rve.png"))}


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
