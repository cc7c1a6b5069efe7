"""The validation report: figures (the source's Figs. 10–20) and ``validation.md``.

Everything here is drawn from the result of :func:`.scene.run_validation`; nothing is
computed that the JSON does not also hold, except the curves themselves.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from grainheat.services.cli_common import jsonable
from grainheat.services.rve.vtk import write_particles

from .scene import OUTPUT_TIMES, TEMPERATURE_SCALE, ReportArrays

RUN_LABELS = {"without_ml": "FVM without ML (direct K)", "with_ml": "FVM with ML (service)"}
RUN_STYLES = {"without_ml": dict(color="tab:blue", ls="--"),
              "with_ml": dict(color="tab:red", ls=":")}


def _disks(ax, packing, values=None, cmap="inferno", vmin=0.0, vmax=100.0):
    from matplotlib.collections import EllipseCollection  # noqa: PLC0415 (the plots extra)

    d = 2 * packing.radius
    coll = EllipseCollection(d, d, np.zeros_like(d), units="xy", offsets=packing.position,
                             offset_transform=ax.transData, linewidths=0)
    if values is None:
        coll.set_facecolor("0.55")
    else:
        coll.set_array(values)
        coll.set_cmap(cmap)
        coll.set_clim(vmin, vmax)
    ax.add_collection(coll)
    w = packing.walls
    ax.set_xlim(w[0], w[1])
    ax.set_ylim(w[2], w[3])
    ax.set_aspect("equal")
    return coll


def _map(ax, fig, table, extent, title, cmap="viridis", fmt="{:.3f}", vmin=None, vmax=None,
         unit=""):
    """A sub-region table drawn over the box with its values written in; ``unit``: the colour
    bar's label (the quantity and its unit)."""
    im = ax.imshow(table, origin="lower", extent=extent, cmap=cmap, aspect="equal",
                   vmin=vmin, vmax=vmax)
    rows, cols = table.shape
    for r in range(rows):
        for c in range(cols):
            x = extent[0] + (c + 0.5) * (extent[1] - extent[0]) / cols
            y = extent[2] + (r + 0.5) * (extent[3] - extent[2]) / rows
            ax.text(x, y, fmt.format(table[r, c]), ha="center", va="center", fontsize=6,
                    color="w")
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x (m)", fontsize=8)
    ax.set_ylabel("y (m)", fontsize=8)
    fig.colorbar(im, ax=ax, shrink=0.8, label=unit)


