"""The surrogate off its data (issue 12): K̃ along rays leaving the validity region.

Starts ``grainheat serve`` with the shipped model, reads its card's validity hull and casts 8
rays in the (η, f) plane from the hull's centroid (directions even in the plane scaled by
the hull's extent), out to 3 × the distance to the hull's boundary and never past the
physical inputs (0 < η < 1, −1 ≤ f ≤ 1). Under each outside policy the service answers one
request per ray, and point by point where it refuses the batch (422). Units: η and f are
dimensionless; k = 100 W/(m·K); K̃ = K / k is dimensionless; s, the distance along a ray, is
in units of the distance from the centroid to the boundary (s = 1 is the boundary).

    python benchmarks/suite.py stress-surrogate --write
"""
from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np
from _tables import command

from grainheat.clients.api.client import ApiError, ConductivityClient
from grainheat.services.contracts.card import ValidityRegion
from grainheat.services.inference.launch import start_service, stop_service
from grainheat.services.inference.registry import choose_model
from grainheat.services.inference.surrogate import MODES, Surrogate

ROOT = Path(__file__).resolve().parents[1]
K = 100.0  # material conductivity sent with every item, W/(m·K)
RAYS, REACH, POINTS = 8, 3.0, 61  # s = 0, 0.05, …, 3
JUMP = 3.0  # a step across the boundary above JUMP × its neighbours' counts as a jump
CONSTANT = 1e-6  # K̃ within this of its boundary value counts as constant
NAMES = {0: "+η", 45: "+η +f", 90: "+f", 135: "−η +f", 180: "−η", 225: "−η −f", 270: "−f",
         315: "+η −f"}


def centroid(hull: np.ndarray) -> np.ndarray:
    """Area centroid (η, f) of a counter-clockwise polygon [k, 2]."""
    x, y = hull.T
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    cross = x * y1 - x1 * y
    return np.array([np.sum((x + x1) * cross), np.sum((y + y1) * cross)]) / (3 * np.sum(cross))


def ray_name(angle: int) -> str:
    """The ray's direction in words ("+η −f"), or its angle."""
    return NAMES.get(angle, f"{angle}°")


