"""``grainheat db export``, ``grainheat db check`` and ``grainheat db plot``; each reads an
existing database and creates nothing beside it."""
from __future__ import annotations

import argparse
import logging
from pathlib import Path

log = logging.getLogger(__name__)


def register(sub: argparse._SubParsersAction) -> None:
    from grainheat.services.cli_common import add_json_flag

    db = sub.add_parser("db", help="the microscale database").add_subparsers(
        dest="db_command", required=True, metavar="DB_COMMAND")
    e = db.add_parser("export", help="the training dataset (η, f, F, K̃) with augmentation")
    e.add_argument("--augment", choices=["rot90", "none"], default="rot90",
                   help="rot90 adds each RVE's 90° twin (Kxx and Kyy swapped, f negated)")
    e.add_argument("--format", choices=["csv", "npz"], default="csv", help="the file's format")
    e.add_argument("--out", type=Path, default=None, help="file (default dataset.<format>)")
    e.add_argument("--on-corrupt", choices=["fail", "skip"], default="fail",
                   help="a row whose HDF5 file is missing, unreadable, of the wrong shape or "
                        "checksum: fail the export (default) or leave it out and list it")
    _db_flag(e)
    add_json_flag(e)
    e.set_defaults(func=cmd_export)
    c = db.add_parser("check", help="verify every row's HDF5 file (opens it, checks shapes "
                                    "and the stored sha256), orphans, leftovers, leases; exit "
                                    "code 1 if anything is wrong")
    _db_flag(c)
    add_json_flag(c)
    c.set_defaults(func=cmd_check)
    p = db.add_parser("plot", help="K̃ maps over the f–η plane (Fig. 7)")
    p.add_argument("--out", type=Path, default=Path("docs/figures"),
                   help="folder for database_maps.png")
    _db_flag(p)
    add_json_flag(p)
    p.set_defaults(func=cmd_plot)


def _db_flag(p: argparse.ArgumentParser) -> None:
    p.add_argument("--db", type=Path, default=None,
                   help="an existing SQLite file (default: $GRAINHEAT_DB or the shipped "
                        "db/data/grainheat.sqlite)")


def _store(args):
    from .store import Store, default_db_path

    return Store(args.db or default_db_path(), create=False)


def cmd_export(args: argparse.Namespace) -> dict:
    from grainheat.services.cli_common import check_out_file

    from .export import export

    check_out_file(args.out)
    with _store(args) as store:
        store.require_intact()  # damaged pages could hide rows: refuse, exit 1
        out = args.out or Path(f"dataset.{args.format}")
        result = export(store, out, args.format, args.augment, args.on_corrupt)
    for bad in result["skipped"]:
        log.warning("skipped %s: %s", bad["key"], bad["problem"])
    return result


def cmd_check(args: argparse.Namespace) -> dict:
    from grainheat.services.cli_common import Report

    with _store(args) as store:
        report = store.check()
    for bad in report["problems"]:
        log.warning("%s: %s", bad["key"] or report["db"], bad["problem"])
    report["clean"] = not (report["problems"] or report["files_without_row"]
                           or report["temporary_files"] or report["expired_leases"])
    # leftovers (files without a row, temporary files, expired leases) are harmless: the
    # next campaign run rewrites or takes them over; problems mean rows not to be trusted
    return Report(report, exit_code=1 if report["problems"] else 0)


def cmd_plot(args: argparse.Namespace) -> dict:
    from grainheat.services.cli_common import check_out_folder

    from .export import plot_maps

    check_out_folder(args.out)
    with _store(args) as store:
        return {"figures": plot_maps(store, args.out), "rves": store.counts()["done"]}
