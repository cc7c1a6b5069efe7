"""``grainheat campaign plan|run|status`` and ``grainheat worker``."""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
from contextlib import ExitStack, contextmanager
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    from grainheat.services.cli_common import add_json_flag
    from grainheat.services.contracts.limits import LEASE_S, MAX_PARTICLES, MAX_RVE_STEPS, MAX_SPECS

    campaign = sub.add_parser("campaign", help="RVE campaigns into the database").add_subparsers(
        dest="campaign_command", required=True, metavar="CAMPAIGN_COMMAND")
    plan = campaign.add_parser("plan", help="enqueue the specs of a preset or a TOML file")
    source = plan.add_mutually_exclusive_group(required=True)
    source.add_argument("--preset", choices=["paper", "paths"],  # campaign.PRESETS (a test)
                        help="paper: the method's 136-RVE grid; paths: 81 RVEs whose strain path "
                             "turns (their stress apart from their fabric)")
    source.add_argument("--file", type=Path,
                        help="campaign TOML (format: docs/formats.md, Campaigns)")
    plan.add_argument("--max-specs", type=int, default=MAX_SPECS,
                      help=f"refuse a campaign of more RVEs (default {MAX_SPECS})")
    plan.add_argument("--max-particles", type=int, default=MAX_PARTICLES,
                      help=f"refuse RVEs of more disks (default {MAX_PARTICLES})")
    plan.add_argument("--max-steps", type=int, default=MAX_RVE_STEPS,
                      help=f"step budget: refuse a campaign whose RVEs are estimated to take "
                           f"more DEM steps each (approach, compression, relaxation cap; "
                           f"default {MAX_RVE_STEPS:,})")
    _db_flag(plan, "SQLite file, created if missing")
    add_json_flag(plan)
    plan.set_defaults(func=cmd_plan)
    run = campaign.add_parser("run", help="run the pending jobs")
    run.add_argument("--workers", type=int, default=None, help="local processes (default: cores)")
    run.add_argument("--scheduler", default=None,
                     help="Dask scheduler address tcp://HOST:PORT ('local': a LocalCluster)")
    run.add_argument("--max-attempts", type=int, default=3,
                     help="tries of a job that fails by itself (default 3); a job whose "
                          "coordinator or worker died is re-queued without counting one")
    run.add_argument("--max-steps", type=int, default=MAX_RVE_STEPS,
                     help=f"step budget of each RVE: a job that would go past this many DEM "
                          f"steps stops and fails (default {MAX_RVE_STEPS:,})")
    run.add_argument("--lease", type=float, default=LEASE_S, metavar="SECONDS",
                     help=f"lease of each running job, renewed every quarter of it; another "
                          f"coordinator takes a job over only after its lease expired "
                          f"(default {LEASE_S:g} s)")
    _db_flag(run)
    add_json_flag(run)
    run.set_defaults(func=cmd_run)
    status = campaign.add_parser("status", help="job counts and failures")
    _db_flag(status)
    add_json_flag(status)
    status.set_defaults(func=cmd_status)

    worker = sub.add_parser("worker", help="start Dask worker processes for a scheduler")
    worker.add_argument("--scheduler", required=True, help="tcp://HOST:PORT")
    worker.add_argument("--nworkers", type=int, default=1,
                        help="worker processes to start (one thread each)")
    add_json_flag(worker, "print one JSON object on stdout (the scheduler, the processes, "
                          "the dask worker command) as the workers start, and nothing else")
    worker.set_defaults(func=cmd_worker)


def _db_flag(p: argparse.ArgumentParser, what: str = "an existing SQLite file") -> None:
    p.add_argument("--db", type=Path, default=None,
                   help=f"{what} (default: $GRAINHEAT_DB or the shipped "
                        "db/data/grainheat.sqlite)")


def _store(args, create: bool = False):
    """The database of ``--db``; only ``campaign plan`` creates one."""
    from grainheat.db.store import Store, default_db_path

    return Store(args.db or default_db_path(), create=create)


def cmd_plan(args: argparse.Namespace) -> dict:
    from .campaign import PRESETS, load_campaign

    if args.max_steps < 1:
        raise ValueError(f"--max-steps: need >= 1, got {args.max_steps}")
    if args.preset:
        campaign = PRESETS[args.preset]
        campaign.check_limits(args.max_specs, args.max_particles)
        campaign.check_step_budget(args.max_steps)
    else:
        campaign = load_campaign(args.file, args.max_specs, args.max_particles, args.max_steps)
    specs = campaign.specs()
    with _store(args, create=True) as store:
        added = store.enqueue(specs, campaign.name)
        return {"campaign": campaign.name, "specs": len(specs), "added": added,
                "already_known": len(specs) - added, "db": str(store.path),
                "counts": store.counts()}


def cmd_run(args: argparse.Namespace) -> dict:
    from tqdm import tqdm

    from .coordinator import run_campaign

    if args.max_attempts < 1:
        raise ValueError(f"--max-attempts: need >= 1, got {args.max_attempts}")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers: need >= 1, got {args.workers}")
    if args.max_steps < 1:
        raise ValueError(f"--max-steps: need >= 1, got {args.max_steps}")
    if not (math.isfinite(args.lease) and args.lease >= 0.2):
        raise ValueError(f"--lease: need a finite number >= 0.2 s, got {args.lease}")
    slots = None if args.scheduler else (args.workers or os.cpu_count() or 1)
    with _store(args) as store:
        counts = store.counts()
        total = sum(counts.values())
        with tqdm(total=total, initial=counts["done"], desc="campaign", unit="rve") as bar, \
                _executor(args) as (executor, where):
            failed_count = [0]

            def progress(n, failed):
                failed_count[0] += int(failed)
                bar.set_postfix(failed=failed_count[0])
                bar.update(n)

            result = run_campaign(store, executor, args.max_attempts, where, progress,
                                  slots=slots, lease_s=args.lease, max_steps=args.max_steps)
        result["db"] = str(store.path)
        return result


@contextmanager
def _executor(args):
    """``make_executor``; a scheduler that cannot be reached (OSError, a timeout) or whose
    address distributed cannot parse (ValueError) is bad input naming the flag."""
    from grainheat.services.executor import make_executor

    with ExitStack() as stack:
        try:
            pair = stack.enter_context(make_executor(args.workers, args.scheduler))
        except (OSError, ValueError) as err:
            raise ValueError(f"--scheduler: cannot reach {args.scheduler} ({err})") from None
        yield pair


def cmd_status(args: argparse.Namespace) -> dict:
    with _store(args) as store:
        return {"db": str(store.path), "counts": store.counts(), "failures": store.failures()}


def cmd_worker(args: argparse.Namespace) -> dict:
    """Replace this process by ``dask worker`` with one thread per process."""
    from grainheat.services.executor import single_thread

    if args.nworkers < 1:
        raise ValueError(f"--nworkers: need >= 1, got {args.nworkers}")
    single_thread()  # the same one-thread set-up as the local processes
    argv = [sys.executable, "-m", "distributed.cli.dask_worker", args.scheduler,
            "--nthreads", "1", "--nworkers", str(args.nworkers), "--no-dashboard"]
    # this process becomes ``dask worker`` (its logs on stderr) and never returns: what
    # --json promises is printed here, before the exec
    if args.json:
        print(json.dumps({"scheduler": args.scheduler, "nworkers": args.nworkers,
                          "nthreads": 1, "command": argv}), flush=True)
    else:
        print(f"grainheat worker: {args.nworkers} process(es) of one thread for "
              f"{args.scheduler}", file=sys.stderr, flush=True)
    os.execv(sys.executable, argv)
    return {}
