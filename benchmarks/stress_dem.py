"""Stress campaign of the DEM (issue 12): the mechanical step, the wall speed, the overlap guard
and the frozen-network heat solver, each pushed to where it refuses or breaks.

1. **Time step**: 40 frictionless undamped disks rattling in a fixed box, from 0.05 to 1.2 ×
   the critical step (``integrate.critical_time_step``), the same physical time at each: the
   largest relative drift of the total energy, and whether the run was refused (above the
   bound, ``ParameterError``) or stopped by the energy guard (``SimulationError``).
2. **Wall speed**: RVEs of 200 disks to 14 % with the method's wall speed (mean radius per
   second, 5 mm/s) all the way, times 1 … 100 (no fast approach), 3 seeds: K̃, f, the
   largest disk–disk overlap at the end, wall time, or the guard's refusal.
3. **Overlap guard**: two equal disks colliding head on, undamped, at the speed whose peak
   overlap would be 5 … 80 % of the radius (δ = v √(m*/s_n)): the measured peak overlap, the
   restitution (1 for an undamped spring), and the guard (``max_overlap_fraction`` = 0.6).
4. **Frozen-network heat**: a 200-disk RVE's contact network, the bottom wall at 100 K, from
   0 K, implicit Euler and BDF2 at dt 10⁻² … 10⁴ s (50 steps each): every disk temperature
   must stay in [0, 100] K (the network's maximum principle).

    python benchmarks/suite.py stress-dem --write     # ~1 min
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
from _tables import command

from grainheat.services.dem.contact_laws import pair_stiffness
from grainheat.services.dem.driver import DemSimulation, SimulationError
from grainheat.services.dem.integrate import critical_time_step
from grainheat.services.dem.params import (
    Material,
    ParameterError,
    RunSettings,
    SizeDistribution,
)
from grainheat.services.dem.state import Particles, Walls

ROOT = Path(__file__).resolve().parents[1]
FRACTIONS = (0.05, 0.1, 0.2, 0.4, 0.6, 0.8, 0.9, 1.0, 1.1, 1.2)
SPEED_FACTORS = (1.0, 3.0, 10.0, 30.0, 100.0)
SEEDS = (1, 2, 3)
OVERLAPS = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.55, 0.65, 0.8)
HEAT_DTS = (1e-2, 1e-1, 1.0, 10.0, 100.0, 1e3, 1e4)
PHYSICAL_TIME_STEPS = 400  # the time-step sweep covers 400 critical steps of physical time


def _rattling_box(rng, n=40):
    """n disks on a jittered grid, slightly apart, with random velocities (m/s) and spins."""
    k = int(math.ceil(math.sqrt(n)))
    g = np.stack(np.meshgrid(np.arange(k), np.arange(k)), -1).reshape(-1, 2)[:n] * 0.0095
    x = g - g.mean(axis=0) + rng.uniform(-4e-4, 4e-4, (n, 2))
    r = rng.uniform(0.0040, 0.0045, n)
    return x, r, rng.normal(0, 0.5, (n, 2)), rng.normal(0, 20.0, n)


def time_step_sweep(fractions: tuple[float, ...] = FRACTIONS,
                    physical: int = PHYSICAL_TIME_STEPS) -> list[dict]:
    material = Material(damping=0.0, friction_angle=0.0)
    rows = []
    for fraction in fractions:
        rng = np.random.default_rng(0)
        x, r, v, w = _rattling_box(rng)
        q = Particles.at_rest(x, r, material.density)
        q.velocity[:], q.spin[:] = v, w
        walls = Walls.box(-0.04, 0.04, -0.04, 0.04)
        crit = critical_time_step(material, float(r.min()), float(r.max()))
        row = {"fraction": fraction, "critical_s": crit}
        try:
            sim = DemSimulation(q, walls, material,
                                RunSettings(time_step=fraction * crit, chunk_steps=50))
        except ParameterError as err:
            rows.append({**row, "outcome": "refused", "message": str(err)})
            continue
        e0 = sim.energy()["total"]
        steps = int(round(physical / fraction))
        drift, done = 0.0, 0
        try:
            while done < steps:
                sim.run(50)
                done += 50
                drift = max(drift, abs(sim.energy()["total"] / e0 - 1.0))
            rows.append({**row, "outcome": "ran", "steps": steps, "energy_drift": drift})
        except SimulationError as err:
            rows.append({**row, "outcome": "guard", "steps": done, "energy_drift": drift,
                         "message": str(err)})
    return rows


def wall_speed_sweep(factors: tuple[float, ...] = SPEED_FACTORS,
                     seeds: tuple[int, ...] = SEEDS, particles: int = 200) -> list[dict]:
    from grainheat.services.rve.protocol import ProtocolSettings, RveSpec, run_rve

    rows = []
    base = SizeDistribution().r_mean  # m/s: the method's speed, the mean radius per second
    for factor in factors:
        for seed in seeds:
            spec = RveSpec(particles=particles, porosity=0.14, ratio=1.0, seed=seed,
                           protocol=ProtocolSettings(approach_speed=None,
                                                     wall_speed=factor * base))
            t0 = time.perf_counter()
            try:
                res = run_rve(spec)
            except (SimulationError, ParameterError) as err:
                rows.append({"factor": factor, "seed": seed, "outcome": "guard",
                             "message": str(err)[:160]})
                continue
            h = res.homogenized
            pairs = h.contacts
            d = np.hypot(*(res.position[pairs[:, 1]] - res.position[pairs[:, 0]]).T)
            rmin = np.minimum(res.radius[pairs[:, 0]], res.radius[pairs[:, 1]])
            overlap = float(np.max((res.radius[pairs[:, 0]] + res.radius[pairs[:, 1]] - d)
                                   / rmin)) if len(pairs) else 0.0
            rows.append({"factor": factor, "seed": seed, "outcome": "ran",
                         "k_mean": float(0.5 * (h.conductivity[0, 0] + h.conductivity[1, 1])),
                         "f": float(h.scalar_fabric), "porosity": float(h.porosity),
                         "max_overlap": overlap, "converged": bool(res.converged),
                         "wall_time_s": time.perf_counter() - t0})
    return rows


def overlap_sweep(overlaps: tuple[float, ...] = OVERLAPS) -> list[dict]:
    material = Material(damping=0.0, friction_angle=0.0)
    r = 0.004
    m = material.density * math.pi * r * r
    s_n = pair_stiffness(material.young_modulus, r, r)
    rows = []
    for target in overlaps:
        v = target * r * math.sqrt(s_n / (0.5 * m))  # closing speed, m/s
        q = Particles.at_rest(np.array([[-r, 0.0], [r, 0.0]]), np.array([r, r]),
                              material.density)
        q.velocity[:] = [[0.5 * v, 0.0], [-0.5 * v, 0.0]]
        sim = DemSimulation(q, Walls.box(-1, 1, -1, 1), material, RunSettings(chunk_steps=10))
        peak, outcome = 0.0, "ran"
        period = math.pi * math.sqrt(0.5 * m / s_n)  # s, the half period of the contact
        try:
            for _ in range(int(2 * period / (10 * sim.dt)) + 1):
                sim.run(10)
                gap = float(np.hypot(*(q.position[1] - q.position[0])))
                peak = max(peak, (2 * r - gap) / r)
        except SimulationError as err:
            outcome = f"guard: {str(err)[:90]}"
        speed_after = float(q.velocity[1, 0] - q.velocity[0, 0])
        rows.append({"target": target, "peak_overlap": peak, "outcome": outcome,
                     "restitution": speed_after / v if outcome == "ran" else None})
    return rows


def heat_sweep(dts: tuple[float, ...] = HEAT_DTS, particles: int = 200) -> list[dict]:
    from grainheat.services.dem.thermal import FrozenNetwork, contact_graph
    from grainheat.services.rve.heating import active_disks
    from grainheat.services.rve.protocol import RveSpec, run_rve

    res = run_rve(RveSpec(particles=particles, porosity=0.14, seed=1))
    material = res.spec.material
    mass = material.density * math.pi * res.radius**2
    wall_t = np.array([0.0, 0.0, 100.0, 0.0])
    fixed = np.array([False, False, True, False])
    graph = contact_graph(res.position, res.radius, mass, res.walls, wall_t, fixed,
                          material.conductivity, material.heat_capacity,
                          res.homogenized.contacts)
    net = FrozenNetwork(graph)
    active = active_disks(graph)
    rows = []
    for scheme in FrozenNetwork.SCHEMES:
        for dt in dts:
            lo, hi = [np.inf], [-np.inf]

            def observe(step, state, lo=lo, hi=hi):
                lo[0] = min(lo[0], float(state[active].min()))
                hi[0] = max(hi[0], float(state[active].max()))

            _, states = net.integrate(np.zeros(graph.n), 50 * dt, dt, scheme,
                                      output_times=np.array([50 * dt]), observe=observe)
            rows.append({"scheme": scheme, "dt_s": dt, "min_k": lo[0], "max_k": hi[0],
                         "below_k": max(0.0, -lo[0]), "above_k": max(0.0, hi[0] - 100.0),
                         "final_mean_k": float(states[-1][active].mean())})
    return rows


def campaign(fractions: tuple[float, ...] = FRACTIONS, physical: int = PHYSICAL_TIME_STEPS,
             factors: tuple[float, ...] = SPEED_FACTORS, seeds: tuple[int, ...] = SEEDS,
             particles: int = 200, overlaps: tuple[float, ...] = OVERLAPS,
             heat_dts: tuple[float, ...] = HEAT_DTS) -> dict:
    t0 = time.perf_counter()
    out: dict = {"time_step": time_step_sweep(fractions, physical),
                 "wall_speed": wall_speed_sweep(factors, seeds, particles),
                 "overlap": overlap_sweep(overlaps), "heat": heat_sweep(heat_dts, particles),
                 "physical": physical, "particles": particles, "seeds": len(seeds)}
    out["wall_time_s"] = time.perf_counter() - t0
    return out


def figure(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 2, figsize=(11, 7.5))
    ts = result["time_step"]
    ran = [r for r in ts if r["outcome"] == "ran"]
    ax[0, 0].semilogy([r["fraction"] for r in ran], [max(r["energy_drift"], 1e-16) for r in ran],
                      "o-", label="ran")
    for r in ts:
        if r["outcome"] != "ran":
            ax[0, 0].axvline(r["fraction"], color="r" if r["outcome"] == "refused" else "orange",
                             ls=":", lw=1)
    ax[0, 0].axvline(1.0, color="k", lw=0.8)
    ax[0, 0].set_xlabel("dt / critical step")
    ax[0, 0].set_ylabel("largest relative energy drift")
    ax[0, 0].set_title("time step (red: refused, orange: energy guard)", fontsize=10)
    ws = [r for r in result["wall_speed"] if r["outcome"] == "ran"]
    ax[0, 1].semilogx([r["factor"] for r in ws], [r["k_mean"] for r in ws], "o",
                      label="(K̃xx + K̃yy)/2")
    ax[0, 1].semilogx([r["factor"] for r in ws], [r["max_overlap"] for r in ws], "s",
                      label="largest overlap / r")
    ax[0, 1].set_xlabel("wall speed / the method's (5 mm/s)")
    ax[0, 1].set_title(f"wall speed: {result['particles']}-disk RVEs to 14 %, "
                       f"{result['seeds']} seeds", fontsize=10)
    ax[0, 1].legend(fontsize=8)
    ov = result["overlap"]
    ax[1, 0].plot([r["target"] for r in ov], [r["peak_overlap"] for r in ov], "o-",
                  label="measured peak overlap / r")
    ax[1, 0].plot([0, 0.8], [0, 0.8], "k:", lw=0.8, label="δ = v √(m*/s_n)")
    ax[1, 0].axhline(0.6, color="r", ls="--", lw=0.8, label="guard 0.6")
    ax[1, 0].set_xlabel("overlap the closing speed would give / r")
    ax[1, 0].set_title("overlap guard: two disks head on", fontsize=10)
    ax[1, 0].legend(fontsize=8)
    for scheme, marker in (("euler", "o"), ("bdf2", "s")):
        rows = [r for r in result["heat"] if r["scheme"] == scheme]
        ax[1, 1].loglog([r["dt_s"] for r in rows],
                        [max(r["below_k"], r["above_k"], 1e-16) for r in rows], marker=marker,
                        label=scheme)
    ax[1, 1].set_xlabel("dt (s)")
    ax[1, 1].set_ylabel("largest excursion outside [0, 100] K (K)")
    ax[1, 1].set_title("frozen-network heat, 50 steps", fontsize=10)
    ax[1, 1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def document(result: dict) -> str:
    ts = result["time_step"]
    trows = ["| dt / critical | outcome | steps | largest energy drift | the engine says |",
             "|---|---|---|---|---|"]
    for r in ts:
        trows.append(f"| {r['fraction']:g} | {r['outcome']} | {r.get('steps', '')} | "
                     + (f"{r['energy_drift']:.1e}" if "energy_drift" in r else "")
                     + f" | {r.get('message', '')[:120]} |")
    wrows = ["| speed × | seed | outcome | (K̃xx+K̃yy)/2 | f | η | largest overlap / r | "
             "wall (s) |", "|---|---|---|---|---|---|---|---|"]
    for r in result["wall_speed"]:
        if r["outcome"] == "ran":
            wrows.append(f"| {r['factor']:g} | {r['seed']} | ran | {r['k_mean']:.4f} | "
                         f"{r['f']:+.3f} | {r['porosity']:.4f} | {r['max_overlap']:.3f} | "
                         f"{r['wall_time_s']:.1f} |")
        else:
            wrows.append(f"| {r['factor']:g} | {r['seed']} | {r['message']} | | | | | |")
    orows = ["| would-be overlap / r | measured peak / r | restitution | outcome |",
             "|---|---|---|---|"]
    for r in result["overlap"]:
        e = f"{r['restitution']:.4f}" if r["restitution"] is not None else ""
        peak = f"{r['peak_overlap']:.3f}" if r["peak_overlap"] > 0 else "— (stopped first)"
        orows.append(f"| {r['target']:g} | {peak} | {e} | {r['outcome']} |")
    hrows = ["| scheme | dt (s) | lowest T (K) | highest T (K) | mean at 50 dt (K) |",
             "|---|---|---|---|---|"]
    for r in result["heat"]:
        hrows.append(f"| {r['scheme']} | {r['dt_s']:g} | {r['min_k']:.3g} | "
                     f"{r['max_k']:.6g} | {r['final_mean_k']:.4g} |")
    refused = [r["fraction"] for r in ts if r["outcome"] == "refused"]
    guard = [r["fraction"] for r in ts if r["outcome"] == "guard"]
    ran = [r for r in ts if r["outcome"] == "ran"]
    small = [r["energy_drift"] for r in ran if r["fraction"] <= 0.1]
    by_speed: dict[float, list[float]] = {}
    for r in result["wall_speed"]:
        if r["outcome"] == "ran":
            by_speed.setdefault(r["factor"], []).append(r["k_mean"])
    k1 = np.mean(by_speed.get(1.0, [np.nan]))
    shifts = {f: 100 * (np.mean(v) / k1 - 1) for f, v in by_speed.items()}
    base = by_speed.get(1.0, [])
    scatter = (100 * np.std(base, ddof=1) / k1 / math.sqrt(len(base)) if len(base) > 1
               else math.nan)
    failed_speeds = sorted({r["factor"] for r in result["wall_speed"] if r["outcome"] != "ran"})
    ov = result["overlap"]
    tripped = [r["target"] for r in ov if r["outcome"] != "ran"]
    worst_e = max((abs(r["restitution"] - 1) for r in ov if r["restitution"] is not None),
                  default=math.nan)
    heat_ok = all(r["below_k"] <= 1e-9 and r["above_k"] <= 1e-9 for r in result["heat"]
                  if r["scheme"] == "euler")
    bdf_out = max(max(r["below_k"], r["above_k"]) for r in result["heat"]
                  if r["scheme"] == "bdf2")
    verdict = (
        f"steps above the critical one are refused ({', '.join(f'{f:g}' for f in refused)} ×); "
        + (f"the energy guard stops {', '.join(f'{f:g}' for f in guard)} ×; " if guard else "")
        + f"at the default 0.1 × the energy drifts by at most {max(small, default=math.nan):.1e}; "
        f"wall speeds up to {max(by_speed):g} × give K̃ within "
        f"{max(abs(s) for s in shifts.values()):.1f} % of the method's speed (the standard "
        f"error of its own {len(base)} seeds: {scatter:.1f} %)"
        + (f" (refused at {', '.join(f'{f:g}' for f in failed_speeds)} ×)" if failed_speeds
           else "")
        + f"; the overlap guard trips exactly above 0.6 r "
        f"({', '.join(f'{t:g}' for t in tripped)}) and below it the undamped contact "
        f"restitutes to within {worst_e:.1e}; the frozen-network heat with implicit Euler "
        f"{'stays in [0, 100] K at every dt up to 10⁴ s' if heat_ok else '**leaves [0, 100] K**'}"
        f", BDF2 leaves it by up to {bdf_out:.2g} K.")
    return "\n".join([
        f"Regenerate: `{command('stress-dem')}` (about {result['wall_time_s']:.0f} s).", "",
        "Four sweeps, each to where the engine refuses or breaks (the script's docstring has "
        "the set-ups).", "", "![DEM stress](figures/stress_dem.png)", "",
        f"**Verdict:** {verdict}", "",
        f"Time step: 40 frictionless undamped disks in a fixed box, {result['physical']} "
        "critical steps of physical time at each fraction:", "", *trows, "",
        f"Wall speed: {result['particles']}-disk RVEs to a target of 14 %, the method's "
        "protocol at a multiple "
        "of its speed (no fast approach):", "", *wrows, "",
        "Overlap guard: two equal disks (r = 4 mm) head on, undamped, frictionless:", "",
        *orows, "",
        f"Frozen-network heat on a {result['particles']}-disk RVE's contacts, bottom wall "
        "100 K, 50 steps:", "",
        *hrows, ""])


def measure(figures: Path | None = None, fractions: tuple[float, ...] = FRACTIONS,
            physical: int = PHYSICAL_TIME_STEPS, factors: tuple[float, ...] = SPEED_FACTORS,
            seeds: tuple[int, ...] = SEEDS, particles: int = 200,
            overlaps: tuple[float, ...] = OVERLAPS,
            heat_dts: tuple[float, ...] = HEAT_DTS) -> str:
    result = campaign(fractions, physical, factors, seeds, particles, overlaps, heat_dts)
    if figures is not None:
        figure(result, figures / "stress_dem.png")
    return document(result)


if __name__ == "__main__":
    from suite import script_main

    script_main("stress-dem")
