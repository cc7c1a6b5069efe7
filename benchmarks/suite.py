"""Every benchmark of this repository in one registry, and the one way to run them.

Each entry names the section it writes (the ``<!-- name:begin -->`` … ``<!-- name:end -->``
pair in BENCHMARKS.md or docs/benchmarks.md, the entry's name), the module whose
``measure(**options) -> str`` makes that section's markdown, the figures a ``--write`` also
puts in docs/figures, the external programs it runs beside grainheat (left out, and the
section says so, where they are not installed) and the options of its smoke run: the same
code at a size of seconds, which writes nothing in the repository. An entry may name other
files (``also``) whose section of the same marker a ``--write`` fills with the same body.

    python benchmarks/suite.py --list                       # the entries
    python benchmarks/suite.py NAME --write                 # remake NAME's section (full size)
    python benchmarks/suite.py NAME                         # full size, print only
    python benchmarks/suite.py NAME --repeats 5 --write     # one entry, an option changed
    python benchmarks/suite.py [NAME ...] --smoke           # tiny, print only (no NAME: all)

An option's value is JSON (``--steps 2000``, ``--dts "[1, 10]"``, ``--quick true``) or else
a string; a folder or file option takes a path.
"""
from __future__ import annotations

import argparse
import importlib
import inspect
import json
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
if str(HERE) not in sys.path:  # the benchmarks import each other by their file names
    sys.path.insert(0, str(HERE))

from _tables import command, replace_section  # noqa: E402

BENCHMARKS_MD = "BENCHMARKS.md"
DOCS_MD = "docs/benchmarks.md"
FIGURES = ROOT / "docs" / "figures"
LMP, FOAM, CHROMIUM = "lmp (LAMMPS)", "laplacianFoam (OpenFOAM)", "chromium"


@dataclass(frozen=True)
class Entry:
    name: str  # also the section's marker
    module: str  # benchmarks/<module>.py, with measure(**options) -> str
    target: str  # BENCHMARKS_MD or DOCS_MD, relative to the repository
    full: str  # what a full run costs
    smoke: dict[str, Any] = field(default_factory=dict)  # measure's options of the smoke run
    needs: tuple[str, ...] = ()  # external programs; without them their part is left out
    figures: tuple[str, ...] = ()  # files a --write puts in docs/figures (measure(figures=))
    also: tuple[str, ...] = ()  # other files whose section of the same marker a --write fills

    @property
    def marker(self) -> str:
        return self.name

    @property
    def path(self) -> Path:
        return ROOT / self.target

    @property
    def command(self) -> str:
        return command(self.name)

    def measure(self) -> Callable[..., str]:
        return importlib.import_module(self.module).measure

    def options(self) -> dict[str, inspect.Parameter]:
        """measure's options and their defaults (the full size), but ``figures``."""
        return {k: p for k, p in inspect.signature(self.measure()).parameters.items()
                if k != "figures"}

    def run(self, write: bool = False, figures: Path | None = None, **options: Any) -> str:
        """The section's markdown at full size (or ``options``). ``write``: into its target
        between its markers, and its figures into docs/figures; else figures go to
        ``figures`` (None: none are drawn)."""
        if self.figures:
            options["figures"] = FIGURES if write else figures
        body = self.measure()(**options)
        if write:
            replace_section(self.path, self.marker, body)
            for other in self.also:
                replace_section(ROOT / other, self.marker, body)
        return body

    def run_smoke(self) -> str:
        """The smoke run: seconds, its figures drawn into a temporary folder, nothing
        written in the repository."""
        with tempfile.TemporaryDirectory(prefix=f"grainheat-smoke-{self.name}-") as tmp:
            return self.run(write=False, figures=Path(tmp) if self.figures else None,
                            **self.smoke)


