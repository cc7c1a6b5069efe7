"""The reference packing protocol (services/rve/packing.py) on small wide boxes."""
import h5py
import numpy as np
import pytest

from grainheat.services.rve.homogenize import contact_pairs
from grainheat.services.rve.packing import (
    PackingSpec,
    load_packing,
    make_packing,
    save_packing,
)
from grainheat.services.rve.subregions import homogenize_subregions


def small_spec(particles: int, seed: int = 1) -> PackingSpec:
    """The paper's 5 : 1 box scaled to ``particles`` disks at the same box porosity."""
    base = PackingSpec()
    scale = (particles / base.particles) ** 0.5
    return PackingSpec(particles=particles, width=base.width * scale,
                       height=base.height * scale, seed=seed)


@pytest.fixture(scope="module")
def packings():
    return [make_packing(small_spec(1500, seed)) for seed in (1, 2)]


def test_walls_stop_on_the_final_box_and_the_packing_is_relaxed(packings):
    for p in packings:
        assert p.walls.tolist() == [0.0, p.spec.width, 0.0, p.spec.height]
        assert p.provenance["equilibrium"]["converged"]
        assert p.provenance["equilibrium"]["kinetic_ratio"] < p.spec.kinetic_ratio
        inside = np.all((p.position > 0) & (p.position < [p.spec.width, p.spec.height]))
        assert inside
        solid = np.sum(np.pi * p.radius**2)
        assert p.box_porosity() == pytest.approx(1 - solid / (p.spec.width * p.spec.height),
                                                 rel=1e-12)
        # the paper box's 13.2 %, within the sampling scatter of 1500 radii (σ ≈ 0.007)
        assert p.box_porosity() == pytest.approx(0.132, abs=0.02)
        assert p.provenance["max_overlap_fraction"] < 0.6  # below the blow-up guard


def test_denser_and_more_vertical_near_the_lateral_walls(packings):
    """Equal wall speeds in a 5 : 1 box: the outer fifths have f < 0 and a higher K̃yy than
    the middle fifth, and a lower porosity. Averaged over two seeds; the margins are about 3
    seed-to-seed standard deviations of a column's f (0.01) and K̃yy (1 %) at 1500 disks."""
    f, kyy, eta = [], [], []
    for p in packings:
        m = homogenize_subregions(p.position, p.radius, p.pairs, p.spec.box, 1, 5)
        f.append(m.scalar_fabric[0])
        kyy.append(m.conductivity[0, :, 1])
        eta.append(m.porosity[0])
    f, kyy, eta = (np.mean(a, axis=0) for a in (f, kyy, eta))
    outer = [0, 4]
    assert f[outer].max() < -0.02
    assert f[outer].mean() < f[2] - 0.03
    assert kyy[outer].mean() > 1.05 * kyy[2]
    assert eta[outer].mean() < eta[2]


def test_same_spec_same_packing():
    a, b = (make_packing(small_spec(200)) for _ in range(2))
    assert np.array_equal(a.position, b.position) and np.array_equal(a.pairs, b.pairs)
    c = make_packing(small_spec(200, seed=2))
    assert not np.array_equal(a.radius, c.radius)


def test_file_round_trip_and_damaged_files_are_refused(tmp_path):
    p = make_packing(small_spec(200), command="grainheat validate --regenerate")
    path = save_packing(p, tmp_path / "packing.h5")
    assert not list(tmp_path.glob("*.partial"))
    q = load_packing(path)
    assert np.array_equal(q.position, p.position) and np.array_equal(q.pairs, p.pairs)
    assert np.array_equal(q.radius, p.radius) and np.array_equal(q.walls, p.walls)
    assert q.spec == p.spec and q.provenance["command"] == "grainheat validate --regenerate"
    assert len(contact_pairs(q.position, q.radius, q.pairs)) == len(q.pairs)
    with h5py.File(path, "a") as f:  # move one disk far away: its contacts no longer overlap
        f["position"][0] = [10.0, 10.0]
    with pytest.raises(ValueError, match="damaged"):
        load_packing(path)
    with pytest.raises(ValueError, match="no packing file"):
        load_packing(tmp_path / "missing.h5")
    (tmp_path / "junk.h5").write_bytes(b"not hdf5")
    with pytest.raises(ValueError, match="cannot read"):
        load_packing(tmp_path / "junk.h5")


def test_a_box_too_small_or_too_large_for_the_disks_is_refused():
    with pytest.raises(ValueError, match="final box porosity"):
        make_packing(PackingSpec(particles=200, width=0.1, height=0.02))
    with pytest.raises(ValueError, match="final box porosity"):
        make_packing(PackingSpec(particles=200, width=2.0, height=1.0))
