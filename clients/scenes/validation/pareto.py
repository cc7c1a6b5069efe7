"""``grainheat bench pareto``: run time against error on the validation scene (issue 12, the
FVM stage and the two K sources so far).

Each setting runs the whole validation scene on the shipped packing (``run_validation``,
its checks off) and reports, for K from direct homogenization of the sub-regions
("direct") and from the ANN through the service ("ann"), the three error figures of the
validation report (max over time of |T_FVM − T_DEM| / 100 K at A, at B and for the mean, %)
and the FVM's wall time. The front: the settings no other beats in both time and the worst
of the three errors. Not yet measured here: the RVE size and protocol of the database, the
other surrogates, the DEM reference's own settings, and the stress campaign.
"""
from __future__ import annotations

from typing import Any

Setting = tuple[str, dict[str, Any]]
QUICK: list[Setting] = [("40 × 8, Euler dt = 1 s", {"nx": 40, "ny": 8}),
                        ("80 × 16, Euler dt = 1 s", {}),
                        ("80 × 16, adaptive 0.1 K", {"fvm_tolerance": 0.1})]
FULL: list[Setting] = [*[(f"{nx} × {ny}, Euler dt = 1 s", {"nx": nx, "ny": ny})
          for nx, ny in ((40, 8), (80, 16), (160, 32), (320, 64))],
        *[(f"80 × 16, {scheme} dt = {dt:g} s", {"fvm_dt": dt, "fvm_scheme": scheme.lower()})
          for scheme in ("Euler", "BDF2") for dt in (5.0, 20.0, 100.0)],
        ("80 × 16, BDF2 dt = 1 s", {"fvm_scheme": "bdf2"}),
        *[(f"80 × 16, adaptive {tol:g} K", {"fvm_tolerance": tol}) for tol in (0.3, 0.1, 0.03)]]
SOURCES = (("direct", "without_ml"), ("ann", "with_ml"))


def pareto_front(points: list[dict], cost: str = "fvm_time_s",
                 error: str = "error_max") -> list[dict]:
    """The points no other point beats in both ``cost`` and ``error``, cheapest first (so
    along the front the cost rises and the error falls)."""
    front: list[dict] = []
    for p in sorted(points, key=lambda p: (p[cost], p[error])):
        if not front or p[error] < front[-1][error]:
            front.append(p)
    return front


def cheapest_within(points: list[dict], bound: float) -> dict | None:
    """The cheapest point with every error figure (A, B, mean) within ``bound`` %."""
    ok = [p for p in points if max(p["error_a"], p["error_b"], p["error_mean"]) <= bound]
    return min(ok, key=lambda p: p["fvm_time_s"]) if ok else None


def run_pareto(quick: bool = False, progress=None) -> dict:
    from grainheat.clients.fvm.scene import load_scene, run_scene
    from grainheat.services.inference.cli import choose_model

    from .packing import default_packing_path, load_packing
    from .scene import BASE_SCENE, ValidationSettings, run_validation

    packing = load_packing(default_packing_path())
    model = choose_model(None, None)
    scene, base = load_scene(BASE_SCENE)
    run_scene(scene, base)  # warm: the first run of a process pays one-off loading
    points: list[dict[str, Any]] = []
    refused = []
    for label, overrides in QUICK if quick else FULL:
        settings = ValidationSettings(checks=False, **overrides)
        try:
            result = run_validation(packing, model, settings)
        except ValueError as err:  # e.g. a grid finer than the disks
            refused.append({"setting": label, "reason": str(err)})
            continue
        result.pop("arrays")
        for source, run in SOURCES:
            e = result["errors_percent"][run]
            fvm = result["fvm"][run]
            points.append({"setting": label, "k_source": source,
                           "grid": result["grid"], "scheme": fvm["scheme"],
                           "steps": fvm["stepping"]["steps"],
                           "error_a": e["A"], "error_b": e["B"], "error_mean": e["mean"],
                           "error_max": max(e["A"], e["B"], e["mean"]),
                           "fvm_time_s": fvm["wall_time_s"]})
        if progress is not None:
            progress(label)
    return {"points": points, "refused": refused,
            "front": pareto_front(points),
            "cheapest_within_1_percent": cheapest_within(points, 1.0),
            "cheapest_within_2_percent": cheapest_within(points, 2.0),
            "dem_reference": "the shipped packing's frozen network, staged BDF2 (the "
                             "validation scene's default)",
            "quick": quick}
