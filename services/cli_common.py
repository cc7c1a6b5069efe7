"""CLI helpers every layer's ``cli.py`` shares (a leaf: it imports nothing of grainheat)."""
from __future__ import annotations

import argparse


def add_json_flag(parser: argparse.ArgumentParser) -> None:
    """``--json``: print one JSON object on stdout and nothing else (DESIGN, Contracts)."""
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object on stdout and nothing else")


class Report(dict):
    """A command's result that also sets the exit code (e.g. 1 when a check found
    problems); the dispatcher prints it as any result, then exits with ``exit_code``."""

    def __init__(self, data: dict, exit_code: int = 0):
        super().__init__(data)
        self.exit_code = exit_code
