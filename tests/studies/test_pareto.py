"""``grainheat bench pareto`` (issue 12): the front's definition on hand-made points, and
``--quick`` end to end on the shipped packing and database through the real service."""
import json
import math
import subprocess
import sys

from grainheat.clients.studies.pareto import cheapest_within, pareto_front


def _point(t, a, b, m):
    return {"online_s": t, "error_a": a, "error_b": b, "error_mean": m,
            "error_max": max(a, b, m)}


def test_the_front_keeps_only_what_nothing_beats():
    pts = [_point(1.0, 3, 1, 1), _point(2.0, 2, 2, 2), _point(1.5, 4, 1, 1),
           _point(3.0, 0.5, 0.9, 0.4), _point(4.0, 1.0, 0.2, 0.2)]
    front = pareto_front(pts)
    assert [p["online_s"] for p in front] == [1.0, 2.0, 3.0]  # 1.5 and 4.0 are beaten
    assert cheapest_within(pts, 1.0)["online_s"] == 3.0
    assert cheapest_within(pts, 0.1) is None


def _check_front(points, front, cost):
    costs = [p[cost] for p in front]
    errors = [p["error_max"] for p in front]
    assert costs == sorted(costs) and all(b < a for a, b in zip(errors, errors[1:]))
    assert all(p in points for p in front)
    # nothing off the front beats a front point in both cost and error
    for q in points:
        assert not any(q[cost] < p[cost] and q["error_max"] < p["error_max"] for p in front)


def _check_cheapest(points, best, bound, cost):
    within = [p for p in points if max(p["error_a"], p["error_b"], p["error_mean"]) <= bound]
    assert (best is None) == (not within)
    if best is not None:
        assert best[cost] == min(p[cost] for p in within)


def test_quick_pareto_end_to_end():
    out = subprocess.run([sys.executable, "-m", "grainheat.clients.cli", "bench", "pareto",
                          "--quick", "--json"], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    r = json.loads(out.stdout)
    # FVM: 4 settings × (direct, ann); surrogates: 1 setting × 4 sources; no RVE campaigns
    assert len(r["points"]) == 12 and not r["refused"] and "rve" not in r["stages"]
    walled = [p for p in r["points"] if p["grid"]["wall_resistance"]]
    assert len(walled) == 2 and all(p["grid"]["cells_y"] > 16 for p in walled)
    assert {p["k_source"] for p in r["points"]} == {"direct", "ann", "delaunay", "quadratic"}
    for p in r["points"]:
        assert all(math.isfinite(p[k]) and p[k] >= 0 for k in
                   ("error_a", "error_b", "error_mean", "online_s", "offline_s", "total_s"))
        assert p["online_s"] > 0 and p["steps"] > 0
        assert math.isclose(p["total_s"], p["online_s"] + p["offline_s"])
        assert (p["offline_s"] == 0) == (p["k_source"] == "direct")
    _check_front(r["points"], r["front"], "total_s")
    _check_front(r["points"], r["online"]["front"], "online_s")
    surrogates = [p for p in r["points"] if p["k_source"] != "direct"]
    _check_front(surrogates, r["with_a_surrogate"]["front"], "total_s")
    for bound in (1.0, 2.0):
        key = f"cheapest_within_{bound:g}_percent"
        _check_cheapest(r["points"], r[key], bound, "total_s")
        _check_cheapest(r["points"], r["online"][key], bound, "online_s")
        _check_cheapest(surrogates, r["with_a_surrogate"][key], bound, "total_s")
    for stage in r["stages"].values():
        _check_front(stage["points"], stage["front"], stage["cost"])
    # the DEM reference against the explicit pipe model: the default steps (and the former
    # staged ones) are within 0.1 % of 100 K (0.1 K) over the first 100 s, BDF2 at a uniform
    # 5 s is not better
    dem = {p["setting"]: p for p in r["stages"]["dem"]["points"]}
    default = dem["BDF4 error-controlled, 3e-4 K (default)"]
    assert default["error_max"] < 0.1
    assert dem["BDF2 staged (the former default)"]["error_max"] < 0.1
    assert dem["BDF2 uniform 5 s"]["error_max"] > default["error_max"]
    assert r["stages"]["dem"]["explicit"]["explicit_steps"] > 1000
