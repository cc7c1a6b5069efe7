"""``grainheat train``: fit the surrogate on the database, export ONNX + card, register it."""
from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    from grainheat.services.cli_common import add_json_flag

    p = sub.add_parser("train", help="fit the (η, f, …) → (K̃xx, K̃yy) network, export ONNX + "
                                     "card", formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--db", type=Path, default=None,
                   help="the database (default: the shipped db/data/grainheat.sqlite)")
    p.add_argument("--out", type=Path, default=None,
                   help="folder for the model and its card (default: beside the database)")
    p.add_argument("--name", default="surrogate",
                   help="the model file's name: NAME.onnx and NAME.card.json")
    p.add_argument("--seed", type=int, default=0, help="seed of the split and the first fit")
    p.add_argument("--epochs", type=int, default=5000, help="most epochs of each fit")
    p.add_argument("--inputs", default="porosity,f",
                   help="the network's inputs, comma-separated, starting with porosity,f; "
                        "the state-aware model adds stress_anisotropy,log_mean_stress,"
                        "coordination")
    p.add_argument("--homogenization", choices=("hull", "window"), default="hull",
                   help="how the RVEs are measured: the method's hull, or the sub-regions' "
                        "rule on the RVE's interior window (docs/method.md §4)")
    p.add_argument("--members", type=int, default=1,
                   help="ensemble size: with 2 or more, the model also answers σ of K̃")
    p.add_argument("--test", type=float, default=0.0,
                   help="share of RVEs held out as a test split that no fit sees")
    p.add_argument("--validation", type=float, default=0.2,
                   help="share of RVEs early stopping watches")
    p.add_argument("--figures", type=Path, default=None,
                   help="folder for the learning curves, parity plots, surface and isolines")
    add_json_flag(p)
    p.set_defaults(func=cmd_train)


def cmd_train(args: argparse.Namespace) -> dict:
    from grainheat.db.store import Store, default_db_path

    from .job import run_training

    if args.epochs < 1:
        raise ValueError("--epochs must be >= 1")
    if not args.name or any(c in args.name for c in "/\\") or args.name.startswith("."):
        raise ValueError(f"--name: a file name without a folder, got {args.name!r}")
    if not 1 <= args.members <= 20:
        raise ValueError(f"--members must be in 1…20, got {args.members}")
    inputs = tuple(c.strip() for c in args.inputs.split(",") if c.strip())
    known = ("porosity", "f", "stress_anisotropy", "log_mean_stress", "coordination")
    unknown = [c for c in inputs if c not in known]
    if unknown or inputs[:2] != known[:2] or len(set(inputs)) != len(inputs):
        raise ValueError(f"--inputs: porosity,f and then any of {', '.join(known[2:])} "
                         f"(each once), got {args.inputs!r}")
    if "coordination" in inputs and args.homogenization != "window":
        raise ValueError("--inputs coordination is measured by the window rule only "
                         "(--homogenization window)")
    path = args.db or default_db_path()
    if not Path(path).exists():
        raise ValueError(f"no database at {path}")
    with Store(path) as store:
        return run_training(store, args.out or Path(path).parent, seed=args.seed,
                            epochs=args.epochs, figures=args.figures,
                            validation=args.validation, inputs=inputs,
                            homogenization=args.homogenization, members=args.members,
                            test=args.test, name=args.name)
