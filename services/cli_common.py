"""CLI helpers every layer's ``cli.py`` shares (a leaf: it imports nothing of grainheat)."""
from __future__ import annotations

import argparse


def add_json_flag(parser: argparse.ArgumentParser) -> None:
    """``--json``: print one JSON object on stdout and nothing else (DESIGN, Contracts)."""
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object on stdout and nothing else")
