"""Stress campaign of the FVM (issue 12): where the discrete maximum principle holds, where it
breaks, by how much, and what the solver says.

The scene: a 0.5 m × 0.5 m box on 20 × 20 cells, ρc_p = 230 550 J/(m³K) (the baseline's), T₀ =
0 K, the bottom at 100 K, the other sides insulated, so every exact temperature lies in
[0, 100] K. Each sweep runs ``grainheat``'s own scene runner (``run_scene``) and records the
lowest and highest temperature of every recorded field (every cell at 10 output times and the
end, the mean at every step) and the solver's warnings:

1. dt from 10⁻³ to 10⁶ s (50 steps each), implicit Euler, BDF2 and Crank–Nicolson, k = 26;
2. a random two-phase map with conductivity contrast 1 … 10⁸ between neighbouring cells
   (10⁻⁴ and up to 10⁴ W/(m·K)), Euler at dt = 100 s; and the steady flux of horizontal
   layers of alternating k between 100 K and 0 K, against the series-resistance formula;
3. diagonal anisotropy Kxx/Kyy from 1 to 10³ (Kyy = 2.6), Euler at dt = 100 s;
4. full tensors Kxx = Kyy = 26, Kxy = ρ·26 with ρ → 1 (|Kxy| → √(Kxx Kyy)), Euler at dt = 100 s.

    python benchmarks/suite.py stress-fvm --write     # ~5 s
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from _tables import command

from grainheat.clients.fvm.scene import ConductivitySpec, DomainSpec, GridSpec, TimeSpec, load_scene
from grainheat.clients.fvm.simulation import run_scene
from grainheat.clients.scenes.validation.scene import BASE_SCENE

ROOT = Path(__file__).resolve().parents[1]
N = 20
SIDE = 0.5  # m
K0 = 26.0  # W/(m·K)
DTS = (1e-3, 1e-2, 1e-1, 1.0, 10.0, 100.0, 1e3, 1e4, 1e5, 1e6)  # s
SCHEMES = ("euler", "bdf2", "crank-nicolson")
CONTRASTS = (1.0, 1e2, 1e4, 1e6, 1e8)
ANISOTROPY = (1.0, 10.0, 100.0, 1000.0)
RHO = (0.0, 0.25, 0.5, 0.75, 0.9, 0.99, 0.999)
K_LOW = 1e-4  # W/(m·K), the low phase of the contrast sweep
K_ANISO = 2.6  # W/(m·K), Kyy of the anisotropy sweep (Kxx up to 2 600)
UNDERSHOOT_FLOOR = 1e-16  # K, plotted in place of none on the log axes


def run(kxx, kyy, kxy=0.0, dt=100.0, scheme="euler", steps=50, n=N) -> dict:
    """One run of the box; returns the excursions below 0 K and above 100 K (K, ≥ 0), the
    solver's maximum-principle verdict and warnings, and the wall time (s)."""
    base, folder = load_scene(BASE_SCENE)
    end = dt * steps
    scene = base.model_copy(update={
        "domain": DomainSpec(lx=SIDE, ly=SIDE), "grid": GridSpec(nx=n, ny=n),
        "conductivity": ConductivitySpec(provider="field", kxx=kxx, kyy=kyy, kxy=kxy),
        "time": TimeSpec(dt=dt, end=end, scheme=scheme),
        "output": {"times": [end * k / 10 for k in range(1, 11)]},
        "probes": [], "profiles": []})
    r = run_scene(scene, folder)
    mp = r["maximum_principle"]  # its extremes: the mean at every step, every cell at the
    return {"undershoot_k": max(0.0, -mp["min_k"]),  # output times and the end
            "overshoot_k": max(0.0, mp["max_k"] - 100.0),
            "maximum_principle": mp, "warnings": r["solver"]["warnings"],
            "final_mean_k": r["final_mean_temperature_k"], "wall_time_s": r["wall_time_s"]}