ENTRIES: tuple[Entry, ...] = (
    # ---- BENCHMARKS.md
    Entry("dem-throughput", "dem_throughput", BENCHMARKS_MD, "~1 min (3 × 445 815 steps, "
          "LAMMPS ~30 s each)", {"repeats": 1, "steps": 2000}, needs=(LMP,)),
    Entry("heat-frozen", "heat_frozen", BENCHMARKS_MD, "~1.5 min (13 500 disks, 5000 s)",
          {"particles": 300, "end": 50.0, "dts": (5.0, 25.0), "reference_dt": 1.0}),
    Entry("rve-cost", "rve_cost", BENCHMARKS_MD, "~20 s (3 RVEs of 500 disks)",
          {"seeds": 1, "particles": 60}),
    Entry("campaign-workers", "campaign_workers", BENCHMARKS_MD, "~1.5 min (8 RVEs, twice)",
          {"particles": 40, "rves": 2, "workers": (1, 2)}),
    Entry("fvm-baseline", "fvm_baseline", BENCHMARKS_MD, "~15 s (5 × 5000 steps)",
          {"repeats": 1, "end": 100.0}, needs=(FOAM,)),
    Entry("fvm-scaling", "fvm_scaling", BENCHMARKS_MD, "~1 min (up to 10⁶ cells)",
          {"sizes": ((20, 4),), "steps": 2, "space": (8, 16), "times": (100.0, 50.0),
           "end": 200.0}),
    Entry("surrogate-baselines", "surrogate_baselines", BENCHMARKS_MD, "~5 s",
          {"points": 1000, "repeats": 1}),
    Entry("serve", "serve", BENCHMARKS_MD, "~30 s (grainheat bench serve)",
          {"repeats": 5, "seconds": 0.5}),
    Entry("serve-hot-path", "serve_hot_path", BENCHMARKS_MD, "~15 s",
          {"items": 1000, "repeats": 1, "batch": 16, "calls": 5}),
    Entry("docs-offline", "docs_offline", BENCHMARKS_MD, "~15 s", {"budget_ms": 1000},
          needs=(CHROMIUM,), figures=("service_docs_offline.png",)),
    Entry("validation-heat-steps", "validation_heat_steps", BENCHMARKS_MD,
          "~1 min (13 500 disks, 5000 s)",
          {"end": 10.0, "tolerances": (0.05,), "refine": 2, "particles": 150}),
    Entry("validation-protocol", "validation_protocol", BENCHMARKS_MD,
          "~12 min (five 13 500-disk packings, kept in out/validation_protocol)",
          {"particles": 100, "seeds": (1,), "speeds": (0.02, 0.05), "directory": None,
           "checks": False}),
    Entry("lammps-packing", "lammps_packing", BENCHMARKS_MD,
          "~3.5 min (3000 disks: LAMMPS ~2.5 min, grainheat's DEM on the same layout, "
          "homogenize and validate on both)",
          {"particles": 60, "ours": False, "directory": None, "extrapolate_steps": 0},
          needs=(LMP,),
          also=("docs/validation_peer.md",)),
    Entry("mutants", "mutants", BENCHMARKS_MD, "~10 min (41 mutants, each its tests)",
          {"dry": True}),
    Entry("rve-fast-approach", "rve_fast_approach", BENCHMARKS_MD,
          "~2-6 min (60 RVEs of 500 disks on 2 processes)",
          {"seeds": 2, "targets": (0.13,), "particles": 60, "workers": 1}),
    Entry("fvm-adaptive", "fvm_adaptive", BENCHMARKS_MD, "~30 s",
          {"end": 100.0, "slab_end": 100.0, "reference_dt": 0.5}),
    Entry("fvm-evolution", "fvm_evolution", BENCHMARKS_MD, "~1 min (800 × 160 cells)",
          {"cases": (((20, 4), 30.0),)}),
    Entry("startup", "startup", BENCHMARKS_MD, "~15 s (4 runs of each command)",
          {"runs": 1, "end": 100.0}),
    Entry("busy", "busy", BENCHMARKS_MD, "~2 min (validate and 8 test files, 3 runs each "
          "quiet and beside a busy core)",
          {"runs": 1, "validate": False, "tests": ("tests/test_stepping.py",)}),
    # ---- docs/benchmarks.md
    Entry("pareto", "pareto", DOCS_MD, "~15 min (six RVE campaigns of 20)", {"smoke": True},
          figures=("pareto_stages.png", "pareto_pipeline.png")),
    Entry("stress-dem", "stress_dem", DOCS_MD, "~1 min",
          {"fractions": (0.1, 1.2), "physical": 20, "factors": (1.0, 30.0), "seeds": (1, 2),
           "particles": 40, "overlaps": (0.3, 0.8), "heat_dts": (1.0, 1000.0)},
          figures=("stress_dem.png",)),
    Entry("stress-fvm", "stress_fvm", DOCS_MD, "~5 s",
          {"n": 8, "steps": 5, "dts": (1e-3, 1e3), "contrasts": (1.0, 1e8),
           "anisotropy": (1.0, 1e3), "rho": (0.0, 0.999)}, figures=("stress_fvm.png",)),
    Entry("stress-service", "stress_service", DOCS_MD,
          "~85 s (60 s of load, then the trickle-socket and big-body attacks)",
          {"seconds": 1.0, "clients": 1, "spawn_s": 1.5, "pool": 16, "trickle_sockets": 40,
           "big_bodies": 2, "big_items": 100_000},
          figures=("stress_service.png",)),
    Entry("stress-surrogate", "stress_surrogate", DOCS_MD, "~10 s",
          {"rays": 4, "points": 13}, figures=("stress_surrogate.png",)),
    Entry("peers", "peers_side_by_side", DOCS_MD, "~2 min (with LAMMPS and OpenFOAM)",
          {"repeats": 1, "steps": 2000, "end": 100.0, "fvm_repeats": 1}, needs=(LMP, FOAM)),
)
REGISTRY: dict[str, Entry] = {e.name: e for e in ENTRIES}


