"""The FVM gives a surrogate of the coordination its coordination: ``microstructure.coordination``
(a number, per sub-region, or a file's array), passed by the onnx and http providers and
interpolated in an evolution like the stress; a model that needs it and a scene without it is
a scene error naming ``microstructure.coordination``."""

import numpy as np
import pytest

from grainheat.clients.fvm.coupling import (
    FunctionProvider,
    HttpProvider,
    Microstructure,
    MissingCoordination,
    OnlineCoupling,
    OnnxProvider,
)
from grainheat.clients.fvm.grid import Grid
from grainheat.clients.fvm.operators import BoundaryCondition as BC
from grainheat.clients.fvm.scene import SceneError, load_scene, microstructure_of
from grainheat.clients.fvm.simulation import _events, run_scene
from grainheat.services.inference.surrogate import Surrogate
from tests.fvm.state_scene import SCENE, state_scene
from tests.inference.conftest import running_server
from tests.inference.state_model import WITH_Z, write_state_model

pytest.importorskip("onnx")

UNIFORM = """[microstructure]
kind = "{kind}"
porosity = {porosity}
fabric = 0.02
stress = [2.0e5, 1.5e5, 1.0e4]
{coordination}
"""
STRESS = [2.0e5, 1.5e5, 1.0e4]
GRID = Grid.uniform(1.0, 0.5, 4, 2)


@pytest.fixture(scope="module")
def state(tmp_path_factory):
    """A model of (η, f, s, ln p, z)."""
    return write_state_model(tmp_path_factory.mktemp("five"), inputs=WITH_Z, seed=4)[0]


def _scene(tmp_path, state, micro: str):
    return state_scene(tmp_path, state, micro)


def _uniform(coordination: str, kind: str = "uniform", porosity: str = "0.14") -> str:
    return UNIFORM.format(kind=kind, porosity=porosity, coordination=coordination)


def test_a_scene_gives_its_coordination_to_the_onnx_provider(tmp_path, state):
    scene, base = _scene(tmp_path, state, _uniform("coordination = 3.8"))
    micro = microstructure_of(scene.microstructure, GRID, 40.0, base)
    np.testing.assert_array_equal(micro.coordination, np.full(8, 3.8))
    result = run_scene(scene, base, keep_arrays=True)
    assert result["coupling"]["cells_sent"] == 8
    expected = Surrogate(state).conductivity(np.full(8, 0.14), np.full(8, 0.02), 40.0,
                                             stress=micro.stress,
                                             coordination=micro.coordination)[0]
    provider = OnnxProvider(state)
    got = provider.conductivity(np.arange(8), micro.porosity, micro.fabric,
                                micro.conductivity, stress=micro.stress,
                                coordination=micro.coordination)
    np.testing.assert_allclose(got, expected, rtol=1e-12)
    assert provider.cells_outside == 0
    # the run used z: another z, other temperatures
    scene, base = _scene(tmp_path, state, _uniform("coordination = 4.3"))
    other = run_scene(scene, base, keep_arrays=True)
    assert np.max(np.abs(other["arrays"]["mean"] - result["arrays"]["mean"])) > 1e-9


def test_a_coordination_per_sub_region_and_from_a_file_reaches_each_cell(tmp_path, state):
    table = [[3.2, 4.1], [3.6, 3.9]]  # rows bottom to top, two columns of two cells each
    scene, base = _scene(tmp_path, state, _uniform(f"coordination = {table}",
                                                   kind="subregions",
                                                   porosity="[[0.14, 0.14], [0.15, 0.15]]"))
    micro = microstructure_of(scene.microstructure, GRID, 40.0, base)
    np.testing.assert_array_equal(micro.coordination, [3.2, 3.2, 4.1, 4.1, 3.6, 3.6, 3.9, 3.9])
    assert run_scene(scene, base)["coupling"]["cells_sent"] == 8
    z = np.linspace(3.1, 4.4, 8).reshape(2, 4)
    np.savez(tmp_path / "micro.npz", porosity=np.full((2, 4), 0.14),
             fabric=np.full((2, 4), 0.02), stress=np.tile(STRESS, (2, 4, 1)), coordination=z)
    path = tmp_path / "scene.toml"
    path.write_text(SCENE.format(micro='[microstructure]\nkind = "file"\npath = "micro.npz"'))
    scene, base = load_scene(path)
    micro = microstructure_of(scene.microstructure, GRID, 40.0, base)
    np.testing.assert_array_equal(micro.coordination, z.ravel())
    np.testing.assert_array_equal(micro.stress, np.tile(STRESS, (8, 1)))
    assert run_scene(scene, base)["coupling"]["cells_sent"] == 8


def test_a_model_of_the_coordination_without_one_is_a_scene_error(tmp_path, state):
    scene, base = _scene(tmp_path, state, _uniform(""))
    with pytest.raises(SceneError, match=r"^microstructure\.coordination: the surrogate needs"):
        run_scene(scene, base)


