"""Sampled mutation testing with cosmic-ray (issue 27): the tool makes every mutant of one
module, we run a random sample of them (seeded) against the tests a developer would expect to
catch them, and print the survivors with their diffs for BENCHMARKS.md.

    python .ci/mutation_sample.py services/stepping.py tests/test_stepping.py \
        tests/stepping --sample 60 --seed 27 --json out/mutants_stepping.json
    python .ci/mutation_sample.py services/stepping.py tests/test_stepping.py \
        tests/stepping --rerun out/mutants_stepping.json  # its survivors, against new tests

Why cosmic-ray and not mutmut: mutmut 3 copies the tree into ``mutants/`` and imports it from
there, but our editable install maps ``grainheat.*`` onto the fixed folders by a finder with a
fixed table (setup.py), so the copy would never be imported; and it wraps every function in a
trampoline, which numba's ``@njit`` cannot compile, choosing tests by its own coverage of the
whole suite. cosmic-ray edits one file on disk per mutant and runs whatever test command it is
given (our per-module selection); a mutated file has a new mtime, so numba's ``cache=True``
recompiles a mutated kernel instead of loading the cached one.

It never edits the working tree: the module's package folder (``services/``) is copied to a
throw-away tree that a ``PYTHONPATH`` shim puts ahead of the editable install
(``grainheat/services`` the copy; ``grainheat/clients`` and ``grainheat/db`` links to the real
ones), and cosmic-ray mutates the copy. So other work on the tree (and the suite) can run
meanwhile. It lives in ``.ci/``, not ``benchmarks/``: every script there is a suite entry
whose smoke run is part of the tests, and cosmic-ray is not a test dependency (install it
with ``pip install cosmic-ray``). ``benchmarks/mutants.py`` stays: its mutants are the
hand-chosen ones at places the first round tested, which one module's sample does not replace.
"""
from __future__ import annotations

import argparse
import json
import random
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from cosmic_ray.work_db import WorkDB, use_db
from cosmic_ray.work_item import WorkerOutcome, WorkResult

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("services", "clients", "db")


def shim(work: Path, package: str) -> Path:
    """``work/shim/grainheat/<package>`` a copy, the other packages links; returns the shim."""
    top = work / "shim" / "grainheat"
    top.mkdir(parents=True)
    for name in PACKAGES:
        if name == package:
            shutil.copytree(ROOT / name, top / name,
                            ignore=shutil.ignore_patterns("__pycache__", "data"))
            if (ROOT / name / "data").exists():  # shipped data stays the real one
                (top / name / "data").symlink_to(ROOT / name / "data")
        else:
            (top / name).symlink_to(ROOT / name)
    return work / "shim"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("module", help="a file under services/, clients/ or db/")
    p.add_argument("tests", nargs="+", help="the test files or folders that guard it")
    p.add_argument("--sample", type=int, default=40, help="mutants run (of all it makes)")
    p.add_argument("--seed", type=int, default=27)
    p.add_argument("--timeout", type=float, default=120.0, help="s per mutant's test run")
    p.add_argument("--json", type=Path, default=None, help="write the results here")
    p.add_argument("--rerun", type=Path, default=None,
                   help="run only the survivors of this --json file (the same operator, "
                        "place and occurrence) instead of a sample")
    args = p.parse_args(argv)
    package = Path(args.module).parts[0]
    assert package in PACKAGES, args.module
    with tempfile.TemporaryDirectory(prefix="grainheat-mut-") as tmp:
        work = Path(tmp)
        path = shim(work, package)
        target = path / "grainheat" / args.module
        tests = " ".join(str(ROOT / t) for t in args.tests)
        command = (f"env PYTHONPATH={path} {sys.executable} -m pytest {tests} -x -q -n 0 "
                   "-p no:cacheprovider")
        config = work / "cr.toml"
        config.write_text(
            "[cosmic-ray]\n"
            f'module-path = "{target}"\n'
            f"timeout = {args.timeout}\n"
            "excluded-modules = []\n"
            f'test-command = "{command}"\n'
            "[cosmic-ray.distributor]\n"
            'name = "local"\n')
        session = work / "session.sqlite"
        cr = [str(Path(sys.executable).parent / "cosmic-ray")]
        subprocess.run([*cr, "init", str(config), str(session)], check=True, cwd=ROOT)
        if args.rerun:
            wanted = {(r["operator"], r["line"], r["col"], r["occurrence"]) for r in
                      json.loads(args.rerun.read_text())["results"] if r["outcome"] == "survived"}
            total = _keep(session, lambda spec: (spec.operator_name, *spec.start_pos,
                                                 spec.occurrence) in wanted)
            print(f"{args.module}: {total} mutants made, the {len(wanted)} survivors of "
                  f"{args.rerun} rerun", flush=True)
        else:
            total = _sample(session, args.sample, args.seed)
            print(f"{args.module}: {total} mutants made, {args.sample} sampled (seed "
                  f"{args.seed})", flush=True)
        subprocess.run([*cr, "baseline", str(config)], check=True, cwd=ROOT)
        subprocess.run([*cr, "exec", str(config), str(session)], check=True, cwd=ROOT)
        rows = _results(session)
    killed = [r for r in rows if r["outcome"] != "survived"]
    survivors = [r for r in rows if r["outcome"] == "survived"]
    print(f"{len(rows)} run: {len(killed)} killed, {len(survivors)} survived")
    for r in survivors:
        print(f"--- survived: {r['operator']} at line {r['line']}\n{r['diff']}")
    if args.json:
        args.json.write_text(json.dumps({"module": args.module, "made": total,
                                         "sample": args.sample, "seed": args.seed,
                                         "results": rows}, indent=1))
    return 0


def _sample(session: Path, n: int, seed: int) -> int:
    """Keep ``n`` random work items pending (drawn from them in the order of their place in
    the file, so a seed draws the same mutants of the same file); mark the others skipped.
    Returns how many there are."""
    with use_db(str(session), WorkDB.Mode.open) as db:
        places = sorted((*item.mutations[0].start_pos, item.mutations[0].operator_name,
                         item.mutations[0].occurrence) for item in db.work_items)
    chosen = set(random.Random(seed).sample(places, min(n, len(places))))
    return _keep(session, lambda spec: (*spec.start_pos, spec.operator_name,
                                        spec.occurrence) in chosen)


def _keep(session: Path, wanted) -> int:
    """Mark skipped every work item whose mutation ``wanted(spec)`` does not want."""
    with use_db(str(session), WorkDB.Mode.open) as db:
        items = list(db.work_items)
        for item in items:
            if not wanted(item.mutations[0]):
                db.set_result(item.job_id, WorkResult(worker_outcome=WorkerOutcome.SKIPPED))
    return len(items)


def _results(session: Path) -> list[dict]:
    out = []
    with use_db(str(session), WorkDB.Mode.open) as db:
        items = {item.job_id: item for item in db.work_items}
        for job, result in db.results:
            if result.worker_outcome == WorkerOutcome.SKIPPED:
                continue
            spec = items[job].mutations[0]
            out.append({"job": job, "operator": spec.operator_name,
                        "line": spec.start_pos[0], "col": spec.start_pos[1],
                        "occurrence": spec.occurrence,
                        "worker": result.worker_outcome.value,
                        "outcome": (result.test_outcome.value if result.test_outcome
                                    else "killed"),  # an exception/abnormal exit: caught
                        "diff": result.diff or ""})
    return sorted(out, key=lambda r: r["line"])


if __name__ == "__main__":
    sys.exit(main())
