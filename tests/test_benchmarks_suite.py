"""The benchmark suite (benchmarks/suite.py): every section of BENCHMARKS.md and
docs/benchmarks.md is written by exactly one registry entry, under its own markers, and every
entry's smoke run (the benchmark's own code at a size of seconds) completes with a table and
leaves the repository as it found it."""
from __future__ import annotations

import hashlib
import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.append(str(ROOT / "benchmarks"))  # the registry; the smoke runs are processes

import suite  # noqa: E402

MARKER = re.compile(r"^<!-- ([A-Za-z0-9_-]+):(begin|end) -->$", re.M)
TARGETS = (suite.BENCHMARKS_MD, suite.DOCS_MD)
# what a smoke run must not touch: the sections, the docs and their figures, the code
GUARDED = ("BENCHMARKS.md", "README.md", "docs", "services", "clients", "db", "benchmarks")


def markers(target: str) -> Counter:
    return Counter(MARKER.findall((ROOT / target).read_text()))


def test_every_entry_writes_one_section_of_its_own():
    for e in suite.ENTRIES:
        assert e.target in TARGETS, e.name
        found = markers(e.target)
        assert (found[e.marker, "begin"], found[e.marker, "end"]) == (1, 1), \
            f"{e.name}: its markers must occur exactly once each in {e.target}"
        text = e.path.read_text()
        begin, end = (f"<!-- {e.marker}:{k} -->" for k in ("begin", "end"))
        assert text.index(begin) < text.index(end), e.name
    assert len({e.marker for e in suite.ENTRIES}) == len(suite.ENTRIES)


@pytest.mark.parametrize("target", TARGETS)
def test_every_section_belongs_to_an_entry(target):
    mine = {e.marker for e in suite.ENTRIES if e.target == target}
    found = markers(target)
    orphans = sorted({name for name, _ in found} - mine)
    assert not orphans, f"{target}: sections no entry writes: {orphans}"
    doubled = sorted(f"{name}:{kind}" for (name, kind), n in found.items() if n != 1)
    assert not doubled, f"{target}: markers not exactly once: {doubled}"


@pytest.mark.parametrize("target", TARGETS)
def test_every_table_lies_in_a_section(target):
    """Tables are measured, not typed: each lies between the markers of the entry that
    writes it."""
    inside, outside = None, []
    for number, line in enumerate((ROOT / target).read_text().splitlines(), 1):
        m = MARKER.match(line)
        if m:
            inside = m.group(1) if m.group(2) == "begin" else None
        elif line.startswith("|---") and inside is None:
            outside.append(number)
    assert not outside, f"{target}: tables outside any section at lines {outside}"


def test_each_section_names_its_suite_command():
    text = {t: (ROOT / t).read_text() for t in TARGETS}
    for e in suite.ENTRIES:
        assert e.command in text[e.target], f"{e.name}: `{e.command}` not in {e.target}"
    top = text[suite.BENCHMARKS_MD].split("\n## ", 1)[0]  # the list above the first section
    for e in suite.ENTRIES:
        if e.target == suite.BENCHMARKS_MD:
            assert e.command in top, f"{e.name}: not in BENCHMARKS.md's list of commands"


def test_every_benchmark_script_is_registered():
    modules = {e.module for e in suite.ENTRIES}
    scripts = {p.stem for p in (ROOT / "benchmarks").glob("*.py")} - {"suite", "_tables"}
    assert scripts == modules, (f"not registered: {sorted(scripts - modules)}; "
                                f"no such script: {sorted(modules - scripts)}")


def test_the_smoke_options_are_the_entries_own():
    for e in suite.ENTRIES:
        unknown = set(e.smoke) - set(e.options())
        assert not unknown, f"{e.name}: measure() has no options {sorted(unknown)}"


def _git(*args: str) -> list[str]:
    out = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=True)
    return [line for line in out.stdout.splitlines() if line]


def snapshot() -> dict[str, str]:
    """sha256 of every tracked file under GUARDED, and of every untracked one git does not
    ignore (a smoke run must not add files either)."""
    paths = _git("ls-files", "--", *GUARDED) + _git("ls-files", "--others",
                                                     "--exclude-standard", "--", *GUARDED)
    out = {}
    for path in paths:
        file = ROOT / path
        out[path] = hashlib.sha256(file.read_bytes()).hexdigest() if file.is_file() else "gone"
    return out


@pytest.mark.parametrize("name", list(suite.REGISTRY))
def test_smoke_run(name):
    """``suite.py NAME --smoke`` in its own process, as a user runs it."""
    before = snapshot()
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "suite.py"), name,
                           "--smoke"], cwd=ROOT, capture_output=True, text=True, timeout=600)
    after = snapshot()
    assert done.returncode == 0, f"{name}'s smoke run failed:\n{done.stderr[-3000:]}"
    changed = sorted(p for p in before.keys() | after.keys() if before.get(p) != after.get(p))
    assert not changed, f"the smoke run of {name} changed or made {changed}"
    assert re.search(r"^\|.*\|\n\|(---\|)+$", done.stdout, re.M), \
        f"{name}: its smoke run printed no markdown table:\n{done.stdout[-1500:]}"
