"""The main job and the tests on a machine that is doing something else (issue 23).

``grainheat validate --json`` (warm: one untimed run first, so numba's cache and the files are
loaded) and a representative subset of the test suite (:data:`TESTS`, ``python -m pytest -q
-x``: the whole suite takes ~5 min and builds a wheel), each timed quiet and with a busy
loop on the other core (``python -c 'while True: pass'`` pinned there with
``os.sched_setaffinity``; the timed command itself is not pinned, as a user's is not), the
two conditions alternating run by run, in one process. For validate also its own JSON: the
total of its stages and the DEM heat stage. The ratio busy / quiet is of the medians of the
same run, which is what a shared machine can compare.

    python benchmarks/suite.py busy --write
"""
from __future__ import annotations

import contextlib
import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TESTS = ("tests/test_stepping.py", "tests/rve/test_heating.py", "tests/dem/test_heat.py",
         "tests/fvm/test_exact_answers.py", "tests/fvm/test_solver.py",
         "tests/fvm/test_adaptive.py", "tests/validation/test_sampling.py",
         "tests/validation/test_subregions.py")
BUSY = "while True: pass"


def _grainheat() -> list[str]:
    """The console script beside this interpreter (what a user runs), else ``-m``."""
    script = Path(sys.executable).with_name("grainheat")
    return [str(script)] if script.exists() else [sys.executable, "-m",
                                                  "grainheat.clients.cli"]


@contextlib.contextmanager
def busy_core() -> Iterator[str]:
    """A busy loop on the last core this process may use (its only core on a one-core
    machine), for the duration; yields where it runs, in words."""
    cores = sorted(os.sched_getaffinity(0))
    proc = subprocess.Popen([sys.executable, "-c", BUSY])
    try:
        if len(cores) > 1:
            os.sched_setaffinity(proc.pid, {cores[-1]})
        time.sleep(0.3)  # running before the clock starts
        yield f"core {cores[-1]} of {len(cores)}"
    finally:
        proc.kill()
        proc.wait()


def _timed(cmd: list[str]) -> tuple[float, str]:
    t0 = time.perf_counter()
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if out.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({out.returncode}):\n{out.stderr[-2000:]}")
    return wall, out.stdout


def _load() -> str:
    try:
        return Path("/proc/loadavg").read_text().split()[0]
    except OSError:
        return "unknown"


def measure(runs: int = 3, validate: bool = True, tests: tuple[str, ...] = TESTS,
            packing: str | None = None) -> str:
    """``runs`` of each command in each condition, alternating quiet and busy; ``validate``
    False leaves the main job out; ``packing``: validate's ``--packing``."""
    commands: list[tuple[str, list[str]]] = []
    if validate:
        extra = ["--packing", str(packing)] if packing else []
        commands.append(("`grainheat validate --json` (warm)",
                         [*_grainheat(), "validate", "--json", *extra]))
    if tests:
        commands.append((f"`python -m pytest -q -x` on {len(tests)} test file"
                         + ("s" if len(tests) > 1 else ""),
                         [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider",
                          *tests]))
    load = _load()
    rows: dict[tuple[str, str], list[tuple[float, dict]]] = {}
    where = "—"
    for label, cmd in commands:
        _timed(cmd)  # warm: numba's cache, the files, the service's imports
        for _ in range(runs):
            for condition in ("quiet", "busy"):
                with contextlib.ExitStack() as stack:
                    if condition == "busy":
                        where = stack.enter_context(busy_core())
                    wall, stdout = _timed(cmd)
                stages = json.loads(stdout)["wall_time_s"] if "validate" in cmd else {}
                rows.setdefault((label, condition), []).append((wall, stages))
    lines = [f"{os.cpu_count()} cores; the busy loop on {where}; load average before: {load}.",
             "Medians of the runs (fastest – slowest); busy / quiet of the medians.", "",
             "| command | condition | runs | wall (s) | its total (s) | its DEM heat (s) "
             "| busy / quiet |", "|---|---|---|---|---|---|---|"]
    for label, _ in commands:
        quiet = statistics.median(w for w, _ in rows[label, "quiet"])
        for condition in ("quiet", "busy"):
            got = rows[label, condition]
            walls = [w for w, _ in got]
            median = statistics.median(walls)

            def stage(key: str, got=got) -> str:
                values = [s[key] for _, s in got if key in s]
                return f"{statistics.median(values):.2f}" if values else "—"

            lines.append(f"| {label} | {condition} | {len(walls)} | {median:.2f} "
                         f"({min(walls):.2f} – {max(walls):.2f}) | {stage('total')} | "
                         f"{stage('dem_heat')} | "
                         f"{'—' if condition == 'quiet' else f'{median / quiet:.2f}'} |")
    return "\n".join(lines)


if __name__ == "__main__":
    from suite import script_main

    script_main("busy")
