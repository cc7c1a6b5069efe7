"""``grainheat bench serve``: the client's view of the service on loopback."""
from __future__ import annotations

import argparse


def register_bench(bench: argparse._SubParsersAction) -> None:
    from grainheat.services.cli_common import add_json_flag

    b = bench.add_parser("serve", help="the service on loopback: round trips and throughput "
                                       "against in-process evaluation")
    b.add_argument("--repeats", type=int, default=200,
                   help="round trips per batch size (the median and p99 are of these)")
    b.add_argument("--seconds", type=float, default=5.0, help="concurrent-load duration")
    add_json_flag(b)
    b.set_defaults(func=cmd_bench_serve)


def cmd_bench_serve(args: argparse.Namespace) -> dict:
    from .bench import run_serve_benchmark

    return run_serve_benchmark(args.repeats, args.seconds)