def cast_rays(region: ValidityRegion, rays: int = RAYS, reach: float = REACH,
              points: int = POINTS) -> list[dict]:
    """Per ray: angle (degrees, in the scaled plane), s [m] and the (η, f) points [m, 2],
    cut before the first non-physical point."""
    start = centroid(region.hull)
    normal, offset = region.half_planes(0.0)
    s = np.linspace(0.0, reach, points)
    out = []
    for angle in range(0, 360, 360 // rays):
        theta = math.radians(angle)
        direction = (region.box_max - region.box_min) * [math.cos(theta), math.sin(theta)]
        rate = normal @ direction  # < 0 on the edges the ray leaves through
        exit_t = np.min((normal @ start - offset)[rate < 0] / -rate[rate < 0])
        where = start + np.outer(s * exit_t, direction)
        physical = (where[:, 0] > 0) & (where[:, 0] < 1) & (np.abs(where[:, 1]) <= 1)
        m = len(s) if physical.all() else int(np.argmin(physical))
        out.append({"angle": angle, "s": s[:m], "points": where[:m]})
    return out


def _answer(client: ConductivityClient, points: np.ndarray, policy: str):
    """(K̃ [m, 2], K̃xy [m], inside [m]) for one request; raises ApiError."""
    a = client.conductivity(points[:, 0], points[:, 1], K, policy)
    kt = np.asarray(a.conductivity, dtype=float) / K  # a null (NaN) answer stays NaN
    return kt[:, :2], kt[:, 2], np.asarray(a.inside, dtype=bool)


def query(client: ConductivityClient, points: np.ndarray, policy: str) -> dict:
    """The service's K̃ (xx, yy) [m, 2] at (η, f) points [m, 2] (NaN where refused), K̃xy,
    the inside flags, the refusals [m] and the refusal messages' prefixes."""
    try:
        kt, kxy, inside = _answer(client, points, policy)
        return {"kt": kt, "kxy": kxy, "inside": inside, "refused": np.zeros(len(points), bool),
                "reasons": set()}
    except ApiError as err:
        if err.status != 422:
            raise
    m = len(points)
    out: dict[str, Any] = {"kt": np.full((m, 2), np.nan), "kxy": np.zeros(m),
                           "inside": np.zeros(m, bool), "refused": np.zeros(m, bool),
                           "reasons": set()}
    for i in range(m):  # one by one, so that each point's outcome is known
        try:
            out["kt"][i], out["kxy"][i], out["inside"][i] = (
                v[0] for v in _answer(client, points[i:i + 1], policy))
        except ApiError as err:
            if err.status != 422:
                raise
            out["refused"][i] = True
            out["reasons"].add(str(err).split(": ", 2)[1] if ": " in str(err) else str(err))
    return out


def ray_stats(s: np.ndarray, kt: np.ndarray, refused: np.ndarray) -> dict:
    """Figures of one ray under one policy; K̃ [m, 2] is NaN where refused."""
    answered = kt[~refused]
    step = np.max(np.abs(np.diff(kt, axis=0)), axis=1)  # [m − 1], NaN next to a refusal
    b = int(np.argmin(np.abs(s - 1.0)))  # the boundary point
    outside = s[:-1] > 1.0 + 1e-9  # steps between two points outside
    ratio = step[b] / np.max([*step[b - 1:b + 2:2], 1e-12])  # NaN if a neighbour is refused
    beyond = kt[b + 1:][~refused[b + 1:]]
    return {
        "reach": float(s[-1]), "answered": int(answered.shape[0]), "refused": int(refused.sum()),
        "min": float(np.min(answered)) if answered.size else math.nan,
        "max": float(np.max(answered)) if answered.size else math.nan,
        "bad": int(np.sum(~np.all(np.isfinite(answered) & (answered > 0), axis=1))),
        "boundary_ratio": float(ratio),  # NaN where a point next to the boundary is refused
        "outside_step": float(np.nanmax(step[outside])) if np.any(~np.isnan(step[outside]))
        else math.nan,
        "drift": float(np.max(np.abs(beyond - kt[b]))) if beyond.size else math.nan,
        "first_refused": float(s[refused][0]) if refused.any() else math.nan,
        "min_s": float(s[~refused][np.argmin(np.min(answered, axis=1))]) if answered.size
        else math.nan,
    }


def total(rows: list[dict]) -> dict:
    """The rays' figures combined."""
    def worst(key, fn):
        vals = [r[key] for r in rows if not math.isnan(r[key])]
        return float(fn(vals)) if vals else math.nan

    lowest = int(np.nanargmin([r["min"] for r in rows]))
    return {"answered": sum(r["answered"] for r in rows),
            "refused": sum(r["refused"] for r in rows), "bad": sum(r["bad"] for r in rows),
            "min": worst("min", min), "max": worst("max", max),
            "boundary_ratio": worst("boundary_ratio", max),
            "jumps": sum(r["boundary_ratio"] > JUMP for r in rows),
            "outside_step": worst("outside_step", max), "drift": worst("drift", max),
            "first_refused": worst("first_refused", min),
            "min_ray": lowest, "min_s": rows[lowest]["min_s"],
            "rays_refusing_outside": sum(not math.isnan(r["first_refused"])
                                         and r["first_refused"] > 1 for r in rows)}


def hull_range(local: Surrogate, region: ValidityRegion, per_axis: int = 81) -> tuple:
    """(least, greatest) K̃ of the network over the hull: a grid inside it, its vertices and
    points along its edges."""
    lo, hi = region.box_min, region.box_max
    grid = np.stack(np.meshgrid(*(np.linspace(lo[i], hi[i], per_axis) for i in (0, 1))),
                    -1).reshape(-1, 2)
    a = region.hull
    edges = (a[:, None] + np.linspace(0, 1, 33)[None, :, None]
             * (np.roll(a, -1, axis=0) - a)[:, None]).reshape(-1, 2)
    kt = local.dimensionless(*np.vstack([grid[region.contains(grid)], edges]).T)
    return float(kt.min()), float(kt.max())


def expected_refusals(policy: str, inside: np.ndarray, raw: np.ndarray) -> np.ndarray:
    """Where the documented policy must refuse: outside under reject, outside with a
    principal K̃ ≤ 0 of the network under extrapolate, nowhere under clamp."""
    if policy == "reject":
        return ~inside
    if policy == "extrapolate":
        return ~inside & ~np.all(raw > 0, axis=1)
    return np.zeros_like(inside)


def verdict_part(policy: str, t: dict, checks: dict, hull: tuple, rays: list[dict]) -> str:
    """One policy's clause of the verdict, from its combined figures."""
    n = t["answered"] + t["refused"]
    parts = [f"every one of {n} points answered" if not t["refused"] else
             f"{t['answered']} of {n} answered, {t['refused']} refused with 422"]
    if t["refused"]:
        where = {"reject": "every point outside the hull",
                 "extrapolate": "exactly where the network's principal K̃ ≤ 0"}.get(policy, "")
        if checks["refusals_as_documented"] and where:
            parts[-1] += f" ({where}, from s = {t['first_refused']:.2f})"
        else:
            parts[-1] += " (NOT where the documented policy refuses)"
    elif not checks["refusals_as_documented"]:
        parts.append("NOT refusing where the documented policy refuses")
    if t["bad"]:
        parts.append(f"BUG: {t['bad']} answers ≤ 0 or non-finite without a refusal")
    elif t["min"] < hull[0] - 1e-4 or t["max"] > hull[1] + 1e-4:
        ray = ray_name(rays[t["min_ray"]]["angle"])
        parts.append(f"positive and finite but beyond the network's range over the hull "
                     f"({hull[0]:.3f} to {hull[1]:.3f}): K̃ {t['min']:.3f} to {t['max']:.3f}, "
                     f"the least at s = {t['min_s']:.2f} on the {ray} ray")
    else:
        parts.append(f"positive, finite and within the network's range over the hull "
                     f"(K̃ {t['min']:.3f} to {t['max']:.3f})")
    if not math.isnan(t["drift"]):
        parts.append("constant beyond the hull" if t["drift"] < CONSTANT
                     else f"changing by up to {t['drift']:.3f} beyond the hull"
                     + (" (its nearest hull point moves along the edges)" if policy == "clamp"
                        else ""))
        parts.append("continuous at the boundary" if not t["jumps"]
                     else f"a jump at the boundary on {t['jumps']} rays")
    if checks["max_deviation"] > 1e-4:
        parts.append(f"differing from the in-process network by {checks['max_deviation']:.2g}")
    return f"{policy}: " + ", ".join(parts)


def _fmt(x: float, spec: str = ".3f") -> str:
    return "–" if math.isnan(x) else format(x, spec)


def table(policy: str, rays: list[dict], rows: list[dict], t: dict) -> list[str]:
    """The markdown table of one policy: one row per ray and one for all of them."""
    lines = [f"`outside={policy}`:", "",
             "| ray (scaled plane) | reach s | answered | refused | min K̃ | max K̃ | "
             "answers ≤ 0 or non-finite | boundary step / neighbours | continuous at s = 1 | "
             "largest step outside | change beyond s = 1 |", "|---|---|---|---|---|---|---|---|"
             "---|---|---|"]

    def row(name, r, reach, continuous):
        return (f"| {name} | {reach} | {r['answered']} | {r['refused']} | {_fmt(r['min'])} | "
                f"{_fmt(r['max'])} | {r['bad']} | {_fmt(r['boundary_ratio'], '.2f')} | "
                f"{continuous} | {_fmt(r['outside_step'], '.4f')} | {_fmt(r['drift'], '.4f')} |")

    def cont(ratio):
        return "n/a (refused)" if math.isnan(ratio) else ("yes" if ratio <= JUMP else "NO")

    for ray, r in zip(rays, rows):
        lines.append(row(f"{ray['angle']}° ({ray_name(ray['angle'])})", r, f"{r['reach']:.2f}",
                         cont(r["boundary_ratio"])))
    lines.append(row("**all**", t, "", "n/a (refused)" if math.isnan(t["boundary_ratio"])
                     else ("yes" if not t["jumps"] else f"NO on {t['jumps']} rays")))
    return lines


def figure(rays: list[dict], results: dict, path: Path) -> None:
    """K̃xx and K̃yy against s, one row per policy; refused points as × at the network's
    own value."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(results), 2, figsize=(11, 3.1 * len(results)), sharex=True,
                             squeeze=False)
    colours = [plt.get_cmap("tab10")(i) for i in range(10)]
    for row, (policy, per_ray) in enumerate(results.items()):
        for col, name in enumerate(("K̃xx", "K̃yy")):
            ax = axes[row, col]
            for i, (ray, res) in enumerate(zip(rays, per_ray)):
                c = colours[i % len(colours)]
                ax.plot(ray["s"], res["kt"][:, col], ".-", ms=3, lw=1, color=c,
                        label=f"{ray['angle']}° ({ray_name(ray['angle'])})")
                r = res["refused"]
                ax.plot(ray["s"][r], res["raw"][r, col], "x", ms=4, color=c, alpha=0.6)
            ax.axvline(1.0, color="k", lw=0.8, ls="--")
            ax.axhline(0.0, color="grey", lw=0.6, ls=":")
            ax.set_title(f"outside={policy}: {name}", fontsize=10)
            ax.set_ylabel(f"{name} (K/k)")
    for ax in axes[-1]:
        ax.set_xlabel("s, distance from the centroid / distance to the hull boundary")
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="lower center", ncol=len(rays),
               fontsize=8, title="ray (angle in the scaled plane); × refused (422), drawn at "
               "the network's own value", title_fontsize=8)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def measure(figures: Path | None = None, rays: int = RAYS, points: int = POINTS,
            reach: float = REACH) -> str:
    """``rays`` rays of ``points`` points each from s = 0 to ``reach``."""
    t0 = time.perf_counter()
    model = choose_model(None, None)
    proc, url = start_service(model)
    try:
        with ConductivityClient(url) as client:
            card = client.model()
            region = ValidityRegion.from_card(card)
            cast = cast_rays(region, rays, reach, points)
            results = {p: [query(client, ray["points"], p) for ray in cast] for p in MODES}
    finally:
        stop_service(proc)

    local = Surrogate(model)  # the same network in process, to check the service's answers
    assert local.sha256 == card["sha256"]
    hull = hull_range(local, region)
    summary = {"model": str(model.relative_to(ROOT)) if model.is_relative_to(ROOT) else
               str(model), "sha256": card["sha256"],
               "centroid": (centroid(region.hull).round(6) + 0.0).tolist(),
               "hull_range": hull, "k_W_per_mK": K,
               "rays": [{"angle_deg": r["angle"], "reach_s": float(r["s"][-1]),
                         "points": len(r["s"])} for r in cast], "policies": {}}
    body_tables, clauses = [], []
    for policy, per_ray in results.items():
        rows, refusal_ok, deviation, kxy = [], True, 0.0, 0.0
        for ray, res in zip(cast, per_ray):
            p = ray["points"]
            inside = region.contains(p)
            res["raw"] = local.dimensionless(p[:, 0], p[:, 1])
            target = local.dimensionless(*region.project(p).T) if policy == "clamp" \
                else res["raw"]
            ok = ~res["refused"]
            deviation = max(deviation, float(np.max(np.abs(res["kt"][ok] - target[ok]),
                                                    initial=0.0)))
            kxy = max(kxy, float(np.max(np.abs(res["kxy"][ok]), initial=0.0)))
            refusal_ok &= bool(np.array_equal(res["refused"],
                                              expected_refusals(policy, inside, res["raw"])))
            refusal_ok &= bool(np.array_equal(res["inside"][ok], inside[ok]))
            rows.append(ray_stats(ray["s"], res["kt"], res["refused"]))
        t = total(rows)
        checks = {"refusals_as_documented": refusal_ok, "max_deviation": deviation,
                  "max_abs_kxy": kxy,
                  "reasons": sorted(set().union(*(r["reasons"] for r in per_ray)))}
        summary["policies"][policy] = {**t, **checks, "rays": rows}
        body_tables += table(policy, cast, rows, t) + [""]
        clauses.append(verdict_part(policy, t, checks, hull, cast))
    verdict = "; ".join(clauses) + "."
    if figures is not None:
        figure(cast, results, figures / "stress_surrogate.png")
    seconds = time.perf_counter() - t0

    reaches = ", ".join(f"{r['angle']}° to s = {r['s'][-1]:.2f}" for r in cast
                        if r["s"][-1] < reach - 1e-9)
    body = "\n".join([
        f"Regenerate: `{command('stress-surrogate')}` (about {math.ceil(seconds)} s)", "",
        f"The shipped model (`{summary['model']}`, sha256 {card['sha256'][:12]}…) served by "
        f"`grainheat serve`. From the centroid of its validity hull (η = "
        f"{summary['centroid'][0]:.4f}, f = {summary['centroid'][1]:.4f}), {rays} rays at "
        f"even angles in the (η, f) plane scaled by the hull's extent, {points} points from "
        f"s = 0 to {reach:g} (s: distance / distance to the hull boundary along the ray), "
        "stopped before η ≤ 0, η ≥ 1 or |f| > 1"
        + (f" ({reaches})" if reaches else "") + f"; k = {K:g} W/(m·K), K̃ = K/k. One request "
        "per ray and policy, point by point where the batch is refused (422). Answers are "
        "checked against the same network in process (clamp: at the nearest hull point). "
        f"Continuous at s = 1: the step from s = 1 to the next point is at most {JUMP:g} × "
        "the larger of its neighbouring steps; steps are the larger of |ΔK̃xx|, |ΔK̃yy|.", "",
        "![K̃ along the rays under each policy](figures/stress_surrogate.png)", "",
        *body_tables, f"**Verdict:** {verdict}"])
    return body


if __name__ == "__main__":
    from suite import script_main

    script_main("stress-surrogate")
