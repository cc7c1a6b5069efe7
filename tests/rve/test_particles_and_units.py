"""What the DEM side writes for others: VTK particles (ParaView, read back with meshio) and a
``units`` attribute on every HDF5 dataset (an RVE file, the database's arrays, a packing)."""
import h5py
import numpy as np
import pytest

from grainheat.db.store import Store
from grainheat.services.rve.h5 import save_rve
from grainheat.services.rve.importers import read_packing
from grainheat.services.rve.packing import save_packing
from grainheat.services.rve.protocol import ProtocolSettings, RveSpec, run_rve
from grainheat.services.rve.runner import write_files
from grainheat.services.rve.vtk import write_particles

meshio = pytest.importorskip("meshio")


@pytest.fixture(scope="module")
def result():
    return run_rve(RveSpec(particles=40, porosity=0.13, ratio=1.0, seed=2,
                           protocol=ProtocolSettings(wall_speed=0.02)))


def _datasets_without_units(path) -> tuple[list[str], list[str]]:
    seen, missing = [], []

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset):
            seen.append(name)
            if not str(obj.attrs.get("units", "")):
                missing.append(name)

    with h5py.File(path, "r") as f:
        f.visititems(visit)
    return seen, missing


def test_rve_out_writes_particles_with_radius(result, tmp_path):
    files = write_files(result, tmp_path)
    mesh = meshio.read(files["particles"])
    assert mesh.points.shape == (40, 3) and np.all(mesh.points[:, 2] == 0)
    np.testing.assert_allclose(mesh.points[:, :2], result.position)
    np.testing.assert_allclose(mesh.point_data["radius_m"], result.radius)
    np.testing.assert_array_equal(mesh.point_data["internal"] != 0, result.homogenized.internal)
    assert mesh.cells[0].type == "vertex" and len(mesh.cells[0].data) == 40


def test_particles_carry_temperature(tmp_path):
    position = np.array([[0.0, 0.0], [1.0, 0.5], [2.0, 0.25]])
    path = write_particles(tmp_path / "p.vtu", position, np.full(3, 0.1),
                           temperature_K=np.array([10.0, 20.0, 30.0]))
    mesh = meshio.read(path)
    np.testing.assert_allclose(mesh.point_data["temperature_K"], [10, 20, 30])
    with pytest.raises(ValueError, match="temperature_K"):
        write_particles(tmp_path / "q.vtu", position, np.full(3, 0.1),
                        temperature_K=np.zeros(2))


def test_every_hdf5_dataset_we_write_has_units(result, tmp_path):
    rve = save_rve(tmp_path / "rve.h5", result)
    with Store(tmp_path / "db.sqlite", create=True) as store:
        store.enqueue([result.spec], "units")
        assert store.put_result(result)
        arrays = sorted(store.arrays_dir.glob("*.h5"))
    csv = tmp_path / "p.csv"
    csv.write_text("x,y,r\n" + "\n".join(f"{x},{y},{r}" for (x, y), r in
                                          zip(result.position, result.radius)) + "\n")
    packing = save_packing(read_packing(csv, "csv"), tmp_path / "packing.h5")
    assert arrays
    for path in (rve, *arrays, packing):
        seen, missing = _datasets_without_units(path)
        assert seen and not missing, f"{path.name}: no units on {missing}"
    with h5py.File(rve, "r") as f:
        assert f["rve/position"].attrs["units"] == "m"
        assert f["rve/contacts/pairs"].attrs["units"] == "1"
