"""Run time against error across the pipeline (issue 12): every stage of
``grainheat bench pareto``, the tables and figures of docs/benchmarks.md (its "pareto"
section).

    python benchmarks/suite.py pareto --write          # ~15 min (six RVE campaigns of 20)
    python benchmarks/suite.py pareto --quick true     # ~30 s, prints only
    python benchmarks/suite.py pareto --write --from-json ANSWER.json   # no runs
"""
from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
from _tables import command

from grainheat.clients.studies.pareto import (
    BASE_SEED,
    RVE_POROSITIES,
    RVE_RATIOS,
    WALL_VARIANTS,
    run_pareto,
)

MARKERS = {"direct": "o", "ann": "s", "delaunay": "^", "quadratic": "D"}


def _panel(ax, points, front, cost, title, xlabel):
    for source, marker in MARKERS.items():
        pts = [p for p in points if p.get("k_source", "dem") == source]
        if pts:
            ax.scatter([p[cost] for p in pts], [p["error_max"] for p in pts], marker=marker,
                       label=f"K: {source}", alpha=0.8)
    if not any("k_source" in p for p in points):
        ax.scatter([p[cost] for p in points], [p["error_max"] for p in points], marker="o")
        for p in points:
            ax.annotate(p["setting"], (p[cost], p["error_max"]), fontsize=6)
    ax.step([p[cost] for p in front], [p["error_max"] for p in front], where="post",
            color="k", lw=1, label="front")
    for bound in (1.0, 2.0):
        ax.axhline(bound, color="grey", ls=":", lw=0.8)
    ax.set_xscale("log")
    from matplotlib.ticker import NullFormatter

    ax.xaxis.set_minor_formatter(NullFormatter())  # minor labels overlap on short ranges
    ax.set_xlabel(xlabel)
    ax.set_ylabel("worst of A, B, mean (%)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7)


def draw(result: dict, folder: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stages = result["stages"]
    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    _panel(axes[0, 0], stages["fvm"]["points"], stages["fvm"]["front"], "online_s",
           "FVM: grids, schemes, steps", "online wall time (s)")
    _panel(axes[0, 1], stages["surrogate"]["points"], stages["surrogate"]["front"],
           "online_s", "K source, 80 × 16", "online wall time (s)")
    if "rve" in stages:
        _panel(axes[1, 0], stages["rve"]["points"], stages["rve"]["front"], "total_s",
               "RVE size and protocol (ANN, quadratic)", "offline + online (s)")
        for p in stages["rve"]["points"]:
            axes[1, 0].annotate(p["database"].replace(" disks, ", "\n"),
                                (p["total_s"], p["error_max"]), fontsize=6)
    dem = stages["dem"]
    ax = axes[1, 1]
    _panel(ax, dem["points"], dem["front"], "online_s",
           f"DEM reference against the explicit model ({dem['horizon_s']:g} s)",
           "frozen-network wall time (s)")
    ax.set_yscale("log")
    ax.set_ylabel("worst of A, B, mean (% of 100 K)")
    fig.tight_layout()
    fig.savefig(folder / "pareto_stages.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    _panel(ax, result["points"], result["front"], "total_s",
           "validation scene: the whole pipeline", "offline (RVEs + fit) + online (s)")
    surrogate = result["with_a_surrogate"]["front"]
    ax.step([p["total_s"] for p in surrogate], [p["error_max"] for p in surrogate],
            where="post", color="k", ls="--", lw=1, label="front with a surrogate")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(folder / "pareto_pipeline.png", dpi=110)
    plt.close(fig)


def _table(points, front, cost):
    on = {(p["stage"], p["setting"], p["k_source"]) for p in front}
    rows = ["| setting | K | A (%) | B (%) | mean (%) | steps | online (s) | offline (s) | "
            "front |", "|---|---|---|---|---|---|---|---|---|"]
    for p in sorted(points, key=lambda p: p[cost]):
        rows.append(f"| {p['setting']} | {p['k_source']} | {p['error_a']:.2f} | "
                    f"{p['error_b']:.2f} | {p['error_mean']:.2f} | {p['steps']} | "
                    f"{p['online_s']:.3f} | {p['offline_s']:.0f} | "
                    f"{'yes' if (p['stage'], p['setting'], p['k_source']) in on else ''} |")
    return rows


def _best(result, cost_name):
    out = []
    for bound in ("1", "2"):
        p = result[f"cheapest_within_{bound}_percent"]
        out.append(f"- cheapest within {bound} % at A, B and the mean ({cost_name}): "
                   + (f"**{p['setting']}, K {p['k_source']}** (online {p['online_s']:.3f} s, "
                      f"offline {p['offline_s']:.0f} s)" if p else "none"))
    return out


def _defaults(result: dict) -> list[str]:
    """The defaults of ``grainheat validate`` against the method's steps, from the FVM stage."""
    from grainheat.clients.scenes.validation.cli import RECOMMENDED_FVM_TOLERANCE as tol

    pts = {(p["setting"], p["k_source"]): p for p in result["stages"]["fvm"]["points"]}
    lines, gaps = [], []
    for source in ("ann", "direct"):
        a = pts.get((f"80 × 16, adaptive {tol:g} K", source))
        m = pts.get(("80 × 16, Euler dt = 1 s", source))
        if a and m:
            lines.append(
                f"  - K {source}: A, B, mean {a['error_a']:.2f} / {a['error_b']:.2f} / "
                f"{a['error_mean']:.2f} % in {a['steps']} steps and {a['online_s']:.3f} s, "
                f"against {m['error_a']:.2f} / {m['error_b']:.2f} / {m['error_mean']:.2f} % in "
                f"{m['steps']} steps and {m['online_s']:.3f} s at the method's dt = 1 s.")
            gaps += [abs(a[k] - m[k]) for k in ("error_a", "error_b", "error_mean")]
    for label, _ in WALL_VARIANTS:  # issue 22: what the graded cells and the wall R buy
        v = pts.get((f"{label}, adaptive {tol:g} K", "direct"))
        if v:
            lines.append(f"  - {label}, adaptive {tol:g} K, K direct: A, B, mean "
                         f"{v['error_a']:.2f} / {v['error_b']:.2f} / {v['error_mean']:.2f} % "
                         f"in {v['online_s']:.3f} s ({v['grid']['cells_y']} cells up).")
    dem = {p["setting"]: p for p in result["stages"]["dem"]["points"]}
    new, old = dem.get("BDF4 error-controlled, 3e-4 K (default)"), dem.get(
        "BDF2 staged (the former default)")
    if new and old:
        lines.append(f"  - The DEM reference (error-controlled BDF4, {new['steps']} steps): "
                     f"{new['error_max']:.4f} % of 100 K from the explicit pipe model in "
                     f"{new['online_s']:.2f} s, against {old['error_max']:.4f} % in "
                     f"{old['online_s']:.2f} s with the former staged BDF2.")
    return [f"The defaults that follow: `grainheat validate` grades the method's grid (80 × 16) "
            f"at the heated wall and holds that wall behind its wall layer's resistance "
            f"(issue 22, method §6; the rows below the first two say what each buys), "
            f"runs its DEM reference with error-controlled BDF4 (3e-4 K per step; on the "
            f"DEM front below), and steps the FVM "
            f"with the controller at {tol:g} K instead of 5000 fixed steps (`--dt 1` gives "
            "the method's). At that tolerance the time step's error is below the model's: the "
            f"errors differ from those at dt = 1 s by at most {max(gaps, default=0):.2f} "
            "%-points:", *lines,
            "", *_rve_reading(result)]


def _rve_reading(result: dict) -> list[str]:
    """What the RVE stage shows, from its points."""
    if "rve" not in result["stages"]:
        return []
    pts = result["stages"]["rve"]["points"]
    within = sorted({p["database"] for p in pts if p["error_max"] <= 1.0
                     and max(p["error_a"], p["error_b"]) <= 1.0})
    ann = {p["database"]: p for p in pts if p["k_source"] == "ann"}
    shipped = next((p for p in result["stages"]["surrogate"]["points"]
                    if p["k_source"] == "ann" and p["setting"] == "80 × 16, Euler dt = 1 s"),
                   None)
    spread = [max(p["error_a"], p["error_b"]) for p in ann.values()]
    out = ["K direct is the cheapest of all, but it needs the packing itself: it is the "
           "method's check, not a way to skip the DEM. With K from a surrogate, the answers "
           "differ more between databases than between FVM settings:"]
    worst_shipped = (f" (the shipped 136-RVE database's ANN: "
                     f"{max(shipped['error_a'], shipped['error_b']):.2f} %)" if shipped else "")
    out.append(f"- with the 20-RVE databases' own ANN the worse of A and B ranges over "
               f"{min(spread):.2f}–{max(spread):.2f} %{worst_shipped};")
    out.append("- within 1 % at A, B and the mean with their ANN or quadratic: "
               + ("; ".join(within) if within else "none") + ";")
    camp = result["campaigns"]

    def mean_of(protocol, key):
        rows = [c for c in camp if c["protocol"] == protocol]
        if key == "r2":
            return float(np.mean([0.5 * (c["validation_r2"]["r2_kxx"]
                                         + c["validation_r2"]["r2_kyy"]) for c in rows]))
        return float(np.mean([c["rve_seconds"] / c["rves"] for c in rows]))

    out.append(f"- per RVE the fast approach costs {mean_of('fast', 's'):.1f} s against "
               f"{mean_of('method', 's'):.1f} s at the method's speed (means over the "
               f"campaigns), with a mean validation R² of {mean_of('fast', 'r2'):.3f} against "
               f"{mean_of('method', 'r2'):.3f};")
    by_name = {(p["database"], p["k_source"]): p for p in pts}
    gaps = []
    for c in camp:
        if c["first_seed"] == BASE_SEED:
            continue
        base = c["database"].split(", seeds from")[0]
        for source in ("ann", "quadratic"):
            a, b = by_name.get((base, source)), by_name.get((c["database"], source))
            if a and b:
                gaps.append((base, source, max(abs(a[k] - b[k]) for k in
                                                ("error_a", "error_b", "error_mean"))))
    if gaps:
        worst = max(g for *_, g in gaps)
        out.append("- the same size and protocol with other seeds (20 other RVEs) moves the "
                   f"errors by up to {worst:.2f} %-points ("
                   + "; ".join(f"{b}, {s}: {g:.2f}" for b, s, g in gaps)
                   + "): that is a 20-RVE database's own sampling error, with its ANN "
                   "fitted to 16 of them, and differences between databases below it say "
                   "nothing about size or protocol.")
    return out


def document(result: dict) -> str:
    stages = result["stages"]
    lines = [
        f"Regenerate: `{command('pareto')}` (about 15 min; "
        "`grainheat bench pareto --quick` runs a subset in about 30 s and is a test).", "",
        "Every point runs the validation scene on the shipped 13 500-disk packing and is scored "
        "by the validation report's three figures, max over time of |T_FVM − T_DEM| / 100 K at "
        "A, at B and for the mean, against the DEM reference (frozen network, staged BDF2). "
        "*Online* is what one scene costs: the FVM run with its K queries (the ANN through the "
        "real service over HTTP), the baselines' evaluation, or for *direct* the homogenization "
        "of the sub-regions, which needs the packing itself. *Offline* is what the surrogate "
        "cost once: the sum of its database's RVE job wall times (core-seconds) and the fit. "
        "The front: the points no other beats in both cost and the worst of the three errors.",
        "",
        "![every stage](figures/pareto_stages.png)", "",
        "![the whole pipeline](figures/pareto_pipeline.png)", "",
        "### Recommended settings", "",
        *_best(result, "offline + online"), *_best(result["online"], "online only"),
        *_best(result["with_a_surrogate"], "offline + online, K from a surrogate"), "",
        *_defaults(result), "",
        "### FVM: grid, scheme and step (K direct and from the ANN)", "",
        *_table(stages["fvm"]["points"], stages["fvm"]["front"], "online_s"), "",
        "### The K source (80 × 16)", "",
        *_table(stages["surrogate"]["points"], stages["surrogate"]["front"], "online_s"), ""]
    if "rve" in stages:
        camp = ["| database | RVEs | failed | RVE core-s | campaign wall (s, 2 workers) | "
                "ANN validation R² (xx, yy) | training (s) |", "|---|---|---|---|---|---|---|"]
        for c in result["campaigns"]:
            r2 = c["validation_r2"]
            camp.append(f"| {c['database']} | {c['rves']} | {c['failed']} | "
                        f"{c['rve_seconds']:.0f} | {c['campaign_wall_s']:.0f} | "
                        f"{r2['r2_kxx']:.3f}, {r2['r2_kyy']:.3f} | {c['training_s']:.1f} |")
        lines += [
            "### RVE size and protocol of the database", "",
            f"Each database is a campaign of {len(RVE_POROSITIES)} target porosities "
            f"({', '.join(f'{e:g}' for e in RVE_POROSITIES)}) × {RVE_RATIOS} wall-speed "
            "ratios (1 to 0) = 20 RVEs, with the method's wall speed all the way or the fast "
            "approach; its own ANN (same training job as the shipped one) and quadratic; the "
            "FVM is the method's (80 × 16, Euler dt = 1 s). The 500-disk campaigns run twice, "
            "with seeds from 1000 and from 5000.", "", *camp, "",
            *_table(stages["rve"]["points"], stages["rve"]["front"], "total_s"), ""]
    dem = stages["dem"]
    rows = ["| frozen-network steps | A (%) | B (%) | mean (%) | max over disks at the end (K) "
            "| steps | wall (s) | front |", "|---|---|---|---|---|---|---|---|"]
    on = {p["setting"] for p in dem["front"]}
    for p in sorted(dem["points"], key=lambda p: p["online_s"]):
        rows.append(f"| {p['setting']} | {p['error_a']:.4f} | {p['error_b']:.4f} | "
                    f"{p['error_mean']:.4f} | {p['max_over_disks_k']:.4f} | {p['steps']} | "
                    f"{p['online_s']:.2f} | {'yes' if p['setting'] in on else ''} |")
    ex = dem["explicit"]
    lines += [
        "### The DEM reference against the explicit pipe model", "",
        f"The explicit pipe model of the coupled DEM (forward Euler at half its stable step, "
        f"{ex['explicit_steps']} steps, {ex['wall_time_s']:.0f} s) over {dem['horizon_s']:g} s, "
        f"sampled at {ex['samples']} times; each frozen-network setting is interpolated to "
        "them. Errors in % of 100 K (so in K) at A, B and for the mean. The explicit model "
        "is the source's DEM heat, not an exact answer: forward Euler is first order, and "
        "near the singular start its own error on single disks reaches tenths of a kelvin "
        "(`tests/rve/test_heating.py`), so differences of 0.01 K are at "
        "the level of both models' step errors.", "", *rows, ""]
    return "\n".join(lines)


@contextmanager
def tiny(particles: int = 400) -> Iterator[None]:
    """Cut ``run_pareto(quick=True)`` to seconds (the smoke run; its figures mean nothing): a
    fresh packing of ``particles`` disks in the paper's box shrunk to their density instead of
    the shipped one, one 40 × 8 FVM setting at dt = 10 s for both FVM stages, and the DEM stage
    over 10 s."""
    import math
    import tempfile

    import grainheat.clients.studies.pareto as study
    import grainheat.services.rve.packing as packings

    base = packings.PackingSpec()
    scale = math.sqrt(particles / base.particles)
    one = [("40 × 8, Euler dt = 10 s", {"nx": 40, "ny": 8, "fvm_dt": 10.0})]
    with tempfile.TemporaryDirectory(prefix="grainheat-pareto-smoke-") as tmp:
        path = Path(tmp) / "packing.h5"
        packings.save_packing(packings.make_packing(packings.PackingSpec(
            particles=particles, width=base.width * scale, height=base.height * scale)), path)
        patches: list[tuple[Any, str, Any]] = [
            (study, "FVM_QUICK", one), (study, "SURROGATE_FVM_QUICK", one),
            (study, "DEM_HORIZON", {**study.DEM_HORIZON, True: 10.0})]
        # wherever run_pareto looks the shipped packing's path up
        patches += [(module, "default_packing_path", lambda: path)
                    for module in (study, packings) if hasattr(module, "default_packing_path")]
        saved = [(module, name, getattr(module, name)) for module, name, _ in patches]
        try:
            for module, name, value in patches:
                setattr(module, name, value)
            yield
        finally:
            for module, name, value in saved:
                setattr(module, name, value)


def measure(figures: Path | None = None, quick: bool = False, smoke: bool = False,
            json_out: Path | None = None, from_json: Path | None = None) -> str:
    """Every stage (``quick``: ``grainheat bench pareto --quick``'s subset; ``smoke``: that
    cut to seconds); ``json_out``: also save the whole answer there; ``from_json``: the
    section and figures from a saved answer, no runs."""
    if from_json is not None:
        result = json.loads(from_json.read_text())
    elif smoke:
        with tiny():
            result = run_pareto(quick=True)
    else:
        result = run_pareto(quick=quick, progress=lambda label: print(label, flush=True))
    if json_out is not None:
        json_out.write_text(json.dumps(result, indent=1, default=float))
    if figures is not None:
        draw(result, figures)
    return document(result)


if __name__ == "__main__":
    from suite import script_main

    script_main("pareto")