def figure_packing(path: Path, packing, maps, result) -> Path:
    """Fig. 10–11: the packing with its sub-region grid, and the maps of η and f."""
    import matplotlib.pyplot as plt  # noqa: PLC0415 (the plots extra)

    w, h = packing.spec.width, packing.spec.height
    extent = (0, w, 0, h)
    fig, axes = plt.subplots(3, 1, figsize=(10, 7.2))
    _disks(axes[0], packing)
    for x in maps.x_edges:
        axes[0].axvline(x, color="k", lw=0.6)
    for y in maps.y_edges:
        axes[0].axhline(y, color="k", lw=0.6)
    for name, (px, py) in result["probes_m"].items():
        axes[0].plot(px, py, "o", color="gold", ms=5, mec="k")
        axes[0].annotate(name, (px, py), xytext=(4, 4), textcoords="offset points",
                         fontsize=8, color="k", weight="bold")
    axes[0].set_title(f"reference packing: {packing.n} disks, mean porosity "
                      f"{maps.porosity.mean():.4f}, 10 × 2 sub-regions, probes A and B",
                      fontsize=9)
    _map(axes[1], fig, maps.porosity, extent, "porosity η per sub-region", fmt="{:.3f}",
         unit="η (–)")
    _map(axes[2], fig, maps.scalar_fabric, extent, "fabric f = Fxx − Fyy per sub-region",
         cmap="coolwarm", fmt="{:+.3f}", vmin=-0.1, vmax=0.1, unit="f (–)")
    fig.suptitle("Figs. 10–11 — the reference packing, its sub-regions and their η and f",
                 fontsize=10)
    for ax in axes:
        ax.set_xlabel("x (m)", fontsize=8)
        ax.set_ylabel("y (m)", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def figure_conductivity(path: Path, packing, maps, ml_k, inside) -> Path:
    """Fig. 15: K per sub-region, directly homogenized and from the service, W/(m·K)."""
    import matplotlib.pyplot as plt  # noqa: PLC0415 (the plots extra)

    k = packing.spec.material.conductivity
    extent = (0, packing.spec.width, 0, packing.spec.height)
    direct = k * maps.conductivity
    lo = float(min(direct[..., :2].min(), ml_k[..., :2].min()))
    hi = float(max(direct[..., :2].max(), ml_k[..., :2].max()))
    fig, axes = plt.subplots(3, 2, figsize=(12, 5.6))
    unit = "K (W/(m·K))"
    _map(axes[0, 0], fig, direct[..., 0], extent, "Kxx direct (Eq. 17)", fmt="{:.1f}",
         vmin=lo, vmax=hi, unit=unit)
    _map(axes[0, 1], fig, direct[..., 1], extent, "Kyy direct (Eq. 17)", fmt="{:.1f}",
         vmin=lo, vmax=hi, unit=unit)
    _map(axes[1, 0], fig, ml_k[..., 0], extent, "Kxx from the service", fmt="{:.1f}",
         vmin=lo, vmax=hi, unit=unit)
    _map(axes[1, 1], fig, ml_k[..., 1], extent, "Kyy from the service", fmt="{:.1f}",
         vmin=lo, vmax=hi, unit=unit)
    _map(axes[2, 0], fig, direct[..., 2], extent, "Kxy direct (neglected by the surrogate)",
         cmap="coolwarm", fmt="{:+.2f}", vmin=-2, vmax=2, unit=unit)
    _map(axes[2, 1], fig, inside.astype(float), extent,
         "inside the surrogate's validity region (1) or not (0)", cmap="Greys_r",
         fmt="{:.0f}", vmin=0, vmax=1, unit="inside (1) / outside (0)")
    fig.suptitle("Fig. 15 — conductivity per sub-region, directly homogenized and from the "
                 "service", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def figure_dem_maps(path: Path, packing, heat) -> Path:
    """Fig. 12: DEM disk temperatures at 500 s and 1000 s."""
    import matplotlib.pyplot as plt  # noqa: PLC0415 (the plots extra)

    fig, axes = plt.subplots(2, 1, figsize=(10, 4.6))
    for ax, t in zip(axes, (500.0, 1000.0)):
        coll = _disks(ax, packing, heat.snapshots[t])
        ax.set_title(f"Fig. 12 — DEM disk temperatures, t = {t:g} s", fontsize=9)
        ax.set_xlabel("x (m)", fontsize=8)
        ax.set_ylabel("y (m)", fontsize=8)
        fig.colorbar(coll, ax=ax, shrink=0.8, label="T (K)")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def figure_fvm_maps(path: Path, packing, runs, grid) -> Path:
    """Fig. 18: FVM temperature maps at 500 s and 1000 s, without and with ML."""
    import matplotlib.pyplot as plt  # noqa: PLC0415 (the plots extra)

    extent = (0, packing.spec.width, 0, packing.spec.height)
    fig, axes = plt.subplots(2, 2, figsize=(12, 3.6))
    for col, name in enumerate(("without_ml", "with_ml")):
        for row, t in enumerate((500.0, 1000.0)):
            ax = axes[row, col]
            im = ax.imshow(runs[name]["arrays"]["fields"][t], origin="lower", extent=extent,
                           cmap="inferno", vmin=0, vmax=100, aspect="equal")
            ax.set_title(f"Fig. 18 — {RUN_LABELS[name]}, t = {t:g} s", fontsize=8)
            ax.set_xlabel("x (m)", fontsize=8)
            ax.set_ylabel("y (m)", fontsize=8)
            fig.colorbar(im, ax=ax, shrink=0.8, label="T (K)")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def _worst_probe(err: dict) -> float:
    """The largest error at A or B over the runs, %."""
    return max(max(e["A"], e["B"]) for e in err.values())


def figure_time(path: Path, dem_times, dem_series, runs, errors) -> Path:
    """Figs. 16–17: mean temperature and the probes A and B against time, and the
    differences FVM − DEM in % of 100 K."""
    import matplotlib.pyplot as plt  # noqa: PLC0415 (the plots extra)

    fig, axes = plt.subplots(2, 3, figsize=(13, 6), sharex=True)
    for col, key in enumerate(("mean", "A", "B")):
        ax = axes[0, col]
        ax.plot(dem_times, dem_series[key], color="k", lw=1.8, label="DEM (frozen network)")
        for name, run in runs.items():
            arr = run["arrays"]
            series = arr["mean"] if key == "mean" else arr["probes"][key]
            ax.plot(arr["times"], series, lw=1.3, label=RUN_LABELS[name], **RUN_STYLES[name])
            diff = 100 * (arr["sampled"][key] - arr["dem_sampled"][key]) / TEMPERATURE_SCALE
            axes[1, col].plot(arr["compared_times"], diff, lw=1.1,
                              label=f"{RUN_LABELS[name]}: max {errors[name][key]:.2f} %",
                              **RUN_STYLES[name])
        ax.set_title("mean temperature" if key == "mean" else f"probe {key}", fontsize=9)
        ax.set_ylabel("T (K)")
        axes[1, col].axhline(0, color="0.6", lw=0.6)
        axes[1, col].set_ylabel("(T_FVM − T_DEM) / 100 K (%)")
        axes[1, col].set_xlabel("t (s)")
        axes[1, col].legend(fontsize=7)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Figs. 16–17 — mean temperature and probes A and B against time, DEM and "
                 "FVM, and their differences", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def figure_profiles(path: Path, dem_fields, runs, grid, profiles) -> Path:
    """Figs. 19–20: vertical profiles through A and B, horizontal profiles at mid-height and
    at the height of A and B; DEM cell means (markers) against the FVM (lines)."""
    import matplotlib.pyplot as plt  # noqa: PLC0415 (the plots extra)

    fig, axes = plt.subplots(2, 2, figsize=(12, 8))
    colors = dict(zip(OUTPUT_TIMES, ("tab:purple", "tab:green", "tab:orange", "tab:brown")))
    for ax, (name, (rows, cols)) in zip(axes.ravel(), profiles.items()):
        vertical = name.startswith("vertical")
        coord = grid.yc if vertical else grid.xc
        for t in OUTPUT_TIMES:
            ax.plot(coord, dem_fields[t][rows, cols], "o", ms=3, color=colors[t],
                    label=f"DEM {t:g} s")
            for run_name, run in runs.items():
                ax.plot(coord, run["arrays"]["fields"][t][rows, cols], lw=1,
                        color=colors[t], ls=RUN_STYLES[run_name]["ls"])
        ax.set_title(f"{name} (lines: -- without ML, ··· with ML)", fontsize=9)
        ax.set_xlabel("y (m)" if vertical else "x (m)")
        ax.set_ylabel("T (K)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Figs. 19–20 — temperature profiles, DEM cell means (markers) against the "
                 "FVM (lines)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def write_report(out: Path, result: dict, arrays: ReportArrays, packing) -> dict:
    """``out/validation.md``, ``out/validation.json`` and ``out/figures/validation_*.png``."""
    import matplotlib  # noqa: PLC0415 (the plots extra)

    matplotlib.use("Agg")
    figures = Path(out) / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    maps, heat, runs, grid = arrays.maps, arrays.heat, arrays.runs, arrays.grid
    files = {
        "packing": figure_packing(figures / "validation_packing.png", packing, maps, result),
        "conductivity": figure_conductivity(figures / "validation_conductivity.png", packing,
                                            maps, arrays.ml_k, arrays.inside),
        "dem_maps": figure_dem_maps(figures / "validation_dem_maps.png", packing, heat),
        "fvm_maps": figure_fvm_maps(figures / "validation_fvm_maps.png", packing, runs, grid),
        "time": figure_time(figures / "validation_time.png", arrays.dem_times,
                            arrays.dem_series, runs, result["errors_percent"]),
        "profiles": figure_profiles(figures / "validation_profiles.png", arrays.dem_fields,
                                    runs, grid, arrays.profiles),
    }
    # the packing and its DEM temperatures for ParaView (every output time, K; a disk with no
    # contact stays at 0 K and is flagged); not committed with docs/ (.gitignore): remade here
    files["particles"] = write_particles(
        Path(out) / "validation_particles.vtu", packing.position, packing.radius,
        active=heat.active, **{f"temperature_{t:g}s_K": heat.snapshots[float(t)]
                               for t in OUTPUT_TIMES})
    summary_path = Path(out) / "validation.json"
    summary_path.write_text(json.dumps(result, indent=1, default=jsonable) + "\n")
    md = Path(out) / "validation.md"
    md.write_text(markdown(result, {k: Path(v).relative_to(out) for k, v in files.items()
                                    if k != "particles"}, out))
    return {"report": str(md), "summary": str(summary_path),
            **{k: str(v) for k, v in files.items()}}


def _model_text(r: dict) -> str:
    m = r["model"]
    cov = m.get("uncertainty")
    text = (f"`{Path(m['path']).name}`, inputs {', '.join(m['inputs'])}, trained on RVEs "
            f"measured by the {m.get('homogenization', 'hull')} rule")
    if cov:
        text += (f"; its σ held {100 * cov['within_1sd']:.0f} % of the held-out test RVEs "
                 f"within ±1σ and {100 * cov['within_2sd']:.0f} % within ±2σ")
    return text


def _band_text(r: dict) -> str:
    u = r.get("uncertainty")
    if not u:
        return "- The model gives no σ: no band."
    if "band_percent" not in u:
        return f"- No band of the surrogate's σ: {u.get('reason', 'unavailable')}."
    b, inside = u["band_percent"], u["dem_inside_at_worst_time"]
    return (f"- **The band of the surrogate's σ** (σ {u['sigma_percent_of_k']['kxx']:.1f} % of "
            f"Kxx, {u['sigma_percent_of_k']['kyy']:.1f} % of Kyy; {u['method']}): half-width "
            f"{b['A']:.2f} % at A, {b['B']:.2f} % at B, {b['mean']:.2f} % for the mean (max over "
            "time); the DEM lies inside it at the time of the largest error at "
            + ", ".join(f"{q} {'yes' if inside[q] else 'no'}" for q in ("A", "B", "mean"))
            + " (inside over " + ", ".join(f"{100 * u['dem_inside_fraction'][q]:.0f} %"
                                            for q in ("A", "B", "mean"))
            + " of the compared times). The σ is the RVE-to-RVE scatter at a point; the "
              "packing's squares differ from the RVEs by a common offset as well, which a "
              "band of independent scatter does not hold.")


def write_suite(out: Path, suite: dict, command: str) -> dict:
    """``out/validation_suite.md`` (the suite's three error readings side by side, and the
    σ band per packing) and ``validation_suite.json``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    views = (("errors_percent", "max over all times"),
             ("errors_percent_resolved", "after one cell's diffusion time"),
             ("errors_percent_at_output_times", "at the output times 500/1000/2000/5000 s"))
    head = ["packing", "σyy/σxx"] + [f"{run}: {q} {label}" for label, run in
                                     (("", "without ML"), ("", "with ML"))
                                     for q in ("A", "B", "mean")]
    parts = [f"# The validation scene on the suite of packings\n\nMade by `{command}` with the "
             f"model `{suite['model']}`: |T_FVM − T_DEM| / 100 K in %, three readings. "
             "The scene, the packings and the method: docs/validation.md, docs/method.md §6.\n"]
    for view, label in views:
        rows = [head]
        for row in suite["suite"]:
            e, ratio = row[view], row["wall_stress_ratio_yy_xx"]
            rows.append([f"`{row['packing']}`", "" if ratio is None else f"{ratio:.2f}"]
                        + [f"{e[run][q]:.2f}" for run in ("without_ml", "with_ml")
                           for q in ("A", "B", "mean")])
        w = suite["worst_" + view.replace("errors_", "")]
        rows.append(["**worst**", ""] + [f"**{w[run][q]:.2f}**" for run in
                                         ("without_ml", "with_ml") for q in ("A", "B", "mean")])
        parts.append(f"## {label[0].upper() + label[1:]}\n\n{_table(rows)}\n")
    bands = [["packing", "σ/K (Kxx, Kyy) %", "band A / B / mean %",
              "DEM inside the band at the worst time (A, B, mean)"]]
    for row in suite["suite"]:
        u = row.get("uncertainty")
        if u and "band_percent" in u:
            inside = u["dem_inside_at_worst_time"]
            bands.append([f"`{row['packing']}`", "{:.1f}, {:.1f}".format(
                u["sigma_percent_of_k"]["kxx"], u["sigma_percent_of_k"]["kyy"]),
                " / ".join(f"{u['band_percent'][q]:.2f}" for q in ("A", "B", "mean")),
                ", ".join("yes" if inside[q] else "no" for q in ("A", "B", "mean"))])
    if len(bands) > 1:
        parts.append("## The band of the surrogate's σ\n\nThe FVM with every sub-region's K "
                     "at K + σ and at K − σ (together: the widest reading); the band's "
                     "half-width, max over time.\n\n" + _table(bands) + "\n")
    (out / "validation_suite.md").write_text("\n".join(parts))
    (out / "validation_suite.json").write_text(json.dumps(suite, indent=1) + "\n")
    return {"report": str(out / "validation_suite.md"),
            "json": str(out / "validation_suite.json")}


def _table(rows: list[list[str]]) -> str:
    head = "| " + " | ".join(rows[0]) + " |\n|" + "---|" * len(rows[0]) + "\n"
    return head + "".join("| " + " | ".join(r) + " |\n" for r in rows[1:])


def fvm_stepping(r: dict) -> str:
    """How the FVM stepped: "implicit Euler dt = 1 s (5000 steps)" or the controller's."""
    run = r["fvm"]["without_ml"]
    steps = run["stepping"]["steps"]
    if run["scheme"].startswith("adaptive"):
        tol = run["scheme"].split(",", 1)[1].strip()
        return (f"error-controlled implicit Euler (extrapolated, local error ≤ {tol} per "
                f"step, {steps} steps)")
    name = {"euler": "implicit Euler", "bdf2": "BDF2"}.get(run["scheme"], run["scheme"])
    return f"{name} dt = {r['grid']['dt_s']:g} s ({steps} steps)"


def dem_stepping(dem: dict) -> str:
    """How the DEM heat stepped, in words: its stages, or its controller's steps."""
    if dem["steps"]:
        return ", ".join(f"dt = {s['dt_s']:g} s to {s['until_s']:g} s" for s in dem["steps"])
    st = dem["stepping"]
    return (f"{st['steps']} steps from {st['first_step_s']:.2g} s at the start to "
            f"{st['largest_step_s']:g} s, {st['factorizations']} factorizations")


def _compared_times(r: dict) -> str:
    """Which times the errors compare, in words."""
    steps = f" ({dem_stepping(r['dem'])})"
    if r["fvm"]["without_ml"]["scheme"].startswith("adaptive") or not r["dem"]["steps"]:
        return (f"every step of the FVM, the DEM heat{steps} interpolated to them (the cubic "
                "through its four nearest steps)")
    return f"every step of the DEM heat{steps} that is an FVM step"


def grid_text(r: dict) -> str:
    """Which FVM grid ran, in words."""
    g = r["grid"]
    if not g.get("graded"):
        return f"{g['nx']} × {g['ny']} uniform"
    return (f"{g['nx']} × {g.get('cells_y', g['ny'])} ({g['nx']} × {g['ny']} graded at the heated "
            f"wall from {1e3 * g['first_cell_m']:g} mm growing by {g['grade_ratio']:g})")


def wall_text(r: dict) -> str:
    """How the heated wall ran, in words."""
    g = r["grid"]
    layer = g.get("wall_layer")
    if not g.get("wall_resistance") or not layer:
        return "held at 100 K"
    how = {"columns": "per sub-region column, their mean", "layer": "whole wall",
           "half_excess": "half the box's steady excess"}.get(layer["rule"], layer["rule"])
    return f"100 K behind R = {layer['resistance']:.2e} m²K/W ({how})"


def _resolution_text(res: dict | None, r: dict) -> str:
    if not res:
        return ""
    return (f"The same FVM (direct K) on {res['grid']} cells with implicit Euler dt = "
            f"{res['dt_s']:g} s: {res['mean_all']:.2f} % for the mean over all times "
            f"({grid_text(r)}, {fvm_stepping(r)}: "
            f"{res['base_mean_all']:.2f} %), its largest difference now at t = "
            f"{res['at_time_s']:g} s, no longer at the start.")


def _steady_text(res: dict | None) -> str:
    if not res or "steady" not in res:
        return ""
    v, h = res["steady"]["vertical"], res["steady"]["horizontal"]
    return (f"the DEM network carries {100 * (v['ratio'] - 1):+.1f} % of the continuum's heat "
            f"flow vertically (effective K {v['dem_effective_k']:.2f} against "
            f"{v['fvm_effective_k']:.2f} W/(m·K)) and {100 * (h['ratio'] - 1):+.1f} % "
            f"horizontally ({h['dem_effective_k']:.2f} against {h['fvm_effective_k']:.2f})."
            + (" These whole-box figures mix the jumps at the wall contacts and the near-wall "
               "layer of the maps with the bulk; in the bulk alone (the disks' temperature "
               "gradient fitted away from every wall, Eq. 17 over the same window) Eq. 17 "
               f"over-conducts the network by {v['bulk']['eq17_over_network_percent']:+.1f} % "
               f"vertically and {h['bulk']['eq17_over_network_percent']:+.1f} % horizontally."
               if "bulk" in v else ""))


def _database_text(res: dict | None) -> str:
    db = (res or {}).get("database")
    if not db:
        return ""
    x, y = db["kxx"], db["kyy"]
    return (f"What (η, f) alone would give: a quadratic fit of the {db['rves']} RVEs' K̃ "
            f"(their hull rule) in (η, f), evaluated at the sub-regions, lies "
            f"{-x['direct_vs_fit_percent']:+.1f} % (Kxx) and {-y['direct_vs_fit_percent']:+.1f} % "
            f"(Kyy) from the sub-regions' own K, against "
            f"{x['service_vs_fit_percent'] - x['direct_vs_fit_percent']:+.1f} % and "
            f"{y['service_vs_fit_percent'] - y['direct_vs_fit_percent']:+.1f} % for the service's "
            "answer: at the same (η, f) the RVEs conduct differently from this packing's squares "
            "(the stress and the contacts per disk are left out), which the state-aware "
            "inputs see.")


def _signed(res: dict | None) -> str:
    if not res:
        return "near"
    return (f"{abs(res['signed_at_max']):.2f} K {'above' if res['signed_at_max'] > 0 else 'below'}"
            f" (at t = {res['at_time_s']:g} s)")


def _mechanics_text(provenance: dict) -> str:
    """The state the packing's equilibrium rests on, where its file keeps it."""
    m = provenance.get("mechanics")
    if not m:
        return ""
    ratio = m.get("wall_stress_ratio_yy_xx")
    walls = (f" Wall stresses σxx {m['wall_stress_xx_pa'] / 1e3:.1f} kPa, σyy "
             f"{m['wall_stress_yy_pa'] / 1e3:.1f} kPa (σyy/σxx **{ratio:.2f}**: the state "
             "(η, f) cannot see, docs/method.md §4)." if ratio is not None else "")
    return (f"{walls} Coordination {m['coordination']:.2f} contacts per disk "
            f"({m['coordination_of_touching_disks']:.2f} over the disks that touch anything), "
            f"{m['rattlers']} rattlers, {m['single_contact_disks']} disks held by a single "
            "contact. The file keeps the mechanical state, so the DEM restarts from it "
            "(`services.rve.packing.restart`).")


def markdown(r: dict, figs: dict, out: Path | str = "docs") -> str:
    """The report text, from the summary ``r`` (every figure in it comes from ``r``);
    ``out``: the folder it is written into, which its first lines name."""
    where = Path(out).as_posix()
    p, sub, dem, err = r["packing"], r["subregions"], r["dem"], r["errors_percent"]
    nan = float("nan")
    prov = p.get("provenance", {})
    steps_text = dem_stepping(dem)
    times = [f"{t:g}" for t in OUTPUT_TIMES]
    temps = [["", *[f"{t} s" for t in times]]]
    for label, block in (("DEM", dem), ("FVM without ML", r["fvm"]["without_ml"]),
                         ("FVM with ML", r["fvm"]["with_ml"])):
        temps.append([f"{label}: mean", *[f"{block['mean_temperature_k'][t]:.3f}"
                                          for t in times]])
        for probe in ("A", "B"):
            temps.append([f"{label}: {probe}", *[f"{block['probes_k'][probe][t]:.3f}"
                                                 for t in times]])
    errors = [["run", "A (%)", "B (%)", "mean (%)", "grid", "heated wall"]] + [
        [name.replace("_", " "), f"{e['A']:.2f}", f"{e['B']:.2f}", f"{e['mean']:.2f}",
         grid_text(r), wall_text(r)] for name, e in err.items()]
    rms = [["run", "profile", *[f"RMS at {t} s (K)" for t in times]]]
    for name, block in r["profile_rms_k"].items():
        for prof, values in block.items():
            rms.append([name.replace("_", " "), prof, *[f"{values[t]:.3f}" for t in times]])
    wall = r["wall_time_s"]
    ex, co = dem["explicit_check"], dem["coupled_dem"]
    fvm_steps = r["fvm"]["without_ml"]["solver"]["time_steps_s"]
    described = {
        "start": "start: imports, settings, the model's choice",
        "packing": "reading (or making) the reference packing",
        "subregions": "sub-region homogenization (Eq. 12, 17)",
        "setup": "the FVM grid, the probe windows, the conductance graph",
        "dem_heat": f"DEM heat, frozen network, {dem['scheme']}, {steps_text}, 5000 s",
        "sampling": "the DEM's cell means at the output times",
        "wall_layer": "the heated wall's layer: the steady network against the continuum",
        "checks": "the explicit pipe-model check"
                  + (" and the coupled-DEM timing" if co else ""),
        "fvm_without_ml": f"FVM without ML (whole run: set-up, factorizations, "
                          f"{fvm_stepping(r)})",
        "service_start": "the wait for the service (started in the background first)",
        "service_query": "the service's K for the sub-regions, its model card",
        "fvm_with_ml": "FVM with ML (the same, K from the service over HTTP)",
        "service_stop": "service shut-down",
        "comparison": "the errors against the DEM",
        "resolution_check": "the resolution check (160 × 32 cells, the steady check, the "
                            "database)",
        "summary": "the summary"}
    stages = [["stage", "wall time (s)"],
              ["reference packing (DEM compression + relaxation, made once, shipped; not in "
               "the total)", f"{prov.get('wall_time_s', {}).get('total', float('nan')):.1f}"],
              *[[described.get(k, k), f"{v:.3f}"] for k, v in wall.items() if k != "total"],
              ["whole validate command (this run, before the report: the sum of the above)",
               f"{wall['total']:.2f}"],
              ["FVM time stepping alone (within the FVM without ML)", f"{fvm_steps:.3f}"]]
    if co:
        stages.append([f"explicit coupled DEM, timed over {co['steps_timed']} steps of "
                       f"{co['time_step_s']:.3g} s, extrapolated to 5000 s (not run)",
                       f"{co['extrapolated_5000_s_heating_s']:.3g}"])
    sp = r["speedup"]
    late = r["errors_percent_resolved"]
    errors_late = [["run", "A (%)", "B (%)", "mean (%)"]] + [
        [name.replace("_", " "), f"{late[name]['A']:.2f}", f"{late[name]['B']:.2f}",
         f"{late[name]['mean']:.2f}"] for name in ("without_ml", "with_ml")]
    at = {name: e["at_time_s"] for name, e in err.items()}
    kdiff = r["subregions"]["ml_minus_direct_percent"]
    res = r.get("resolution_check")
    eq = prov.get("equilibrium", {})
    steps = prov.get("steps", {})
    return f"""# Validation: a {p['particles']}-disk DEM reference against the FVM

Written into `{where}/` by `grainheat validate --out {where}` (the packing itself by
`grainheat validate --regenerate --out {where}`); every number below is in this run's
`{where}/validation.json`. The scene is §6 of the method (`docs/method.md`; Rangel, Gimenez,
Oñate, Franci, *Computers and Geotechnics* 2024): a DEM box heated from below against the
continuum FVM fed the box's own microstructure, sub-region by sub-region.

## The reference packing

{p['particles']} disks of the reference material (radii uniform in 3–7 mm, E = 600 MPa,
friction tan 0.5) in a {p['width_m']:.4f} m × {p['height_m']:.4f} m box with four flat
frictionless walls, compressed with all four walls at the same speed (fast approach
{steps.get('approach', '?')} steps down to 25 % box porosity, then {steps.get('compression', '?')}
steps at the slow speed), relaxed for {steps.get('relaxation', '?')} steps: equilibrium
criterion `{eq.get('criterion', '?')}`, met: **{eq.get('converged')}** (kinetic ratio
{eq.get('kinetic_ratio', nan):.2e}, unbalanced ratio
{eq.get('unbalanced_ratio', nan):.2e}). Time step {prov.get('time_step_s', nan):.3g} s
(0.1 × critical). Largest overlap {prov.get('max_overlap_fraction', nan):.3f} of the smaller
radius. Mean nominal porosity of the 20 sub-regions **{p['porosity']:.4f}** (box porosity
{p['box_porosity']:.4f}). Made in {prov.get('wall_time_s', {}).get('total', nan):.1f} s on
one core by `{prov.get('command', '')}`; file `{p.get('file', '')}`.{_mechanics_text(prov)}

![packing]({figs['packing']})

The packing with its DEM temperatures at 500, 1000, 2000 and 5000 s, for ParaView:
`validation_particles.vtu` beside this report (points with `radius_m`, `active` and
`temperature_<t>s_K`; written by the same command, not kept in the repository).

Denser and more vertically oriented (f < 0) near the lateral walls, looser and nearly
isotropic in the middle: per column (bottom row / top row)

{_table([["column", *[str(c) for c in range(len(sub['porosity'][0]))]],
         ["η bottom", *[f"{v:.3f}" for v in sub['porosity'][0]]],
         ["η top", *[f"{v:.3f}" for v in sub['porosity'][1]]],
         ["f bottom", *[f"{v:+.3f}" for v in sub['f'][0]]],
         ["f top", *[f"{v:+.3f}" for v in sub['f'][1]]],
         ["Kxx bottom", *[f"{v:.1f}" for v in sub['kxx'][0]]],
         ["Kyy bottom", *[f"{v:.1f}" for v in sub['kyy'][0]]]])}

## Conductivity per sub-region

![K maps]({figs['conductivity']})

{sub['outside_validity']} of the 20 sub-regions lie outside the surrogate's validity region
(the convex hull of its training (η, f)): {sub['outside_cells']} (row, column); the service
was asked to **{sub['outside_action']}** them (project (η, f) onto the region) and the FVM
with ML used that answer for every cell of those sub-regions.

## The heat problem

Why the DEM heat runs on the frozen contact network: the packing is relaxed and its walls are
fixed, so no disk moves while it heats (thermal expansion is not modelled). The pipe
conductances k a_p / l_p depend on the geometry alone and are constants; the explicit coupled
DEM of the source re-evaluates the same constants at every mechanical step (~2·10⁻⁵ s) and so
solves the same linear system C dT/dt = −L T + b with forward Euler at a step 10⁵ times
smaller than the heat needs. Implicit BDF (error-controlled BDF4 by default) on the frozen graph
is stable at any step, since C⁻¹L has real eigenvalues ≥ 0; its step error is in BENCHMARKS.md
(within 1e-3 K of a reference of 47 000 fine steps), and the explicit pipe model is checked
against it below.

T(0) = 0 K, bottom wall at 100 K, other walls insulated, 5000 s. DEM: the pipe model
(Eq. 10–11) on the frozen contact network, {dem['scheme']} with {steps_text} (fine steps at the
singular start, when the bottom jumps to 100 K); energy balance residual
{dem['energy_balance_residual']:.1e} (relative); {dem['disks_without_contact']} disks without any
contact are left out of the mean. Check against the explicit pipe model of the coupled DEM over
{ex['window_s']:g} s ({ex['explicit_steps']} forward-Euler steps of {ex['explicit_dt_s']:.3g} s):
largest difference over the disks {ex['max_abs_difference_k']:.4f} K, mean
{ex['mean_abs_difference_k']:.4f} K. FVM: {grid_text(r)} cells,
{fvm_stepping(r)}, ρc_p = ρs cps (1 − η) per sub-region; the heated wall {wall_text(r)}.

Probes: A = {r['probes_m']['A']} m, B = {r['probes_m']['B']} m. Each reads the window of
3 × 3 FVM cells centred on the cell that holds the point, in both models: the DEM value is the
volume-weighted mean of the disks whose centres lie in the window (about 90 disks; a single
cell holds about 10), the FVM value the mean of the same nine cells. Profiles compare single
cells with the disks in them.

![DEM maps]({figs['dem_maps']})

![FVM maps]({figs['fvm_maps']})

![time]({figs['time']})

![profiles]({figs['profiles']})

{_table(temps)}

## Errors

Max over time of |T_FVM − T_DEM| / 100 K, over {_compared_times(r)}:

{_table(errors)}

The maxima lie at t = {at['without_ml']['mean']:g} s and {at['with_ml']['mean']:g} s for the
mean, {at['without_ml']['A']:g} s and {at['with_ml']['A']:g} s at A, {at['without_ml']['B']:g} s
and {at['with_ml']['B']:g} s at B (without / with ML). Over t ≥ {late['after_s']:.1f} s — the
time heat needs to diffuse across one uniform FVM cell, (H/16)² ρc_p / K̄yy; before it a uniform
grid cannot resolve the sudden 100 K at the bottom whatever its K (the wall layer of cells
resolves it from a fraction of a second):

{_table(errors_late)}

Why, with the evidence:

- **The mean in the first seconds** is two things, neither of them K (docs/method.md §6,
  "The first seconds"): the **grid lag** of a uniform first cell (31.7 mm) that cannot take up
  the √t heat at t = 1–4 s, cured by graded cells at the heated wall; and the **wall-layer
  deficit**, the DEM ~0.45 K below a converged continuum from a fraction of a second on (the
  solid fraction's dip and the wall contacts at the heated wall), modelled by the wall
  layer's contact resistance. This run: {grid_text(r)}, the heated wall {wall_text(r)}.
  {_resolution_text(res, r)}
- **The continuum with Eq. 17's K conducts slightly more than the disks do.** Eq. 17 assumes
  every disk follows the mean temperature gradient (an upper, Voigt-type bound); the network
  relaxes. A steady check on the whole box, 1 K across it: {_steady_text(res)} This is
  what keeps the refined FVM's mean {_signed(res)} the DEM's; on 80 × 16 cells part of it
  cancels against the coarse grid's lag. Scaling K uniformly by these ratios does not remove
  it (it moves the error from the mean to B: the bias is not uniform), so it is reported, not
  corrected: the fix is a network-solved homogenization, outside Eq. 17.
- **With ML against without ML**: the two FVM runs differ only in K. The surrogate
  ({_model_text(r)}) was fed each sub-region's {", ".join(r["model"]["inputs"])}; averaged over
  the 20 sub-regions its K differs from the sub-regions' own Eq. 17 K by
  {kdiff['kxx']:+.2f} % (Kxx) and {kdiff['kyy']:+.2f} % (Kyy), the largest single difference
  {kdiff['largest']:+.1f} %. {_database_text(res)} Why it needs more than (η, f), and how its
  inputs were chosen: docs/method.md §4 and `docs/figures/descriptors.md`.
{_band_text(r)}
- **Over a suite of packings** (three seeds × two preparations; `grainheat validate --suite
  --out docs` writes `docs/validation_suite.md` with all three readings): the packing-to-packing
  spread of the comparison is as large as the errors themselves, so one packing proves little.

RMS difference along the profiles (FVM cells against the DEM cell means):

{_table(rms)}

## Cost

{_table(stages)}

Speed-up of the FVM time stepping over the frozen-network DEM:
{sp['fvm_steps_over_frozen_dem']:.1f}×, over the explicit coupled DEM (extrapolated):
{sp['fvm_steps_over_coupled_dem']:.3g}×; whole FVM runs: {sp['fvm_run_over_frozen_dem']:.2f}× and
{sp['fvm_run_over_coupled_dem']:.3g}×.
"""
