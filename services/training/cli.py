"""``grainheat train``: fit the surrogate on the database, export ONNX + card, register it."""
from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    from grainheat.services.cli_common import add_json_flag

    p = sub.add_parser("train", help="fit the (η, f) → (K̃xx, K̃yy) network, export ONNX + card")
    p.add_argument("--db", type=Path, default=None)
    p.add_argument("--out", type=Path, default=None,
                   help="folder for surrogate.onnx and its card (default: beside the database)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--epochs", type=int, default=5000)
    p.add_argument("--figures", type=Path, default=None,
                   help="folder for the learning curves, parity plots, surface and isolines")
    add_json_flag(p)
    p.set_defaults(func=cmd_train)


def cmd_train(args: argparse.Namespace) -> dict:
    from grainheat.db.store import Store, default_db_path

    from .job import run_training

    if args.epochs < 1:
        raise ValueError("--epochs must be >= 1")
    path = args.db or default_db_path()
    if not Path(path).exists():
        raise ValueError(f"no database at {path}")
    with Store(path) as store:
        return run_training(store, args.out or Path(path).parent, seed=args.seed,
                            epochs=args.epochs, figures=args.figures)
