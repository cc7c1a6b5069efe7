"""``grainheat``: one console script, one subcommand per component.

Every command function returns a dict; with ``--json`` that dict is the only thing printed on
stdout, as one JSON object (DESIGN.md, Contracts). Logs and progress bars go to stderr.
"""
from __future__ import annotations

import sys

if "serve" in sys.argv[1:3]:
    # a process that will serve holds SIGHUP before it imports anything heavy: one that
    # arrives while the commands load becomes serve's first reload
    from grainheat.services.hangups import hold_hangups

    hold_hangups()

import argparse  # noqa: E402
import json  # noqa: E402
import logging  # noqa: E402
from collections.abc import Callable  # noqa: E402

from grainheat.services.cli_common import Parser, brief, jsonable, version  # noqa: E402

Command = Callable[[argparse.Namespace], dict]


def build_parser() -> argparse.ArgumentParser:
    from grainheat.clients.api import cli as api_cli
    from grainheat.clients.fvm import cli as fvm_cli
    from grainheat.clients.scenes import bed_map, uniform_bed
    from grainheat.clients.scenes.validation import cli as validation_cli
    from grainheat.clients.studies import cli as studies_cli
    from grainheat.db import cli as db_cli
    from grainheat.services.inference import cli as inference_cli
    from grainheat.services.rve import cli as rve_cli
    from grainheat.services.training import cli as training_cli
    from grainheat.services.worker import cli as worker_cli

    parser = Parser(
        prog="grainheat",
        description="Data-driven continuum–discrete heat conduction through granular media.",
        epilog="Each command's flags: grainheat COMMAND --help. File formats (scene, campaign,\n"
               "packing): docs/formats.md; from a packing of your own to the continuum answer,\n"
               "from Python: docs/tutorial.md.")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logs on stderr")
    parser.add_argument("--version", action="version", version=f"grainheat {version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    rve_cli.register(sub)
    rve_cli.register_homogenize(sub)
    studies_cli.register(sub)
    bench = sub.add_parser("bench", help="benchmarks").add_subparsers(
        dest="bench_command", required=True, metavar="BENCH")
    rve_cli.register_bench(bench)
    fvm_cli.register(sub, bench)
    bed_map.register(uniform_bed.register(sub))
    validation_cli.register(sub)
    studies_cli.register_bench(bench)
    worker_cli.register(sub)
    db_cli.register(sub)
    training_cli.register(sub)
    inference_cli.register(sub)
    api_cli.register_bench(bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        stream=sys.stderr, format="%(levelname)s %(name)s: %(message)s")
    for noisy in ("httpx", "httpcore", "onnxscript", "onnx_ir", "distributed"):
        logging.getLogger(noisy).setLevel(logging.DEBUG if args.verbose else logging.WARNING)
    try:
        result = args.func(args)
    except ValueError as err:  # bad input: ParameterError, SceneError, ... (exit code 2)
        print(f"grainheat: error: {brief(str(err))}", file=sys.stderr)
        return 2
    except RecursionError as err:  # a RuntimeError, but the code's: too deep an input
        if args.verbose:
            raise
        print(f"grainheat: internal error: RecursionError: {brief(str(err))} (run with -v "
              "for the traceback)", file=sys.stderr)
        return 1
    except RuntimeError as err:
        print(f"grainheat: failed: {brief(str(err))}", file=sys.stderr)
        return 1
    except (FileNotFoundError, FileExistsError, IsADirectoryError, NotADirectoryError,
            PermissionError) as err:  # a path the user gave: bad input, named by the error
        print(f"grainheat: error: {err.strerror}: {brief(str(err.filename))}", file=sys.stderr)
        return 2
    except OSError as err:  # the system's (a full disk, a lost connection)
        print(f"grainheat: failed: {brief(str(err))}", file=sys.stderr)
        return 1
    except MemoryError as err:
        print(f"grainheat: failed: out of memory ({err}); the size limits of each command "
              "are in its --help", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("grainheat: interrupted", file=sys.stderr)
        return 130
    except Exception as err:  # noqa: BLE001 - a bug: one line, the traceback with -v
        if args.verbose:
            raise
        print(f"grainheat: internal error: {type(err).__name__}: {brief(str(err))} (run with "
              "-v for the traceback)", file=sys.stderr)
        return 1
    if getattr(args, "json", False):
        print(json.dumps(result, default=jsonable))
    else:  # a command may register a summary of its own (``set_defaults(human=...)``)
        print((getattr(args, "human", None) or format_human)(result))
    return getattr(result, "exit_code", 0)  # a Report (services.cli_common) sets its own


def format_human(result: dict, indent: int = 0) -> str:
    lines = []
    for key, value in result.items():
        if isinstance(value, dict):
            lines.append(" " * indent + f"{key}:")
            lines.append(format_human(value, indent + 2))
        elif key == "warnings" and isinstance(value, list) and value:  # one per line
            lines.append(" " * indent + f"{key}:")
            lines.extend(" " * indent + f"  - {item}" for item in value)
        elif isinstance(value, float):
            lines.append(" " * indent + f"{key}: {value:.6g}")
        else:
            lines.append(" " * indent + f"{key}: {value}")
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