def layered_flux(contrast: float, n: int = N) -> dict:
    """Steady flux (W/m) through N horizontal layers of alternating k (K_LOW, K_LOW·contrast)
    between 100 K at the bottom and 0 K at the top, against the series resistances
    q = ΔT W / Σ (h_i / k_i) (exact for the two-point flux on this grid)."""
    from grainheat.clients.fvm.grid import Grid
    from grainheat.clients.fvm.operators import BoundaryCondition
    from grainheat.clients.fvm.solver import solve_steady

    grid = Grid.uniform(SIDE, SIDE, n, n)
    k_row = np.where(np.arange(n) % 2 == 0, K_LOW, K_LOW * contrast)
    k = np.repeat(k_row, n)
    cells = np.column_stack([k, k, np.zeros_like(k)])
    bcs = {"left": BoundaryCondition(), "right": BoundaryCondition(),
           "bottom": BoundaryCondition("temperature", 100.0),
           "top": BoundaryCondition("temperature", 0.0)}
    t = solve_steady(grid, cells, bcs)
    h = SIDE / n
    q_fvm = float(np.sum(grid.dx * k[:n] * (100.0 - t[:n]) / (0.5 * h)))
    q_exact = 100.0 * SIDE / float(np.sum(h / k_row))
    return {"contrast": contrast, "flux_w_per_m": q_fvm, "exact_w_per_m": q_exact,
            "relative_error": abs(q_fvm / q_exact - 1.0),
            "bounded": bool(t.min() >= -1e-9 and t.max() <= 100.0 + 1e-9)}


def campaign(n: int = N, steps: int = 50, dts: tuple[float, ...] = DTS,
             contrasts: tuple[float, ...] = CONTRASTS,
             anisotropy: tuple[float, ...] = ANISOTROPY, rho: tuple[float, ...] = RHO) -> dict:
    t0 = time.perf_counter()
    out: dict = {"dt": [], "contrast": [], "layers": [], "anisotropy": [], "kxy": [],
                 "n": n, "steps": steps, "rho_max": max(rho)}
    for scheme in SCHEMES:
        for dt in dts:
            out["dt"].append({"scheme": scheme, "dt_s": dt,
                              **run(K0, K0, dt=dt, scheme=scheme, steps=steps, n=n)})
    rng = np.random.default_rng(0)
    phase = rng.random((n, n)) < 0.5
    for c in contrasts:
        table = np.where(phase, K_LOW * c, K_LOW).tolist()
        out["contrast"].append({"contrast": c, **run(table, table, steps=steps, n=n)})
        out["layers"].append(layered_flux(c, n))
    for a in anisotropy:
        out["anisotropy"].append({"ratio": a, **run(K_ANISO * a, K_ANISO, steps=steps, n=n)})
    for r in rho:
        out["kxy"].append({"rho": r, **run(K0, K0, r * K0, steps=steps, n=n)})
    out["wall_time_s"] = time.perf_counter() - t0
    return out


def _floor(values):
    return [max(v, UNDERSHOOT_FLOOR) for v in values]


