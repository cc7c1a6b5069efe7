"""Where the steady-state stop may fall in an adaptive scene with online updates (issue 27):
only after the last update (simulation._march_adaptive), however early the field settles
before it. A thin box settles in ~10³ s; an update at 5·10⁴ s; the run may stop only after."""
import tomllib
from pathlib import Path

import numpy as np

from grainheat.clients.fvm.scene import Scene
from grainheat.clients.fvm.simulation import run_scene

SCENES = Path(__file__).resolve().parents[2] / "clients" / "scenes"


def _thin_scene(schedule):
    data = tomllib.loads((SCENES / "baseline_isotropic.toml").read_text())
    data.update(domain={"lx": 0.2, "ly": 0.05}, grid={"nx": 4, "ny": 4}, probes=[],
                profiles=[], schedule=schedule)
    data["time"] = {"dt": 1.0, "end": 1e5, "tolerance": 1e-3, "steady_stop": True}
    data["output"] = {"times": [1e4, 9e4]}
    return Scene.model_validate(data)


def test_the_steady_stop_comes_only_after_the_last_update():
    change = {"time": 5e4, "kind": "uniform", "porosity": 0.2, "fabric": 0.0}
    r = run_scene(_thin_scene([change]), SCENES, keep_arrays=True)
    stop = r["stepping"]["steady_state_stop_s"]
    times = r["arrays"]["times"]
    assert np.min(np.abs(times - 5e4)) < 1e-6  # the update's time is a step
    assert stop is None or stop >= 5e4
    # without the update the same box stops long before 5·10⁴ s (the rule is not idle)
    alone = run_scene(_thin_scene([]), SCENES)["stepping"]["steady_state_stop_s"]
    assert alone is not None and alone < 5e4
