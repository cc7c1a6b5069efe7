"""The small scene that the state-aware input tests run (tests/fvm/test_stress_inputs.py,
test_coordination_inputs.py): 4 × 2 cells through the onnx provider and a test model."""
import shutil

from grainheat.clients.fvm.scene import load_scene
from grainheat.services.contracts.card import card_path

SCENE = """
[domain]
lx = 1.0
ly = 0.5

[grid]
nx = 4
ny = 2

[material]
conductivity = 40.0

{micro}

[conductivity]
provider = "onnx"
model = "state.onnx"

[boundary.bottom]
kind = "temperature"
value = 100.0

[time]
dt = 1.0
end = 5.0
"""


def state_scene(tmp_path, model, micro: str):
    """``SCENE`` with the ``micro`` section(s), the model copied beside it as state.onnx;
    returns :func:`load_scene`'s (scene, base)."""
    shutil.copy(model, tmp_path / "state.onnx")
    shutil.copy(card_path(model), card_path(tmp_path / "state.onnx"))
    path = tmp_path / "scene.toml"
    path.write_text(SCENE.format(micro=micro))
    return load_scene(path)