def _value(raw: str, default: Any) -> Any:
    """An option's value from the command line: JSON (lists become tuples) or a string; a
    path where the default is one or the option names a folder or file."""
    if isinstance(default, Path):
        return Path(raw)
    try:
        value = json.loads(raw)
    except json.JSONDecodeError:
        return raw

    def tuples(v: Any) -> Any:
        return tuple(tuples(x) for x in v) if isinstance(v, list) else v

    return tuples(value)


def parse_options(entry: Entry, args: Sequence[str]) -> dict[str, Any]:
    """``--key value`` pairs (or ``--key=value``) for ``entry``'s measure."""
    known = entry.options()
    out: dict[str, Any] = {}
    items = list(args)
    while items:
        flag = items.pop(0)
        if not flag.startswith("--"):
            raise SystemExit(f"{entry.name}: expected --option value, got {flag!r}")
        key, _, raw = flag[2:].partition("=")
        key = key.replace("-", "_")
        if key not in known:
            raise SystemExit(f"{entry.name} has no option --{key.replace('_', '-')}; its "
                             "options: " + ", ".join(
                                 f"--{k.replace('_', '-')} (default {p.default!r})"
                                 for k, p in known.items()))
        if not raw:
            if not items:
                raise SystemExit(f"--{key.replace('_', '-')} needs a value")
            raw = items.pop(0)
        default = known[key].default
        path_like = key in {"directory", "anchors", "study", "db", "model", "json_out",
                            "from_json"}
        out[key] = Path(raw) if path_like and raw != "null" else _value(raw, default)
    return out


def listing() -> str:
    lines = ["| name | writes | full run | smoke | needs |", "|---|---|---|---|---|"]
    for e in ENTRIES:
        smoke = ", ".join(f"{k}={v!r}" for k, v in e.smoke.items()) or "as is"
        lines.append(f"| {e.name} | {e.target} ({e.marker}" + (f"; {', '.join(e.figures)}"
                                                                 if e.figures else "")
                     + f") | {e.full} | {smoke} | {', '.join(e.needs) or '—'} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0] if __doc__ else None,
        epilog="Options after the names go to the one entry named: --list shows them.")
    parser.add_argument("names", nargs="*", metavar="NAME", help="entries (default: all)")
    how = parser.add_mutually_exclusive_group()
    how.add_argument("--write", action="store_true", help="full size, into the section")
    how.add_argument("--smoke", action="store_true", help="tiny, print only")
    parser.add_argument("--list", action="store_true", help="the entries and their options")
    args, rest = parser.parse_known_args(argv)
    if args.list:
        print(listing())
        for e in ENTRIES if not args.names else [REGISTRY[n] for n in args.names]:
            try:
                shown = ", ".join(f"--{k.replace('_', '-')} {p.default!r}"
                                  for k, p in e.options().items())
            except Exception as err:  # a module that does not import: say so, list the rest
                shown = f"(benchmarks/{e.module}.py does not import: {err})"
            print(f"\n{e.name}: {shown}")
        return
    unknown = [n for n in args.names if n not in REGISTRY]
    if unknown:
        parser.error(f"no entry {', '.join(unknown)}; entries: {', '.join(REGISTRY)}")
    chosen = [REGISTRY[n] for n in args.names] if args.names else list(ENTRIES)
    if rest and (len(chosen) != 1 or args.smoke):
        parser.error("options go to exactly one named entry (and not with --smoke)")
    options = parse_options(chosen[0], rest) if rest else {}
    failed = []
    for e in chosen:
        size = "smoke" if args.smoke else "options " + ", ".join(
            f"{k}={v!r}" for k, v in options.items()) if options else "full size"
        print(f"## {e.name} → {e.target} ({size}{', written' if args.write else ''})",
              flush=True)
        t0 = time.perf_counter()
        try:
            body = e.run_smoke() if args.smoke else e.run(args.write, **options)
        except Exception as err:  # report and go on with the next entry
            if len(chosen) == 1:
                raise
            failed.append(e.name)
            print(f"FAILED: {type(err).__name__}: {err}", flush=True)
            continue
        print(body)
        print(f"({e.name}: {time.perf_counter() - t0:.1f} s)\n", flush=True)
    if failed:
        raise SystemExit(f"failed: {', '.join(failed)}")


def script_main(name: str) -> None:
    """A benchmark's own command line: ``python benchmarks/X.py [--write] [--option V]``."""
    main([name, *sys.argv[1:]])


if __name__ == "__main__":
    main()
