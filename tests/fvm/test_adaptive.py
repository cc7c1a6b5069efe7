"""Error-controlled FVM steps (issue 11) against known answers: the 1-D slab's series
solution, the output and update times hit exactly, the steady-state stop, and the scene's
report of what it did."""
import tomllib
from pathlib import Path

import numpy as np
import pytest

from grainheat.clients.fvm.grid import Grid
from grainheat.clients.fvm.scene import Scene
from grainheat.clients.fvm.simulation import run_scene
from grainheat.clients.fvm.solver import TransientSolver

from .test_solver import RHO_CP, SLAB, K, slab_exact

SCENES = Path(__file__).resolve().parents[2] / "clients" / "scenes"


def _slab(dt=1.0, ny=32):
    grid = Grid.uniform(0.1, 0.5077, 1, ny)
    return grid, TransientSolver(grid, RHO_CP, [K, K, 0.0], SLAB, 0.0, dt)


def test_the_slab_in_a_tenth_of_the_steps_at_no_more_error_than_euler_at_1_s():
    """Against a converged reference on the same grid (BDF2, dt = 0.05 s): implicit Euler at
    dt = 1 s for 2000 s against the controller at 0.05 K, which must be at least as
    accurate with ≥ 10× fewer steps. Both are also within 0.5 K of the series solution
    (the 32-cell grid's own error)."""
    grid, fine = _slab()
    fine_solver = TransientSolver(grid, RHO_CP, [K, K, 0.0], SLAB, 0.0, 0.05, scheme="bdf2")
    fine_solver.march(40_000)
    _, euler = _slab(1.0)
    euler.march(2000)
    _, adaptive = _slab(0.1)
    record = adaptive.integrate_adaptive(2000.0, 0.05, output_times=[500.0])
    error_euler = np.max(np.abs(euler.temperature - fine_solver.temperature))
    error_adaptive = np.max(np.abs(adaptive.temperature - fine_solver.temperature))
    assert error_adaptive <= error_euler
    assert record["counts"]["steps"] * 10 <= 2000
    exact = slab_exact(grid.yc, 2000.0)
    assert np.max(np.abs(adaptive.temperature - exact)) < 0.5
    assert set(record["snapshots"]) == {500.0, 2000.0}


def test_the_steady_state_stop_answers_every_later_output():
    """A thin slab reaches steady state (100 K) within ~2000 s of 10⁵ s: the run stops
    early, says when, and the output at 9·10⁴ s is the steady answer within the
    tolerance."""
    grid = Grid.uniform(0.1, 0.05, 1, 8)
    solver = TransientSolver(grid, RHO_CP, [K, K, 0.0], SLAB, 0.0, 1.0)
    record = solver.integrate_adaptive(1e5, 1e-3, output_times=[9e4])
    stop = record["counts"]["steady_state_stop_s"]
    assert stop is not None and stop < 9e4
    assert np.max(np.abs(record["snapshots"][9e4] - 100.0)) <= 1e-3
    assert record["times"][-1] == pytest.approx(stop)


def _scene(time: dict, schedule=None) -> Scene:
    data = tomllib.loads((SCENES / "baseline_isotropic.toml").read_text())
    data["grid"] = {"nx": 20, "ny": 4}
    data["time"] = {**data["time"], **time}
    if schedule is not None:
        data["schedule"] = schedule
    return Scene.model_validate(data)


def test_a_scene_with_a_tolerance_reports_its_steps_and_hits_its_times():
    """Output and schedule times that are not multiples of the first step are allowed and
    hit exactly; the report says how many steps, solves and factorizations it took."""
    change = {"time": 777.7, "kind": "uniform", "porosity": 0.13, "fabric": 0.0}
    scene = _scene({"dt": 3.0, "tolerance": 0.05, "steady_stop": False}, schedule=[change])
    scene.output["times"] = [123.4, 2000.0, 5000.0]
    r = run_scene(scene, SCENES, keep_arrays=True)
    times = r["arrays"]["times"]
    for t in (123.4, 777.7, 2000.0, 5000.0):
        assert np.min(np.abs(times - t)) < 1e-9 * t
    counts = r["stepping"]
    assert r["steps"] == counts["steps"] < 5000 / 10
    assert counts["solves"] == 3 * (counts["steps"] + counts["rejected_steps"])
    assert r["solver"]["factorizations"] == counts["factorizations"] > 0
    assert r["scheme"] == "adaptive, 0.05 K"
    fixed = run_scene(_scene({"dt": 0.5, "scheme": "bdf2"}), SCENES)
    for t in ("2000", "5000"):
        for name in ("A", "B"):
            assert r["probes_k"][name][t] == pytest.approx(fixed["probes_k"][name][t],
                                                           abs=0.1)


def test_without_a_tolerance_off_grid_times_are_still_refused():
    with pytest.raises(ValueError, match="not a multiple of dt"):
        Scene.model_validate({**_scene({"dt": 1.0}).model_dump(),
                              "output": {"times": [0.5]}})


def _imported(*args: str) -> str:
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-X", "importtime", "-m", "grainheat.clients.cli",
                          *args], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stderr


def test_a_command_imports_only_what_it_uses():
    """``grainheat --help`` imports neither numpy nor pydantic-settings; ``fvm run`` of a
    diagonal-K scene no numba, web stack or HDF5 (issue 11: whole-process time)."""
    names = {line.split("|")[-1].strip() for line in _imported("--help").splitlines()}
    assert not {"numpy", "pydantic_settings", "scipy"} & names
    run = _imported("fvm", "run", str(SCENES / "baseline_isotropic.toml"), "--json")
    names = {line.split("|")[-1].strip() for line in run.splitlines()}
    assert not {"numba", "fastapi", "onnxruntime", "h5py", "torch", "tqdm"} & names


def test_the_controllers_overshoot_is_within_its_tolerance_and_not_a_warning():
    """Richardson-extrapolated Euler is not monotone: heating a thin box to its steady state
    it overshoots 100 K by about 1e-4 K. The maximum-principle check reports the excursion
    (held false) and that it lies within the tolerance, so no warning is raised; the same
    run with implicit Euler holds the bounds to round-off."""
    data = tomllib.loads((SCENES / "baseline_isotropic.toml").read_text())
    data.update(domain={"lx": 0.44, "ly": 0.087}, grid={"nx": 10, "ny": 2}, probes=[],
                profiles=[])
    data["time"] = {"dt": 1.0, "end": 5000.0, "tolerance": 0.1, "steady_stop": False}
    r = run_scene(Scene.model_validate(data), SCENES)
    mp = r["maximum_principle"]
    assert not mp["held"] and 100.0 < mp["max_k"] <= 100.0 + 0.1 and mp["within_tolerance"]
    assert not any("maximum principle" in w for w in r["solver"]["warnings"])
    data["time"] = {"dt": 1.0, "end": 5000.0}
    euler = run_scene(Scene.model_validate(data), SCENES)["maximum_principle"]
    assert euler["held"] and "within_tolerance" not in euler
