"""``grainheat db export`` and ``grainheat db plot``."""
from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    from grainheat.services.cli_common import add_json_flag

    db = sub.add_parser("db", help="the microscale database").add_subparsers(
        dest="db_command", required=True, metavar="DB_COMMAND")
    e = db.add_parser("export", help="the training dataset (η, f, F, K̃) with augmentation")
    e.add_argument("--augment", choices=["rot90", "none"], default="rot90")
    e.add_argument("--format", choices=["csv", "npz"], default="csv")
    e.add_argument("--out", type=Path, default=None, help="file (default dataset.<format>)")
    e.add_argument("--db", type=Path, default=None)
    add_json_flag(e)
    e.set_defaults(func=cmd_export)
    p = db.add_parser("plot", help="K̃ maps over the f–η plane (Fig. 7)")
    p.add_argument("--out", type=Path, default=Path("docs/figures"))
    p.add_argument("--db", type=Path, default=None)
    add_json_flag(p)
    p.set_defaults(func=cmd_plot)


def _store(args):
    from .store import Store, default_db_path

    path = args.db or default_db_path()
    if not Path(path).exists():
        raise ValueError(f"no database at {path} (make one with `grainheat campaign plan` and "
                         "`grainheat campaign run`)")
    return Store(path)


def cmd_export(args: argparse.Namespace) -> dict:
    from .export import export

    with _store(args) as store:
        out = args.out or Path(f"dataset.{args.format}")
        return export(store, out, args.format, args.augment)


def cmd_plot(args: argparse.Namespace) -> dict:
    from .export import plot_maps

    with _store(args) as store:
        return {"figures": plot_maps(store, args.out), "rves": store.counts()["done"]}
