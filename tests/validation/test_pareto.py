"""``grainheat bench pareto`` (issue 12, the FVM stage): the front's definition on hand-made
points, and ``--quick`` end to end on the shipped packing through the real service."""
import json
import math
import subprocess
import sys

from grainheat.clients.scenes.validation.pareto import cheapest_within, pareto_front


def _point(t, a, b, m):
    return {"fvm_time_s": t, "error_a": a, "error_b": b, "error_mean": m,
            "error_max": max(a, b, m)}


def test_the_front_keeps_only_what_nothing_beats():
    pts = [_point(1.0, 3, 1, 1), _point(2.0, 2, 2, 2), _point(1.5, 4, 1, 1),
           _point(3.0, 0.5, 0.9, 0.4), _point(4.0, 1.0, 0.2, 0.2)]
    front = pareto_front(pts)
    assert [p["fvm_time_s"] for p in front] == [1.0, 2.0, 3.0]  # 1.5 and 4.0 are beaten
    assert cheapest_within(pts, 1.0)["fvm_time_s"] == 3.0
    assert cheapest_within(pts, 0.1) is None


def test_quick_pareto_end_to_end():
    out = subprocess.run([sys.executable, "-m", "grainheat.clients.cli", "bench", "pareto",
                          "--quick", "--json"], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    r = json.loads(out.stdout)
    assert len(r["points"]) == 6 and not r["refused"]  # 3 settings × 2 K sources
    for p in r["points"]:
        assert all(math.isfinite(p[k]) and p[k] >= 0
                   for k in ("error_a", "error_b", "error_mean", "fvm_time_s"))
        assert p["fvm_time_s"] > 0 and p["steps"] > 0
    front = r["front"]
    times = [p["fvm_time_s"] for p in front]
    errors = [p["error_max"] for p in front]
    assert times == sorted(times) and all(b < a for a, b in zip(errors, errors[1:]))
    assert all(p in r["points"] for p in front)
    for bound, best in ((1.0, r["cheapest_within_1_percent"]),
                        (2.0, r["cheapest_within_2_percent"])):
        within = [p for p in r["points"]
                  if max(p["error_a"], p["error_b"], p["error_mean"]) <= bound]
        assert (best is None) == (not within)
        if best is not None:
            assert best["fvm_time_s"] == min(p["fvm_time_s"] for p in within)
