"""Run time against error on the validation scene (issue 12, the FVM stage): every setting
of ``grainheat bench pareto``, the table and the figure in docs/benchmarks.md.

    python benchmarks/pareto.py --write        # ~3 min
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from grainheat.clients.scenes.validation.pareto import run_pareto

ROOT = Path(__file__).resolve().parents[1]
FIGURE = ROOT / "docs" / "figures" / "pareto_fvm.png"


def figure(result: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for source, marker in (("direct", "o"), ("ann", "s")):
        pts = [p for p in result["points"] if p["k_source"] == source]
        ax.scatter([p["fvm_time_s"] for p in pts], [p["error_max"] for p in pts],
                   marker=marker, label=f"K: {source}", alpha=0.8)
    front = result["front"]
    ax.step([p["fvm_time_s"] for p in front], [p["error_max"] for p in front], where="post",
            color="k", lw=1, label="front")
    for bound in (1.0, 2.0):
        ax.axhline(bound, color="grey", ls=":", lw=0.8)
    ax.set_xscale("log")
    ax.set_xlabel("FVM wall time (s, 5000 s of heating)")
    ax.set_ylabel("worst of A, B, mean: max |T_FVM − T_DEM| / 100 K (%)")
    ax.set_title("validation scene: run time against error")
    ax.legend()
    fig.tight_layout()
    fig.savefig(FIGURE, dpi=120)
    plt.close(fig)


def document(result: dict) -> str:
    rows = ["| setting | K | A (%) | B (%) | mean (%) | steps | FVM wall (s) | front |",
            "|---|---|---|---|---|---|---|---|"]
    front = {(p["setting"], p["k_source"]) for p in result["front"]}
    for p in sorted(result["points"], key=lambda p: p["fvm_time_s"]):
        rows.append(f"| {p['setting']} | {p['k_source']} | {p['error_a']:.2f} | "
                    f"{p['error_b']:.2f} | {p['error_mean']:.2f} | {p['steps']} | "
                    f"{p['fvm_time_s']:.3f} | "
                    f"{'yes' if (p['setting'], p['k_source']) in front else ''} |")
    best = {b: result[f"cheapest_within_{b}_percent"] for b in ("1", "2")}
    verdict = [f"- Cheapest within {b} % at A, B and the mean: "
               + (f"**{p['setting']}, K {p['k_source']}** ({p['fvm_time_s']:.3f} s)" if p
                  else "none") for b, p in best.items()]
    refused = [f"- Refused: {r['setting']}: {r['reason']}" for r in result["refused"]]
    return "\n".join([
        "# Run time against error (issue 12)", "",
        "Regenerate: `cd benchmarks && ../.venv/bin/python pareto.py --write` (about 3 min; "
        "`grainheat bench pareto --quick` runs three of the settings).", "",
        "## The validation scene: FVM settings and K sources", "",
        "Each setting runs the validation scene on the shipped 13 500-disk packing against its "
        "DEM reference (frozen network, staged BDF2). Errors are the three figures of the "
        "validation report (max over time of |T_FVM − T_DEM| / 100 K); the wall time is the "
        "FVM's (5000 s of heating, K from the field or from the service over HTTP).", "",
        "![error against time](figures/pareto_fvm.png)", "", *rows, "", *verdict, *refused,
        "",
        "Reading the table: with K from direct homogenization, on 80 × 16 cells, Euler "
        "at dt = 5 s and the controller at any of its three tolerances keep A and B at their "
        "dt = 1 s values; at dt = 20 and 100 s the time step's own error adds to them. Finer "
        "grids lower the mean's error, which the first seconds set on a coarse grid, at many "
        "times the cost. With the ANN's K no setting brings A and B within 1 %: the (η, f) "
        "closure's extra error (docs/validation.md) does not shrink with the FVM's "
        "resolution.", "",
        "The defaults of `grainheat validate` stay the method's (80 × 16, implicit Euler, "
        "dt = 1 s): this front covers the FVM stage only, and the cheaper settings it finds "
        "(Euler at 5 s, the controller at 0.1 K with 40× fewer steps) are one flag away "
        "(`--tolerance`).", "",
        "## Not measured yet", "",
        "- the database's RVE size (200, 500, 1000 disks) and protocol, the Delaunay and "
        "quadratic surrogates, the DEM reference's own step and tolerance;",
        "- the stability stress campaign (DEM, FVM, service, surrogate off its data) and the "
        "peers side by side.", ""])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--write", action="store_true")
    args = parser.parse_args()
    result = run_pareto(quick=args.quick, progress=lambda label: print(label, flush=True))
    print(json.dumps({k: v for k, v in result.items() if k != "points"}, indent=1))
    if args.write:
        figure(result)
        (ROOT / "docs" / "benchmarks.md").write_text(document(result))


if __name__ == "__main__":
    main()