@pytest.mark.parametrize("coordination, message", [
    ("coordination = -1.0", r"coordination: values must lie in \[0"),
    ("coordination = nan", r"microstructure\.coordination\.float: Input should be a finite"),
    ("coordination = []", r"coordination: a number or a table"),
    ("coordination = [3.0, 4.0]", r"microstructure\.coordination\.list\[list\[float\]\]\.0"),
    ("coordination = [[3.0], [3.0, 4.0]]", "one length"),
])
def test_a_bad_coordination_is_refused_naming_it(tmp_path, state, coordination, message):
    with pytest.raises(SceneError, match=message):
        _scene(tmp_path, state, _uniform(coordination))


def test_microstructure_checks_and_tracks_the_coordination():
    with pytest.raises(ValueError, match=r"coordination must be finite and ≥ 0 .*cells \[1\]"):
        Microstructure.build(3, 0.14, 0.0, 40.0, coordination=[4.0, -0.5, 4.0])
    with pytest.raises(ValueError, match="one number for all cells or one per cell"):
        Microstructure.build(3, 0.14, 0.0, 40.0, coordination=[4.0, 4.0])
    a = Microstructure.build(3, 0.14, 0.0, 40.0, coordination=4.0)
    b = Microstructure(a.porosity, a.fabric, a.conductivity, None,
                       np.array([4.0, 4.01, 4.0001]))
    assert b.changed_cells(a, tolerance=0.001).tolist() == [1]
    assert b.changed_cells(a).tolist() == [1, 2]
    assert Microstructure.build(3, 0.14, 0.0, 40.0).changed_cells(a).tolist() == [0, 1, 2]
    assert a.with_cells(np.array([1]), b).coordination.tolist() == [4.0, 4.01, 4.0]
    assert sorted(b.extra_inputs(np.array([0, 2]))) == ["coordination"]


def test_the_loop_passes_the_coordination_only_when_there_is_one():
    seen = []

    def closure(porosity, fabric, k, **extra):
        seen.append({key: np.asarray(v).tolist() for key, v in extra.items()})
        return np.column_stack([k, k, 0 * k])

    grid = Grid.uniform(1.0, 0.5, 2, 1)
    bcs = {side: BC() for side in ("left", "right", "bottom", "top")}
    common = dict(grid=grid, bcs=bcs, temperature=0.0, dt=1.0, scheme="euler")
    OnlineCoupling.start(FunctionProvider(closure), Microstructure.build(2, 0.14, 0.0, 1.0),
                         1.0, 1.0, **common)
    loop = OnlineCoupling.start(FunctionProvider(closure),
                                Microstructure.build(2, 0.14, 0.0, 1.0, coordination=4.0),
                                1.0, 1.0, **common)
    loop.update(Microstructure.build(2, 0.14, 0.0, 1.0, coordination=[4.0, 3.5]))
    assert seen == [{}, {"coordination": [4.0, 4.0]}, {"coordination": [3.5]}]


def test_an_evolution_interpolates_the_coordination(tmp_path, state):
    maps = "\n".join(f"""[[evolution.maps]]
time = {t}
kind = "uniform"
porosity = 0.14
fabric = 0.02
stress = {STRESS}
{z}
""" for t, z in ((0.0, "coordination = 3.2"), (4.0, "coordination = 4.0")))
    scene, base = _scene(tmp_path, state, "[evolution]\nevery = 1.0\n\n" + maps)
    events = _events(scene, GRID, base)
    assert [e.time for e in events] == [0.0, 1.0, 2.0, 3.0, 4.0]
    np.testing.assert_allclose([e.micro().coordination[0] for e in events],
                               [3.2, 3.4, 3.6, 3.8, 4.0])
    assert run_scene(scene, base)["coupling"]["updates"] >= 1
    scene, base = _scene(tmp_path, state, "[evolution]\nevery = 1.0\n\n"
                         + maps.replace("coordination = 4.0", ""))
    with pytest.raises(SceneError, match=r"coordination in every map or in none"):
        run_scene(scene, base)


def test_the_http_provider_passes_the_coordination(state):
    micro = Microstructure.build(5, np.linspace(0.135, 0.15, 5), 0.02, 40.0, STRESS,
                                 [3.2, 3.5, 3.9, 4.1, 4.3])
    expected = OnnxProvider(state).conductivity(np.arange(5), micro.porosity, micro.fabric,
                                                micro.conductivity, stress=micro.stress,
                                                coordination=micro.coordination)
    with running_server(model=state) as url:
        provider = HttpProvider(url)
        try:
            got = provider.conductivity(np.arange(5), micro.porosity, micro.fabric,
                                        micro.conductivity, stress=micro.stress,
                                        coordination=micro.coordination)
            np.testing.assert_allclose(got, expected, rtol=1e-12)
            with pytest.raises(MissingCoordination, match=r"^microstructure\.coordination"):
                provider.conductivity(np.arange(5), micro.porosity, micro.fabric,
                                      micro.conductivity, stress=micro.stress)
        finally:
            provider.close()
