"""Does the fast approach change the microstructure? The SPEC protocol (walls at the mean
radius per second all the way) against the fast approach (walls at ``--approach-speed``
while the packing is loose), for 500-disk isotropic RVEs at η = 0.10, 0.13, 0.18 and 10
seeds each: means of (K̃xx + K̃yy)/2 and of f with their standard errors, the spreads, and
the wall times.

    python benchmarks/suite.py rve-fast-approach --write      # ~2-6 min on 2 processes
    python benchmarks/suite.py rve-fast-approach --approach-speed 0.1 --quench false
                                                   # the variant whose K came out 1-38 % low

Verdict per row: the means agree when |Δ| ≤ 2 standard errors of the difference (Welch),
the spreads when their ratio lies within the two-sided 95 % F bounds for seeds − 1 and
seeds − 1 degrees of freedom (0.25 … 4.03 for 10 seeds).
"""
from __future__ import annotations

import statistics
import time

TARGETS = (0.10, 0.13, 0.18)


def f_bounds(seeds: int) -> tuple[float, float]:
    """The two-sided 95 % range of the ratio of two variances of ``seeds`` values each
    (F(0.975; seeds − 1, seeds − 1): 0.25 … 4.03 for 10)."""
    from scipy.stats import f

    upper = float(f.ppf(0.975, seeds - 1, seeds - 1))
    return 1.0 / upper, upper


def one(job: tuple[int, float, int, float | None, bool]) -> dict:
    from grainheat.services.rve.protocol import ProtocolSettings, RveSpec, run_rve

    particles, target, seed, speed, quench = job
    spec = RveSpec(particles=particles, porosity=target, seed=seed,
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


def compare(runs: list[dict], targets: tuple[float, ...], seeds: int) -> list[dict]:
    bounds = f_bounds(seeds)
    rows = []
    for target in targets:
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
                         "spreads_agree": bounds[0] <= ratio <= bounds[1]})
    return rows


def measure(seeds: int = 10, targets: tuple[float, ...] = TARGETS, particles: int = 500,
            approach_speed: float = 0.05, quench: bool = True, workers: int = 2) -> str:
    """``quench`` false: leave the disks moving when the fast approach ends."""
    from grainheat.services.executor import make_executor
    from grainheat.services.rve.protocol import RveSpec, run_rve

    run_rve(RveSpec(particles=60, porosity=0.13))  # compile (or load) the kernels once
    jobs = [(particles, t, s, v, quench) for t in targets for s in range(1, seeds + 1)
            for v in (None, approach_speed)]
    t0 = time.perf_counter()
    with make_executor(workers) as (pool, _):
        runs = list(pool.map(one, jobs))
    elapsed = time.perf_counter() - t0
    middle = targets[len(targets) // 2]  # 0.13 of the three
    times = {label: statistics.median(r["seconds"] for r in runs
                                      if r["target"] == middle and r["fast"] == fast)
             for label, fast in (("spec", False), ("fast", True))}
    return "\n".join(table({"rows": compare(runs, targets, seeds), "median_seconds": times,
                            "middle": middle, "elapsed_s": elapsed, "particles": particles,
                            "approach_speed": approach_speed, "seeds": seeds,
                            "workers": workers,
                            "all_converged": all(r["converged"] for r in runs), "runs": runs}))


def table(result: dict) -> list[str]:
    lines = [f"{result['particles']} disks, isotropic, {result['seeds']} seeds per row; SPEC = "
             "walls at the mean radius per second all the way; fast = "
             f"{result['approach_speed']} m/s until the box porosity is max(0.23, target + "
             "0.1). Mean ± standard error (sd).", "",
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
    t = result["median_seconds"]
    lines += ["", f"Median wall time of one RVE at η = {result['middle']:.2f} "
              f"({result['workers']} processes at once on 2 cores): "
              f"SPEC {t['spec']:.1f} s, fast {t['fast']:.1f} s ({t['spec'] / t['fast']:.1f}×). "
              f"All {len(result['runs'])} RVEs converged: {result['all_converged']}. "
              f"The whole comparison took {result['elapsed_s'] / 60:.1f} min."]
    return lines


if __name__ == "__main__":
    from suite import script_main

    script_main("rve-fast-approach")
