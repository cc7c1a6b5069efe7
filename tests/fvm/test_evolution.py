"""The evolving-microstructure scene (issue 11): keyframe maps linear in time, online updates
that send only the cells that moved by more than the tolerance, tolerance 0 equal to
recomputing everything, and the shipped compaction scene through the real service."""
import os
import tomllib
from pathlib import Path

import numpy as np
import pytest

from grainheat.clients.fvm.coupling import FunctionProvider, Microstructure, OnlineCoupling
from grainheat.clients.fvm.grid import Grid
from grainheat.clients.fvm.operators import BoundaryCondition as BC
from grainheat.clients.fvm.scene import Scene
from grainheat.clients.fvm.simulation import run_scene

SCENES = Path(__file__).resolve().parents[2] / "clients" / "scenes"


def _k_of(porosity, fabric, k):
    """A smooth made-up closure: K falls with η, tilts with f."""
    f = fabric[:, 0] - fabric[:, 1]
    base = k * (0.5 - porosity)
    return np.column_stack([base * (1 + f), base * (1 - f), np.zeros_like(base)])


def test_the_changed_cell_set_is_exact_on_a_hand_made_schedule():
    """Six cells, three updates: drift below the tolerance is held back until it adds up
    past it (measured from what was last sent), k changes are always sent."""
    n = 6
    grid = Grid.uniform(0.6, 0.1, n, 1)
    bcs = {"left": BC("temperature", 1.0), "right": BC(), "top": BC(), "bottom": BC()}
    sent = []

    def provider(porosity, fabric, k):
        sent.append(porosity.size)
        return _k_of(porosity, fabric, k)

    eta0 = np.full(n, 0.15)
    loop = OnlineCoupling.start(FunctionProvider(provider), Microstructure.build(n, eta0, 0.0,
                                                                                1.0),
                                2650.0, 100.0, grid=grid, bcs=bcs, temperature=0.0, dt=1.0)
    tol = 0.01
    step1 = eta0 + np.array([0.0, 0.006, 0.02, 0.0, 0.0, 0.0])  # cell 2 only
    assert loop.update(Microstructure.build(n, step1, 0.0, 1.0), tol) == 1
    step2 = eta0 + np.array([0.0, 0.012, 0.02, 0.0, 0.0, 0.0])  # cell 1 adds up past tol
    assert loop.update(Microstructure.build(n, step2, 0.0, 1.0), tol) == 1
    k = np.ones(n)
    k[4] = 2.0
    fabric = np.zeros(n)
    fabric[5] = 0.011  # F moves by 0.0055 per component: below the tolerance
    assert loop.update(Microstructure.build(n, step2, fabric, k), tol) == 1  # cell 4 (k)
    assert sent == [6, 1, 1, 1]
    assert loop.current.porosity.tolist() == pytest.approx(step2.tolist())
    assert loop.current.fabric[5].tolist() == [0.5, 0.5, 0.0]  # not sent, kept as it was
    per = loop.report.per_update
    assert [e["cells_sent"] for e in per] == [1, 1, 1]
    assert all(e["refactorized"] for e in per)
    assert loop.update(Microstructure.build(n, step2, fabric, k), tol) == 0
    assert loop.report.per_update[-1]["refactorized"] is False


def _compaction(provider: dict, **evolution) -> Scene:
    data = tomllib.loads((SCENES / "compaction.toml").read_text())
    data["grid"] = {"nx": 20, "ny": 8}
    data["time"]["end"] = 600.0
    data["output"]["times"] = [300.0, 600.0]
    data["conductivity"] = provider
    for m, t in zip(data["evolution"]["maps"], (0.0, 100.0, 200.0, 300.0, 400.0, 500.0)):
        m["time"] = t
    data["evolution"].update(evolution)
    return Scene.model_validate(data)


def test_tolerance_zero_equals_recomputing_everything():
    """Same answer to 1e-10 K when every cell is re-queried and re-assembled at every
    update; fewer cells sent, and none once the last map (t = 500 s) is reached."""
    onnx = {"provider": "onnx"}
    changed = run_scene(_compaction(onnx, tolerance=0.0), SCENES, keep_arrays=True)
    everything = run_scene(_compaction(onnx, tolerance=0.0, resend_all=True), SCENES,
                           keep_arrays=True)
    for t in (300.0, 600.0):
        assert np.max(np.abs(changed["arrays"]["snapshots"][t]
                             - everything["arrays"]["snapshots"][t])) <= 1e-10
    assert changed["coupling"]["cells_sent"] < everything["coupling"]["cells_sent"]
    assert everything["coupling"]["cells_sent"] == 160 * changed["coupling"]["updates"]
    assert changed["coupling"]["cells_sent_per_update"][-9:] == [0] * 9  # 510 … 590 s


def test_a_tolerance_sends_fewer_cells_and_moves_the_answer_little():
    onnx = {"provider": "onnx"}
    exact = run_scene(_compaction(onnx, tolerance=0.0), SCENES)
    loose = run_scene(_compaction(onnx, tolerance=0.005), SCENES)
    assert loose["coupling"]["cells_sent"] < exact["coupling"]["cells_sent"] / 2
    costs = loose["coupling"]["online_updates"]
    assert costs["count"] == 60 - 1 and costs["with_cells_sent"] < costs["count"]
    for name in ("low", "high"):
        # η off by ≤ 0.005: K off by ~2 %, T by a fraction of a K (at most 0.27 K measured;
        # 0.5 K leaves twice that, where 1 K let a 4× worse coupling pass)
        for t in ("300", "600"):
            assert loose["probes_k"][name][t] == pytest.approx(exact["probes_k"][name][t],
                                                               abs=0.5)


def test_the_shipped_compaction_scene_through_the_real_service():
    """The scene file as shipped (provider http), shrunk in time, against a real
    ``grainheat serve``: the same answer as the in-process model."""
    from grainheat.services.inference.launch import start_service, stop_service
    from grainheat.services.inference.registry import default_model_path

    proc, url = start_service(default_model_path())
    try:
        os.environ["GRAINHEAT_URL"] = url
        http = run_scene(_compaction({"provider": "http"}), SCENES, keep_arrays=True)
    finally:
        os.environ.pop("GRAINHEAT_URL", None)
        stop_service(proc)
    local = run_scene(_compaction({"provider": "onnx"}), SCENES, keep_arrays=True)
    assert http["coupling"]["queries"] == local["coupling"]["queries"] > 10
    assert np.max(np.abs(http["arrays"]["snapshots"][600.0]
                         - local["arrays"]["snapshots"][600.0])) <= 1e-9


def test_an_evolution_needs_ordered_maps_from_zero():
    data = tomllib.loads((SCENES / "compaction.toml").read_text())
    data["evolution"]["maps"][0]["time"] = 5.0
    with pytest.raises(ValueError, match="first map is the start"):
        Scene.model_validate(data)
    data = tomllib.loads((SCENES / "compaction.toml").read_text())
    data["evolution"]["every"] = 2.5
    with pytest.raises(ValueError, match="multiple of dt"):
        Scene.model_validate(data)
