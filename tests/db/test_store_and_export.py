"""The store's schema and the dataset export (real SQLite files)."""
import sqlite3

import numpy as np
import pytest

from grainheat.db.export import dataset, dataset_hash, export
from grainheat.db.schema import VERSION
from grainheat.db.store import Store
from grainheat.services.rve.protocol import ProtocolSettings, RveSpec, run_rve


@pytest.fixture(scope="module")
def filled(tmp_path_factory):
    path = tmp_path_factory.mktemp("db") / "db.sqlite"
    specs = [RveSpec(particles=40, porosity=eta, ratio=ratio, seed=seed,
                     protocol=ProtocolSettings(wall_speed=0.02))
             for seed, (eta, ratio) in enumerate([(0.12, 1.0), (0.14, 0.0), (0.13, 0.5)])]
    with Store(path) as store:
        store.enqueue(specs, "t")
        for spec in specs:
            store.mark_running(spec.key(), "test")
            store.put_result(run_rve(spec))
    return path


def test_schema_is_versioned_with_foreign_keys(tmp_path):
    with Store(tmp_path / "db.sqlite") as store:
        assert store.conn.execute("PRAGMA user_version").fetchone()[0] == VERSION
        assert store.conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        with pytest.raises(sqlite3.IntegrityError):
            with store.transaction() as c:
                c.execute("INSERT INTO jobs (key, status) VALUES ('nope', 'pending')")
    with Store(tmp_path / "db.sqlite") as store:  # reopening migrates nothing
        assert store.counts()["pending"] == 0


def test_rot90_augmentation_identities_on_every_row(filled):
    with Store(filled) as store:
        data = dataset(store, "rot90")
    n = len(data["key"]) // 2
    assert n == 3 and np.array_equal(data["key"][:n], data["key"][n:])
    a, b = slice(0, n), slice(n, 2 * n)
    assert np.array_equal(data["porosity"][a], data["porosity"][b])
    assert np.array_equal(data["kxx"][a], data["kyy"][b])
    assert np.array_equal(data["kyy"][a], data["kxx"][b])
    assert np.array_equal(data["kxy"][a], -data["kxy"][b])
    assert np.array_equal(data["f"][a], -data["f"][b])
    assert np.array_equal(data["fxy"][a], -data["fxy"][b])
    assert np.allclose(data["f"], data["fxx"] - data["fyy"], atol=1e-15)


def test_the_stress_descriptors_come_from_each_rves_arrays_and_turn_with_its_twin(filled):
    """The descriptors are the RVE's considered contacts over its hull, recomputed here from
    its arrays file by hand; the 90° twin flips s and keeps the mean stress; they enter the
    dataset hash only when asked for."""
    import h5py

    from grainheat.services.rve.hull import polygon_area
    from grainheat.services.rve.stress import contact_forces, love_weber_stress

    with Store(filled) as store:
        data = dataset(store, "rot90", descriptors=True)
        plain = dataset(store, "rot90")
        rows = store.results()
        paths = [store.arrays_path(r) for r in rows]
    n = len(rows)
    assert np.array_equal(data["stress_anisotropy"][:n], -data["stress_anisotropy"][n:])
    assert np.array_equal(data["log_mean_stress"][:n], data["log_mean_stress"][n:])
    for k, path in enumerate(paths):
        with h5py.File(path) as f:
            g = f["rve"]
            x, r = g["position"][()], g["radius"][()]
            pairs = g["contacts/pairs"][()][g["contacts/considered"][()]]
            area = polygon_area(g["hull"][()])
        sigma = love_weber_stress(x, pairs, contact_forces(x, r, pairs, 600e6), None, area)
        assert data["stress_anisotropy"][k] == pytest.approx(
            (sigma[0, 0] - sigma[1, 1]) / (sigma[0, 0] + sigma[1, 1]), rel=1e-12)
        assert data["log_mean_stress"][k] == pytest.approx(
            np.log(0.5 * (sigma[0, 0] + sigma[1, 1])), rel=1e-12)
    horizontal = rows.index(next(r for r in rows if r["f"] == max(q["f"] for q in rows)))
    assert data["stress_anisotropy"][horizontal] > 0  # walls pushed sideways: σxx > σyy
    assert dataset_hash(data) != dataset_hash(plain)


def test_export_formats_and_hash(filled, tmp_path):
    """The files, read back from disk, hash to the dataset_sha256 the export reports (csv
    floats are written with repr, so they round-trip exactly); the un-augmented file hashes
    differently."""
    import csv as csv_module

    from grainheat.db.export import COLUMNS

    with Store(filled) as store:
        csv = export(store, tmp_path / "d.csv", "csv")
        npz = export(store, tmp_path / "d.npz", "npz")
        plain = export(store, tmp_path / "p.csv", "csv", augment="none")
    assert csv["rows"] == npz["rows"] == 6 and plain["rows"] == 3
    loaded = dict(np.load(tmp_path / "d.npz"))
    assert dataset_hash(loaded) == npz["dataset_sha256"]
    with open(tmp_path / "d.csv", newline="") as fh:
        rows = list(csv_module.DictReader(fh))
    from_csv = {c: np.array([float(r[c]) for r in rows]) for c in COLUMNS}
    from_csv["key"] = np.array([r["key"] for r in rows])
    from_csv["rotation"] = np.array([int(r["rotation"]) for r in rows])
    assert dataset_hash(from_csv) == csv["dataset_sha256"] == npz["dataset_sha256"]
    assert plain["dataset_sha256"] != csv["dataset_sha256"]