def figure(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 2, figsize=(11, 7.5))
    for scheme, marker in zip(SCHEMES, "osD"):
        rows = [r for r in result["dt"] if r["scheme"] == scheme]
        ax[0, 0].loglog([r["dt_s"] for r in rows],
                        _floor([max(r["undershoot_k"], r["overshoot_k"]) for r in rows]),
                        marker=marker, label=scheme)
    ax[0, 0].set_xlabel("dt (s)")
    ax[0, 0].set_ylabel("largest excursion outside [0, 100] K (K)")
    ax[0, 0].set_title(f"time step ({result['steps']} steps, k = 26)", fontsize=10)
    ax[0, 0].legend(fontsize=8)
    c = result["contrast"]
    ax[0, 1].loglog([r["contrast"] for r in c],
                    _floor([max(r["undershoot_k"], r["overshoot_k"]) for r in c]), "o-",
                    label="two-phase map: excursion (K)")
    ax[0, 1].loglog([r["contrast"] for r in result["layers"]],
                    _floor([r["relative_error"] for r in result["layers"]]), "s--",
                    label="layers: steady flux relative error")
    ax[0, 1].set_xlabel("conductivity contrast between neighbouring cells")
    ax[0, 1].set_title("contrast (Euler, dt = 100 s)", fontsize=10)
    ax[0, 1].legend(fontsize=8)
    a = result["anisotropy"]
    ax[1, 0].loglog([r["ratio"] for r in a],
                    _floor([max(r["undershoot_k"], r["overshoot_k"]) for r in a]), "o-")
    ax[1, 0].set_xlabel("Kxx / Kyy")
    ax[1, 0].set_ylabel("largest excursion (K)")
    ax[1, 0].set_title("diagonal anisotropy (Euler, dt = 100 s)", fontsize=10)
    k = result["kxy"]
    ax[1, 1].semilogy([r["rho"] for r in k], _floor([r["undershoot_k"] for r in k]), "o-",
                      label="below 0 K")
    ax[1, 1].semilogy([r["rho"] for r in k], _floor([r["overshoot_k"] for r in k]), "s--",
                      label="above 100 K")
    ax[1, 1].set_xlabel("ρ = Kxy / √(Kxx Kyy)")
    ax[1, 1].set_ylabel("excursion (K)")
    ax[1, 1].set_title("full tensor (Euler, dt = 100 s)", fontsize=10)
    ax[1, 1].legend(fontsize=8)
    for a_ in ax.ravel():
        a_.axhline(UNDERSHOOT_FLOOR, color="grey", lw=0.6, ls=":")
    fig.suptitle(f"FVM stress, {result['n']} × {result['n']} cells: points on the dotted line "
                 "stayed in bounds "
                 "to round-off", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _said(r) -> str:
    if not r["warnings"]:
        return "nothing"
    return "; ".join(w.split(":")[0] for w in r["warnings"])


def _dmp(r) -> str:
    m = r["maximum_principle"]
    return ("held" if m.get("held") else "**failed**") if m.get("checked") else "not checked"


def document(result: dict) -> str:
    rows = ["| scheme | dt (s) | below 0 K (K) | above 100 K (K) | the solver's check | "
            "the solver says |", "|---|---|---|---|---|---|"]
    for r in result["dt"]:
        rows.append(f"| {r['scheme']} | {r['dt_s']:g} | {r['undershoot_k']:.2e} | "
                    f"{r['overshoot_k']:.2e} | {_dmp(r)} | {_said(r)} |")
    crows = ["| contrast | two-phase: below / above (K) | the solver's check | layers: steady flux "
             "error | layers bounded |", "|---|---|---|---|---|"]
    for r, lay in zip(result["contrast"], result["layers"]):
        crows.append(f"| {r['contrast']:.0e} | {r['undershoot_k']:.1e} / "
                     f"{r['overshoot_k']:.1e} | {_dmp(r)} | {lay['relative_error']:.1e} | "
                     f"{lay['bounded']} |")
    arows = ["| Kxx / Kyy | below / above (K) | the solver's check |", "|---|---|---|"]
    for r in result["anisotropy"]:
        arows.append(f"| {r['ratio']:g} | {r['undershoot_k']:.1e} / {r['overshoot_k']:.1e} | "
                     f"{_dmp(r)} |")
    krows = ["| ρ = Kxy/√(KxxKyy) | below 0 K (K) | above 100 K (K) | the solver says |",
             "|---|---|---|---|"]
    for r in result["kxy"]:
        krows.append(f"| {r['rho']:g} | {r['undershoot_k']:.2e} | {r['overshoot_k']:.2e} | "
                     f"{_said(r)} |")
    dt = result["dt"]
    cn_bad = [r["dt_s"] for r in dt if r["scheme"] == "crank-nicolson"
              and max(r["undershoot_k"], r["overshoot_k"]) > 1e-6]
    bdf_bad = [r for r in dt if r["scheme"] == "bdf2"
               and max(r["undershoot_k"], r["overshoot_k"]) > 1e-6]
    euler_ok = all(max(r["undershoot_k"], r["overshoot_k"]) <= 1e-9 for r in dt
                   if r["scheme"] == "euler")
    diag_ok = all(max(r["undershoot_k"], r["overshoot_k"]) <= 1e-9
                  for r in result["contrast"] + result["anisotropy"])
    kxy_bad = [r for r in result["kxy"] if r["undershoot_k"] > 1e-9]
    cn_warned = all(r["warnings"] for r in dt if r["scheme"] == "crank-nicolson"
                    and r["dt_s"] in cn_bad)
    worst_bdf = max((max(r["undershoot_k"], r["overshoot_k"]) for r in bdf_bad), default=0.0)
    verdict = (
        f"implicit Euler {'keeps' if euler_ok else '**breaks**'} the maximum principle at every "
        f"dt from 10⁻³ to 10⁶ s, and with diagonal K it "
        f"{'holds' if diag_ok else '**breaks**'} at every contrast up to 10⁸ and anisotropy "
        f"up to 10³; Crank–Nicolson rings from dt = {min(cn_bad, default=float('nan')):g} s "
        f"({'the solver warns each time' if cn_warned else '**not always warned**'}); BDF2 "
        + (f"leaves the bounds by up to {worst_bdf:.2g} K from dt = "
           f"{min(r['dt_s'] for r in bdf_bad):g} s (reported)" if bdf_bad else "stays bounded")
        + "; a full tensor undershoots from ρ = "
        + (f"{min(r['rho'] for r in kxy_bad):g} (up to "
           f"{max(r['undershoot_k'] for r in kxy_bad):.2g} K at ρ = {result['rho_max']:g}); "
           "the solver "
           "warns of the non-monotone cells and reports the failed bounds"
           if kxy_bad else "— never")
        + f"; the layered steady flux matches the series formula to "
          f"{max(r['relative_error'] for r in result['layers']):.0e} up to contrast 10⁸.")
    return "\n".join([
        f"Regenerate: `{command('stress-fvm')}` (about {result['wall_time_s']:.0f} s).", "",
        f"A {SIDE} m square on {result['n']} × {result['n']} cells, T₀ = 0 K, the bottom at "
        "100 K, the other sides "
        "insulated: every exact temperature lies in [0, 100] K. Excursions are over every "
        "recorded field (the mean at every step, every cell at ten output times). The solver's "
        "own check (`maximum_principle` in every `fvm run` JSON) is guaranteed to hold only "
        "for implicit Euler with diagonal K; otherwise it is checked all the same and a "
        "failure is a warning.", "",
        "![FVM stress](figures/stress_fvm.png)", "",
        f"**Verdict:** {verdict}", "",
        f"Time step (k = 26 W/(m·K), {result['steps']} steps):", "", *rows, "",
        f"Contrast: a random two-phase map ({K_LOW:g} W/(m·K) and contrast × that) and, for "
        "the steady flux, horizontal layers of alternating k between 100 K and 0 K:", "",
        *crows, "", "Diagonal anisotropy (Kyy = 2.6 W/(m·K)):", "", *arows, "",
        "Full tensors (Kxx = Kyy = 26):", "", *krows, ""])


def measure(figures: Path | None = None, n: int = N, steps: int = 50,
            dts: tuple[float, ...] = DTS, contrasts: tuple[float, ...] = CONTRASTS,
            anisotropy: tuple[float, ...] = ANISOTROPY, rho: tuple[float, ...] = RHO) -> str:
    result = campaign(n, steps, dts, contrasts, anisotropy, rho)
    if figures is not None:
        figure(result, figures / "stress_fvm.png")
    return document(result)


if __name__ == "__main__":
    from suite import script_main

    script_main("stress-fvm")
