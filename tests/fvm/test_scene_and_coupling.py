"""Scenes, the online coupling loop, the fast path, and the OpenFOAM baseline."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from grainheat.clients.fvm.coupling import FunctionProvider, Microstructure, OnlineCoupling
from grainheat.clients.fvm.grid import Grid
from grainheat.clients.fvm.operators import BoundaryCondition as BC
from grainheat.clients.fvm.scene import SceneError, load_scene
from grainheat.clients.fvm.simulation import run_scene
from grainheat.clients.fvm.solver import TransientSolver

SCENES = Path(__file__).resolve().parents[2] / "clients" / "scenes"
# benchmarks/peers/fvm/README.md: OpenFOAM laplacianFoam at tol 1e-12 (6 decimals given)
OPENFOAM = {500: (52.606141, 30.224545), 1000: (72.397723, 59.195737),
            2000: (90.608578, 86.115908), 5000: (99.630070, 99.453103)}


def test_baseline_scene_matches_openfoam_to_1e_6_kelvin():
    scene, base = load_scene(SCENES / "baseline_isotropic.toml")
    result = run_scene(scene, base)
    for t, (mean, probe) in OPENFOAM.items():
        # the reference has 6 decimals: agreement within 1e-6 K allows its rounding (5e-7)
        assert result["mean_temperature_k"][str(t)] == pytest.approx(mean, abs=1e-6)
        assert result["probes_k"]["A"][str(t)] == pytest.approx(probe, abs=1e-6)
        assert result["probes_k"]["B"][str(t)] == pytest.approx(probe, abs=1e-6)


def test_static_scene_does_one_query_and_one_factorization():
    scene, base = load_scene(SCENES / "baseline_isotropic.toml")
    result = run_scene(scene, base)
    assert result["coupling"]["queries"] == 1 and result["coupling"]["cells_sent"] == 1280
    assert result["solver"]["factorizations"] == 1 and result["solver"]["assemblies"] == 1


def test_fast_path_equals_stepping():
    grid = Grid.uniform(2.0, 0.5, 20, 6)
    bcs = {"left": BC("flux", 50.0), "right": BC(), "top": BC("temperature", 10.0),
           "bottom": BC("temperature", 100.0)}
    k = np.column_stack([np.linspace(5, 50, grid.n), np.linspace(50, 5, grid.n),
                         np.zeros(grid.n)])
    fast = TransientSolver(grid, 2e5, k, bcs, 0.0, 2.0)
    slow = TransientSolver(grid, 2e5, k, bcs, 0.0, 2.0)
    rec = fast.march(300, [5, 77], [100, 300])
    assert fast._banded  # the compiled banded path ran
    for step in range(300):
        slow.step()
        assert rec["probes"][step] == pytest.approx(slow.temperature[[5, 77]], rel=1e-12)
        if step + 1 == 100:
            assert rec["snapshots"][0] == pytest.approx(slow.temperature, rel=1e-12)
    assert fast.temperature == pytest.approx(slow.temperature, rel=1e-12)
    assert rec["mean"][-1] == pytest.approx(slow.mean_temperature(), rel=1e-12)


def _k_of(porosity, fabric, k):
    """A smooth closure for the coupling tests: K̃ = (1 − η)² (1 ± f)/4."""
    f = fabric[:, 0] - fabric[:, 1]
    base = k * (1 - porosity) ** 2 / 4
    return np.column_stack([base * (1 + f), base * (1 - f), np.zeros_like(f)])


def test_changed_subregion_sends_only_its_cells_and_refactorizes_once():
    grid = Grid.uniform(1.0, 0.2, 20, 4)
    bcs = {"left": BC(), "right": BC(), "top": BC(), "bottom": BC("temperature", 100.0)}
    calls = []

    def fn(porosity, fabric, k):
        calls.append(porosity.size)
        return _k_of(porosity, fabric, k)

    micro = Microstructure.build(grid.n, 0.13, 0.0, 100.0)
    loop = OnlineCoupling.start(FunctionProvider(fn), micro, 2650.0, 100.0, grid=grid, bcs=bcs,
                                temperature=0.0, dt=1.0)
    loop.solver.march(10)
    same = Microstructure.build(grid.n, 0.13, 0.0, 100.0)
    assert loop.update(same) == 0  # nothing changed: no query, no refactorization
    loop.solver.march(10)
    assert loop.solver.stats.factorizations == 1
    x, y = grid.centres()
    porosity = np.where((x < 0.25) & (y < 0.1), 0.10, 0.13)  # one sub-region changes
    assert loop.update(Microstructure.build(grid.n, porosity, 0.0, 100.0)) == 10
    loop.solver.march(10)
    assert calls == [grid.n, 10]
    assert loop.report.queries == 2 and loop.report.cells_sent == grid.n + 10
    assert loop.solver.stats.factorizations == 2 and loop.solver.stats.assemblies == 2


def test_scene_with_schedule_and_outputs(tmp_path):
    scene_file = tmp_path / "scene.toml"
    scene_file.write_text((SCENES / "baseline_isotropic.toml").read_text()
                          .replace("end = 5000.0", "end = 200.0")
                          .replace("times = [500.0, 1000.0, 2000.0, 5000.0]",
                                   "times = [100.0, 200.0]")
                          .replace('kind = "uniform"\nporosity = 0.13',
                                   'kind = "subregions"\nporosity = [[0.13, 0.13], [0.13, 0.13]]')
                          + "\n[[schedule]]\ntime = 100.0\nkind = \"subregions\"\n"
                            "porosity = [[0.10, 0.13], [0.13, 0.13]]\nfabric = 0.0\n")
    out = subprocess.run([sys.executable, "-m", "grainheat.clients.cli", "fvm", "run",
                          str(scene_file), "--out", str(tmp_path / "out"), "--json"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    # the field provider's K does not depend on η, but ρc_p = ρs cps (1 − η) does
    assert result["coupling"]["cells_sent_per_update"] == [1280, 320]
    assert result["solver"]["factorizations"] == 2
    files = result["files"]
    assert len(files["maps"]) == 2 and len(files["vtk"]) == 2
    import meshio

    mesh = meshio.read(files["vtk"][1])
    assert mesh.cell_data["temperature_K"][0].shape == (1280,)
    series = np.loadtxt(files["series"], delimiter=",", skiprows=1)
    assert series.shape == (201, 4) and series[0, 1] == 0.0


@pytest.mark.parametrize("text, expect", [
    ("[domain]\nlx = -1\n", "domain.lx"),
    ("not toml [", "not valid TOML"),
])
def test_bad_scene_file_is_named(tmp_path, text, expect):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(SceneError, match=expect):
        load_scene(path)


def test_fast_path_with_a_nonsymmetric_matrix_uses_the_compiled_lu():
    """Small K_xy with a large C/dt: still diagonally dominant, not symmetric."""
    grid = Grid.uniform(1.0, 0.5, 12, 5)
    bcs = {"left": BC("temperature", 0.0), "right": BC(), "top": BC(),
           "bottom": BC("temperature", 100.0)}
    k = np.column_stack([np.linspace(5, 50, grid.n), np.full(grid.n, 20.0),
                         np.linspace(0.1, 0.4, grid.n)])
    fast = TransientSolver(grid, 2e6, k, bcs, 0.0, 1.0)
    slow = TransientSolver(grid, 2e6, k, bcs, 0.0, 1.0)
    assert abs(fast.operator.matrix - fast.operator.matrix.T).max() > 0
    fast.march(50)
    assert fast._banded  # compiled band LU path
    for _ in range(50):
        slow.step()
    assert fast.temperature == pytest.approx(slow.temperature, rel=1e-11, abs=1e-12)
