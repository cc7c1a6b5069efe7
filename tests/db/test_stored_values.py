"""What the store keeps is what the RVE measured: rows against the homogenized tensors, the
HDF5 arrays against Eq. 17 recomputed from them, exports read back from the files, and writes
that a crash cannot leave half-done under the real name."""
import csv
import math

import h5py
import numpy as np
import pytest

from grainheat.db.export import dataset, export
from grainheat.db.h5 import read_rve_arrays, write_rve_file
from grainheat.db.store import Store
from grainheat.services.rve.homogenize import conductivity_tensor, fabric_tensor
from grainheat.services.rve.hull import polygon_area
from grainheat.services.rve.protocol import ProtocolSettings, RveSpec, run_rve


@pytest.fixture(scope="module")
def anisotropic(tmp_path_factory):
    """One RVE compressed horizontally only (ratio 0): K̃xx ≠ K̃yy, so a swap shows."""
    spec = RveSpec(particles=60, porosity=0.14, ratio=0.0, seed=3,
                   protocol=ProtocolSettings(wall_speed=0.02))
    result = run_rve(spec)
    path = tmp_path_factory.mktemp("db") / "db.sqlite"
    with Store(path) as store:
        store.enqueue([spec], "t")
        store.mark_running(spec.key(), "test")
        store.put_result(result)
    return result, path


def test_the_rve_is_anisotropic_enough_to_tell_the_components_apart(anisotropic):
    result, _ = anisotropic
    k = result.homogenized.conductivity
    assert abs(k[0, 0] - k[1, 1]) > 0.05 * (k[0, 0] + k[1, 1])


def test_stored_row_equals_the_rve_measures(anisotropic):
    result, path = anisotropic
    h = result.homogenized
    with Store(path) as store:
        (row,) = store.results()
    assert row["porosity"] == h.porosity
    assert (row["kxx"], row["kyy"], row["kxy"]) == (h.conductivity[0, 0], h.conductivity[1, 1],
                                                    h.conductivity[0, 1])
    assert (row["fxx"], row["fyy"], row["fxy"]) == (h.fabric[0, 0], h.fabric[1, 1],
                                                    h.fabric[0, 1])
    assert row["f"] == h.scalar_fabric and row["hull_area"] == h.hull_area


def test_eq17_recomputed_from_the_stored_arrays_equals_the_row(anisotropic, tol):
    """From the HDF5 file alone: the considered contacts' widths, lengths and normals, and the
    stored hull's area, give K̃ (Eq. 17) and F (Eq. 12) equal to the row to round-off; the
    normals are the unit vectors between the stored centres."""
    _, path = anisotropic
    with Store(path) as store:
        (row,) = store.results()
        arrays = read_rve_arrays(store.arrays_path(row))
    c = arrays["contacts"]
    keep = c["considered"]
    x = arrays["position"]
    delta = x[c["pairs"][:, 1]] - x[c["pairs"][:, 0]]
    assert c["normals"] == pytest.approx(delta / np.hypot(*delta.T)[:, None], abs=1e-15)
    area = polygon_area(arrays["hull"])
    assert area == pytest.approx(row["hull_area"], rel=tol["roundoff"])
    k = conductivity_tensor(c["normals"][keep], c["widths"][keep], c["lengths"][keep], area)
    f = fabric_tensor(c["normals"][keep])
    assert [k[0, 0], k[1, 1], k[0, 1]] == pytest.approx([row["kxx"], row["kyy"], row["kxy"]],
                                                        rel=tol["roundoff"])
    assert [f[0, 0], f[1, 1], f[0, 1]] == pytest.approx([row["fxx"], row["fyy"], row["fxy"]],
                                                        rel=tol["roundoff"], abs=1e-15)


def test_exported_files_carry_the_stored_values(anisotropic, tmp_path):
    """The CSV and the NPZ, read back from disk, hold the row and its 90° twin (K̃xx ↔ K̃yy,
    f and K̃xy negated)."""
    _, path = anisotropic
    with Store(path) as store:
        (row,) = store.results()
        export(store, tmp_path / "d.csv", "csv")
        export(store, tmp_path / "d.npz", "npz")
    with open(tmp_path / "d.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    npz = np.load(tmp_path / "d.npz")
    by_rotation = {int(float(r["rotation"])): r for r in rows}
    assert float(by_rotation[0]["kxx"]) == pytest.approx(row["kxx"], rel=1e-12)
    assert float(by_rotation[90]["kxx"]) == pytest.approx(row["kyy"], rel=1e-12)
    assert float(by_rotation[90]["f"]) == pytest.approx(-row["f"], rel=1e-12)
    i0, i90 = (int(np.nonzero(npz["rotation"] == r)[0][0]) for r in (0, 90))
    assert (npz["kxx"][i0], npz["kyy"][i0]) == (row["kxx"], row["kyy"])
    assert (npz["kxx"][i90], npz["kyy"][i90], npz["kxy"][i90]) == (row["kyy"], row["kxx"],
                                                                   -row["kxy"])


class _Crash(RuntimeError):
    pass


def test_a_crash_in_the_middle_of_a_write_leaves_no_file_under_the_real_name(anisotropic,
                                                                           tmp_path,
                                                                           monkeypatch):
    """The writer fails after the first datasets are in the file: nothing appears under the
    real name, and an older file there is left as it was."""
    result, _ = anisotropic
    target = tmp_path / "rve.h5"
    real_geometry = type(result).contact_geometry

    def crash(self):
        raise _Crash("killed while writing the contacts")

    monkeypatch.setattr(type(result), "contact_geometry", crash)
    with pytest.raises(_Crash):
        write_rve_file(target, result)
    assert not target.exists()
    monkeypatch.setattr(type(result), "contact_geometry", real_geometry)
    write_rve_file(target, result)
    before = target.read_bytes()
    monkeypatch.setattr(type(result), "contact_geometry", crash)
    with pytest.raises(_Crash):
        write_rve_file(target, result)
    assert target.read_bytes() == before
    with h5py.File(target, "r") as f:
        assert "contacts" in f["rve"]


def test_dataset_rows_come_from_the_store(anisotropic):
    _, path = anisotropic
    with Store(path) as store:
        (row,) = store.results()
        data = dataset(store, "none")
    assert data["kxx"].tolist() == [row["kxx"]] and data["porosity"].tolist() == [row["porosity"]]
    assert math.isclose(data["f"][0], data["fxx"][0] - data["fyy"][0], abs_tol=1e-15)
