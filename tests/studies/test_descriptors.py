"""The input-selection study (clients/studies/descriptors.py) on a small database and box."""
import numpy as np
import pytest

from grainheat.clients.studies.descriptors import (
    CANDIDATES,
    markdown,
    run_descriptor_study,
    subregion_inputs,
)
from grainheat.db.store import Store
from grainheat.services.rve.packing import PackingSpec, make_packing, save_packing
from grainheat.services.rve.protocol import ProtocolSettings, RveSpec, run_rve
from grainheat.services.rve.stress import stress_descriptors
from grainheat.services.rve.subregions import contact_points

pytest.importorskip("torch")


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """Eight 40-disk RVEs (two of them turning) and a 300-disk box of the paper's shape."""
    tmp = tmp_path_factory.mktemp("descriptors")
    fast = ProtocolSettings(wall_speed=0.02)
    specs = [RveSpec(particles=40, porosity=eta, ratio=ratio, seed=k, protocol=fast,
                     turn=turn)
             for k, (eta, ratio, turn) in enumerate([
                 (0.12, 1.0, None), (0.14, 0.0, None), (0.13, 0.5, None), (0.15, 1.0, None),
                 (0.12, 0.0, 0.02), (0.14, 0.5, 0.02), (0.16, 0.0, None), (0.11, 0.5, None)])]
    db = tmp / "db.sqlite"
    with Store(db) as store:
        store.enqueue(specs, "t")
        for spec in specs:
            store.mark_running(spec.key(), "test")
            store.put_result(run_rve(spec))
    base = PackingSpec()
    scale = (300 / base.particles) ** 0.5
    packing = make_packing(PackingSpec(particles=300, width=base.width * scale,
                                       height=base.height * scale))
    return db, save_packing(packing, tmp / "packing.h5"), packing


def test_a_squares_stress_inputs_are_those_of_its_own_contacts(small):
    """The maps' s and ln p of a square equal stress_descriptors over the contacts whose
    contact point lies in it (the rule of K̃ and F)."""
    _, _, packing = small
    sub = subregion_inputs(packing)
    point = contact_points(packing.position, packing.radius, packing.pairs)
    w, h = packing.spec.width, packing.spec.height
    col = np.minimum((point[:, 0] / (w / 10)).astype(int), 9)
    row = np.minimum((point[:, 1] / (h / 2)).astype(int), 1)
    square = 1 * 10 + 4  # top row, fifth column
    mine = packing.pairs[(row == 1) & (col == 4)]
    d = stress_descriptors(packing.position, packing.radius, mine, (w / 10) * (h / 2),
                           packing.spec.material.young_modulus)
    assert sub["stress_anisotropy"][square] == pytest.approx(d["stress_anisotropy"], rel=1e-9)
    assert sub["log_mean_stress"][square] == pytest.approx(d["log_mean_stress"], rel=1e-12)


def test_the_study_fits_every_candidate_and_runs_the_scene_with_it(small):
    db, path, _ = small
    result = run_descriptor_study(db, [path], epochs=30, test=0.25, validation=0.25)
    assert [r["inputs"] for r in result["candidates"]] == list(CANDIDATES)
    for row in result["candidates"]:
        assert row["test_rves"] == 2 and np.isfinite(row["r2_test_kxx"])
        (scene,) = row["packings"]
        assert all(np.isfinite(scene["errors_percent"][k]) for k in ("A", "B", "mean"))
        assert scene["without_ml_percent"] == result["candidates"][0]["packings"][0][
            "without_ml_percent"]  # one DEM reference and one direct run serve every row
    assert markdown(result).count("\n") == len(CANDIDATES) + 2
