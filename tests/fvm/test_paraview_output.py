"""ParaView files of ``fvm run --out``: one ``.vtu`` per output time and the ``.pvd`` series
that lists them with their times; read back with meshio."""
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

meshio = pytest.importorskip("meshio")

SCENE = """
[domain]
lx = 1.0
ly = 0.5
[grid]
nx = 8
ny = 4
[microstructure]
kind = "uniform"
porosity = 0.13
[conductivity]
provider = "field"
kxx = 26.0
kyy = 26.0
[boundary.bottom]
kind = "temperature"
value = 100.0
[time]
dt = 10.0
end = 300.0
[output]
times = [100.0, 300.0]
"""


def test_fvm_out_writes_a_pvd_series_of_its_vtu_files(tmp_path):
    (tmp_path / "scene.toml").write_text(SCENE)
    out = tmp_path / "out"
    run = subprocess.run([sys.executable, "-m", "grainheat.clients.cli", "fvm", "run",
                          str(tmp_path / "scene.toml"), "--out", str(out), "--json"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    root = ET.parse(out / "temperature.pvd").getroot()
    assert root.get("type") == "Collection"
    entries = root.find("Collection").findall("DataSet")
    assert [float(e.get("timestep")) for e in entries] == [100.0, 300.0]
    means = []
    for entry in entries:
        assert "/" not in entry.get("file")  # relative: the folder moves as a whole
        mesh = meshio.read(out / entry.get("file"))
        assert mesh.cells[0].type == "quad" and len(mesh.cells[0].data) == 32
        temperature = mesh.cell_data["temperature_K"][0]
        assert temperature.shape == (32,)
        means.append(temperature.mean())
    assert 0 < means[0] < means[1] < 100  # heating from below
    assert np.all(mesh.cell_data["Kxx"][0] == 26.0)
