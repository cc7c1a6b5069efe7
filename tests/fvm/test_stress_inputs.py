"""The FVM gives a surrogate of the stress its stress (issue 21): ``microstructure.stress``
uniform or per sub-region, passed by the onnx and http providers; a model that needs it and a
scene without it is a scene error naming ``microstructure.stress``."""
import numpy as np
import pytest

from grainheat.clients.fvm.coupling import (
    FunctionProvider,
    HttpProvider,
    Microstructure,
    MissingStress,
    OnlineCoupling,
    OnnxProvider,
)
from grainheat.clients.fvm.grid import Grid
from grainheat.clients.fvm.operators import BoundaryCondition as BC
from grainheat.clients.fvm.scene import SceneError, microstructure_of
from grainheat.clients.fvm.simulation import run_scene
from grainheat.services.inference.surrogate import Surrogate
from tests.fvm.state_scene import state_scene
from tests.inference.conftest import running_server
from tests.inference.state_model import write_state_model

pytest.importorskip("onnx")

MICRO = """[microstructure]
kind = "{kind}"
porosity = {porosity}
fabric = 0.02
{stress}
"""
STRESS = [2.0e5, 1.5e5, 1.0e4]
TABLE = [[[2.0e5, 1.5e5, 0.0], [1.0e5, 1.0e5, 2.0e4]], [[3.0e5, 2.0e5, 0.0], STRESS]]


@pytest.fixture(scope="module")
def state(tmp_path_factory):
    return write_state_model(tmp_path_factory.mktemp("state"))[0]


def _scene(tmp_path, state, stress: str, kind: str = "uniform", porosity: str = "0.14"):
    return state_scene(tmp_path, state, MICRO.format(kind=kind, porosity=porosity,
                                                     stress=stress))


def test_a_scene_gives_its_stress_to_the_onnx_provider(tmp_path, state):
    scene, base = _scene(tmp_path, state, f"stress = {STRESS}")
    grid = Grid.uniform(1.0, 0.5, 4, 2)
    micro = microstructure_of(scene.microstructure, grid, 40.0, base)
    np.testing.assert_array_equal(micro.stress, np.tile(STRESS, (8, 1)))
    result = run_scene(scene, base, keep_arrays=True)
    assert result["coupling"]["cells_sent"] == 8
    expected = Surrogate(state).conductivity(np.full(8, 0.14), np.full(8, 0.02), 40.0,
                                             stress=micro.stress)[0]
    provider = OnnxProvider(state)
    got = provider.conductivity(np.arange(8), micro.porosity, micro.fabric,
                                micro.conductivity, stress=micro.stress)
    np.testing.assert_allclose(got, expected, rtol=1e-12)
    assert provider.cells_outside == 0


def test_a_stress_per_sub_region_reaches_each_cell(tmp_path, state):
    scene, base = _scene(tmp_path, state, f"stress = {TABLE}", kind="subregions",
                         porosity="[[0.14, 0.14], [0.15, 0.15]]")
    micro = microstructure_of(scene.microstructure, Grid.uniform(1.0, 0.5, 4, 2), 40.0, base)
    # rows bottom to top, two columns of two cells each
    np.testing.assert_array_equal(micro.stress[[0, 1, 2, 3]], np.array(TABLE[0])[[0, 0, 1, 1]])
    np.testing.assert_array_equal(micro.stress[[4, 5, 6, 7]], np.array(TABLE[1])[[0, 0, 1, 1]])
    assert run_scene(scene, base)["coupling"]["cells_sent"] == 8


def test_a_model_of_the_stress_without_one_is_a_scene_error(tmp_path, state):
    scene, base = _scene(tmp_path, state, "")
    with pytest.raises(SceneError, match=r"^microstructure\.stress: the surrogate needs"):
        run_scene(scene, base)


@pytest.mark.parametrize("stress, message", [
    ("stress = [-1.0, -1.0, 0.0]", "mean stress"),
    ("stress = [1.0, 1.0]", "each entry is"),
    ("stress = []", "got \\[\\]"),
    ("stress = [[[1.0, 1.0, 0.0]], [[1.0, 1.0, 0.0], [1.0, 1.0, 0.0]]]", "one length"),
])
def test_a_bad_stress_is_refused_naming_it(tmp_path, state, stress, message):
    with pytest.raises(SceneError, match=message) as err:
        _scene(tmp_path, state, stress)
    assert "stress" in str(err.value)


def test_changed_cells_count_a_stress_change_relative_to_its_mean():
    a = Microstructure.build(3, 0.14, 0.0, 40.0, [[1e5, 1e5, 0.0]] * 3)
    moved = a.stress.copy()
    moved[1, 0] += 0.01e5  # 1 % of p
    moved[2, 2] += 0.001e5  # 0.1 % of p
    b = Microstructure(a.porosity, a.fabric, a.conductivity, moved)
    assert b.changed_cells(a, tolerance=0.005).tolist() == [1]
    assert b.changed_cells(a).tolist() == [1, 2]
    assert Microstructure.build(3, 0.14, 0.0, 40.0).changed_cells(a).tolist() == [0, 1, 2]
    assert np.array_equal(a.with_cells(np.array([1]), b).stress[1], moved[1])


def test_the_loop_passes_the_stress_only_when_there_is_one():
    seen = []

    def closure(porosity, fabric, k, **extra):
        seen.append(sorted(extra))
        return np.column_stack([k, k, 0 * k])

    grid = Grid.uniform(1.0, 0.5, 4, 2)
    bcs = {side: BC() for side in ("left", "right", "bottom", "top")}
    common = dict(grid=grid, bcs=bcs, temperature=0.0, dt=1.0, scheme="euler")
    OnlineCoupling.start(FunctionProvider(closure), Microstructure.build(8, 0.14, 0.0, 1.0),
                         1.0, 1.0, **common)
    loop = OnlineCoupling.start(FunctionProvider(closure),
                                Microstructure.build(8, 0.14, 0.0, 1.0, STRESS), 1.0, 1.0,
                                **common)
    loop.update(Microstructure.build(8, 0.14, 0.0, 1.0, [3e5, 1e5, 0.0]))
    assert seen == [[], ["stress"], ["stress"]]


def test_the_http_provider_passes_the_stress(state):
    micro = Microstructure.build(5, np.linspace(0.135, 0.15, 5), 0.02, 40.0,
                                 [[2e5, 1e5, 0.0], [1e5, 1e5, 1e4], STRESS, STRESS,
                                  [5e5, 4e5, -2e4]])
    expected = OnnxProvider(state).conductivity(np.arange(5), micro.porosity, micro.fabric,
                                                micro.conductivity, stress=micro.stress)
    with running_server(model=state) as url:
        provider = HttpProvider(url)
        try:
            got = provider.conductivity(np.arange(5), micro.porosity, micro.fabric,
                                        micro.conductivity, stress=micro.stress)
            np.testing.assert_allclose(got, expected, rtol=1e-12)
            with pytest.raises(MissingStress, match=r"^microstructure\.stress"):
                provider.conductivity(np.arange(5), micro.porosity, micro.fabric,
                                      micro.conductivity)
        finally:
            provider.close()
