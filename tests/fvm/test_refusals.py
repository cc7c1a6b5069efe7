"""Solvers refuse or flag what they cannot answer (issue 15): Crank–Nicolson beyond its
oscillation-free limit warns, and every run says whether the discrete maximum principle held."""
import tomllib
from pathlib import Path

import pytest

from grainheat.clients.fvm.scene import BYTES_PER_CELL, Scene, SceneError
from grainheat.clients.fvm.simulation import run_scene

BASE = tomllib.loads((Path(__file__).resolve().parents[2] / "clients" / "scenes" /
                      "baseline_isotropic.toml").read_text())


def _scene(scheme: str, dt: float, end: float, nx: int = 10, ny: int = 4) -> Scene:
    raw = {**BASE, "grid": {"nx": nx, "ny": ny},
           "time": {"dt": dt, "end": end, "scheme": scheme}, "output": {"times": [dt, end]}}
    return Scene.model_validate(raw, strict=True)


def test_implicit_euler_at_a_huge_step_holds_the_maximum_principle():
    result = run_scene(_scene("euler", 1e9, 2e9), Path("."))
    mp = result["maximum_principle"]
    assert mp["checked"] and mp["held"] and mp["guaranteed"], mp
    assert mp["bounds_k"] == [0.0, 100.0]
    assert result["final_mean_temperature_k"] == pytest.approx(100.0, rel=1e-6)
    assert not result["solver"]["warnings"]


def test_bdf2_at_a_huge_step_is_bounded_but_the_check_reports_its_overshoot():
    """BDF2 is L-stable but not monotone: after its Euler start it overshoots 100 K by about
    6e-5 K here. The check says so (held false) rather than hiding it."""
    result = run_scene(_scene("bdf2", 1e9, 2e9), Path("."))
    mp = result["maximum_principle"]
    assert mp["checked"] and not mp["held"] and 100.0 < mp["max_k"] < 100.0 + 1e-3
    assert not mp["guaranteed"]  # diagonal K, but BDF2 is not monotone
    assert any("maximum principle failed" in w for w in result["solver"]["warnings"])


def test_crank_nicolson_beyond_its_limit_warns_and_the_check_fails():
    """At dt = 1e9 s the stiff modes' factor (1 − λdt/2)/(1 + λdt/2) is about −1: the bed
    rings around 100 K (the issue's 200 K, then 0.003 K) instead of settling."""
    result = run_scene(_scene("crank-nicolson", 1e9, 2e9), Path("."))
    warnings = result["solver"]["warnings"]
    assert any("oscillation-free limit" in w and "bdf2" in w for w in warnings)
    mp = result["maximum_principle"]
    assert mp["checked"] and not mp["held"] and mp["max_k"] > 100.0


def test_crank_nicolson_within_its_limit_is_silent():
    scene = _scene("crank-nicolson", 1.0, 10.0)
    result = run_scene(scene, Path("."))
    assert not result["solver"]["warnings"] and result["maximum_principle"]["held"]


def test_a_flux_side_is_not_checked_and_says_why():
    raw = {**BASE, "grid": {"nx": 6, "ny": 3}, "time": {"dt": 10.0, "end": 100.0},
           "output": {"times": [100.0]},
           "boundary": {"bottom": {"kind": "flux", "value": 50.0}}}
    mp = run_scene(Scene.model_validate(raw, strict=True), Path("."))["maximum_principle"]
    assert not mp["checked"] and "flux" in mp["why"]


def test_limits_are_refused_before_allocation_and_can_be_raised():
    scene = _scene("euler", 1e-3, 2000.0)  # 2 000 000 steps
    with pytest.raises(SceneError, match="--max-steps"):
        scene.check_limits()
    # with a tolerance dt is only the first step: the same scene is not refused for its steps
    scene.model_copy(update={"time": scene.time.model_copy(update={"tolerance": 0.1})}) \
        .check_limits()
    scene.check_limits(max_steps=2_000_000)
    big = _scene("euler", 1.0, 2.0, nx=2048, ny=1024)
    with pytest.raises(SceneError, match="--max-cells"):
        big.check_limits()
    with pytest.raises(SceneError, match="GiB"):
        big.check_limits(max_cells=4096 * 4096, max_memory_gib=2.0)


def test_a_full_tensor_is_checked_though_not_guaranteed_and_its_excursion_reported():
    """Kxy = 0.99 √(Kxx Kyy): the exact solution stays in [0, 100] K (any SPD K), the
    nine-point scheme does not: it undershoots by tens of kelvin (docs/benchmarks.md, the FVM
    stress campaign), and the check and a warning say so. At Kxy = 0.25 √(Kxx Kyy) it holds."""
    def run(rho):
        raw = {**BASE, "grid": {"nx": 12, "ny": 12}, "domain": {"lx": 0.5, "ly": 0.5},
               "time": {"dt": 100.0, "end": 5000.0}, "output": {"times": [5000.0]},
               "conductivity": {"provider": "field", "kxx": 26.0, "kyy": 26.0,
                                "kxy": rho * 26.0}, "probes": [], "profiles": []}
        return run_scene(Scene.model_validate(raw, strict=True), Path("."))

    bad = run(0.99)
    mp = bad["maximum_principle"]
    assert mp["checked"] and not mp["guaranteed"] and not mp["held"] and mp["min_k"] < -1.0
    assert any("maximum principle failed" in w and "K_xy" in w
               for w in bad["solver"]["warnings"])
    mild = run(0.25)["maximum_principle"]
    assert mild["checked"] and not mild["guaranteed"] and mild["held"]


def test_the_memory_estimate_of_a_tolerance_run_does_not_count_end_over_dt(capsys):
    """With a tolerance dt is only the first step (issue 25): end / dt = 5·10⁹ steps of
    series (160 GB) refused a run that takes a few hundred steps. The estimate counts the
    cells and the output fields; the run itself goes through the dispatcher."""
    scene = _scene("euler", 1e-6, 5000.0)
    adaptive = scene.model_copy(update={"time": scene.time.model_copy(
        update={"tolerance": 0.5})})
    cells = 10 * 4
    assert adaptive.memory_estimate() == BYTES_PER_CELL * cells + 8 * cells * 2
    assert scene.memory_estimate() > 1e10  # the fixed-step run does store 5·10⁹ steps
    adaptive.check_limits()
    with pytest.raises(SceneError, match="GiB"):
        scene.check_limits(max_steps=10**10)
