"""Does the fast approach change the microstructure? The SPEC protocol (walls at the mean
radius per second all the way) against the fast approach (walls at ``--approach-speed``
while the packing is loose), for 500-disk isotropic RVEs at η = 0.10, 0.13, 0.18 and 10
seeds each: means of (K̃xx + K̃yy)/2 and of f with their standard errors, the spreads, and
the wall times.

    python benchmarks/rve_fast_approach.py --write        # ~2-6 min on 2 processes
    python benchmarks/rve_fast_approach.py --approach-speed 0.1 --no-quench   # the variant
                                                          # whose K came out 1-38 % low

Verdict per row: the means agree when |Δ| ≤ 2 standard errors of the difference (Welch),
the spreads when their ratio lies within the two-sided 95 % F bounds for 9 and 9 degrees
of freedom (0.25 … 4.03).
"""
from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

from _tables import replace_section

ROOT = Path(__file__).resolve().parents[1]
TARGETS = (0.10, 0.13, 0.18)
F_BOUNDS_9_9 = (1 / 4.026, 4.026)  # F(0.975; 9, 9): the spread ratio's 95 % range


def one(job: tuple[float, int, float | None, bool]) -> dict:
    from grainheat.services.rve.protocol import ProtocolSettings, RveSpec, run_rve

    target, seed, speed, quench = job
    spec = RveSpec(particles=500, porosity=target, seed=seed,
                   protocol=ProtocolSettings(approach_speed=speed, approach_quench=quench))
    t0 = time.perf_counter()
    s = run_rve(spec).summary()
    k = s["conductivity_dimensionless"]
    return {"target": target, "seed": seed, "fast": speed is not None,
            "k": 0.5 * (k["xx"] + k["yy"]), "f": s["f"], "porosity": s["porosity"],
            "converged": s["converged"], "steps": s["steps"],
            "seconds": time.perf_counter() - t0}


def _summary(values: list[float]) -> tuple[float, float, float]:
    """(mean, standard error, standard deviation)."""
    sd = statistics.stdev(values)
    return statistics.fmean(values), sd / len(values) ** 0.5, sd


def compare(runs: list[dict]) -> list[dict]:
    rows = []
    for target in TARGETS:
        for quantity in ("k", "f"):
            spec = [r[quantity] for r in runs if r["target"] == target and not r["fast"]]
            fast = [r[quantity] for r in runs if r["target"] == target and r["fast"]]
            (ms, es, ss), (mf, ef, sf) = _summary(spec), _summary(fast)
            error = (es**2 + ef**2) ** 0.5
            ratio = (sf / ss) ** 2
            rows.append({"target": target, "quantity": quantity, "spec_mean": ms,
                         "spec_se": es, "spec_sd": ss, "fast_mean": mf, "fast_se": ef,
                         "fast_sd": sf, "difference_in_se": (mf - ms) / error,
                         "variance_ratio": ratio,
                         "means_agree": abs(mf - ms) <= 2 * error,
                         "spreads_agree": F_BOUNDS_9_9[0] <= ratio <= F_BOUNDS_9_9[1]})
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--approach-speed", type=float, default=0.05, help="m/s")
    parser.add_argument("--no-quench", action="store_true",
                        help="leave the disks moving when the fast approach ends")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--write", action="store_true")
    args = parser.parse_args()
    from grainheat.services.executor import make_executor
    from grainheat.services.rve.protocol import RveSpec, run_rve

    run_rve(RveSpec(particles=60, porosity=0.13))  # compile (or load) the kernels once
    jobs = [(t, s, v, not args.no_quench) for t in TARGETS for s in range(1, args.seeds + 1)
            for v in (None, args.approach_speed)]
    t0 = time.perf_counter()
    with make_executor(args.workers) as (pool, _):
        runs = list(pool.map(one, jobs))
    elapsed = time.perf_counter() - t0
    rows = compare(runs)
    times = {label: statistics.median(r["seconds"] for r in runs
                                      if r["target"] == 0.13 and r["fast"] == fast)
             for label, fast in (("spec", False), ("fast", True))}
    result = {"rows": rows, "median_seconds_at_0.13": times, "elapsed_s": elapsed,
              "approach_speed": args.approach_speed, "seeds": args.seeds,
              "all_converged": all(r["converged"] for r in runs), "runs": runs}
    print(json.dumps({k: v for k, v in result.items() if k != "runs"}, indent=1))
    if args.write:
        replace_section(ROOT / "BENCHMARKS.md", "rve-fast-approach", "\n".join(table(result)))


def table(result: dict) -> list[str]:
    lines = [f"500 disks, isotropic, {result['seeds']} seeds per row; SPEC = walls at the mean "
             f"radius per second all the way; fast = {result['approach_speed']} m/s until the "
             "box porosity is max(0.23, target + 0.1). Mean ± standard error (sd).", "",
             "| η | quantity | SPEC | fast | Δ / se | variance ratio | agree |",
             "|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        name = "(K̃xx+K̃yy)/2" if r["quantity"] == "k" else "f"
        agree = "yes" if r["means_agree"] and r["spreads_agree"] else (
            "means" if r["means_agree"] else "spreads" if r["spreads_agree"] else "no")
        lines.append(f"| {r['target']:.2f} | {name} | {r['spec_mean']:.4f} ± "
                     f"{r['spec_se']:.4f} ({r['spec_sd']:.4f}) | {r['fast_mean']:.4f} ± "
                     f"{r['fast_se']:.4f} ({r['fast_sd']:.4f}) | "
                     f"{r['difference_in_se']:+.2f} | {r['variance_ratio']:.2f} | {agree} |")
    t = result["median_seconds_at_0.13"]
    lines += ["", f"Median wall time of one RVE at η = 0.13 (2 processes at once on 2 cores): "
              f"SPEC {t['spec']:.1f} s, fast {t['fast']:.1f} s ({t['spec'] / t['fast']:.1f}×). "
              f"All {len(result['runs'])} RVEs converged: {result['all_converged']}. "
              f"The whole comparison took {result['elapsed_s'] / 60:.1f} min."]
    return lines


if __name__ == "__main__":
    main()
