"""Write a benchmark's section into its markdown file between its markers."""
from __future__ import annotations

from pathlib import Path


def markers(name: str) -> tuple[str, str]:
    """The ``<!-- name:begin -->`` and ``<!-- name:end -->`` lines of a section."""
    return f"<!-- {name}:begin -->", f"<!-- {name}:end -->"


def replace_section(path: Path, name: str, body: str) -> None:
    """Replace the text between ``<!-- name:begin -->`` and ``<!-- name:end -->``.

    Each marker must occur exactly once in ``path``: a missing pair is not appended (the
    section belongs under its own heading, which only a person can place) and a doubled one
    is refused (the body would land in whichever pair came first)."""
    begin, end = markers(name)
    text = path.read_text()
    counts = text.count(begin), text.count(end)
    if counts != (1, 1):
        raise ValueError(f"{path}: {begin} occurs {counts[0]} times and {end} {counts[1]} "
                         "times; each must occur exactly once")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    path.write_text(f"{head}{begin}\n{body}\n{end}{tail}")


def command(name: str) -> str:
    """The one command that remakes section ``name``."""
    return f".venv/bin/python benchmarks/suite.py {name} --write"
