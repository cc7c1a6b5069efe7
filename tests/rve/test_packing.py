"""The reference packing protocol (services/rve/packing.py) on small wide boxes."""
import h5py
import numpy as np
import pytest

from grainheat.services.rve.heating import heated_graph, solve_heat
from grainheat.services.rve.homogenize import contact_pairs
from grainheat.services.rve.packing import (
    MechanicalState,
    Packing,
    PackingSpec,
    load_packing,
    make_packing,
    mechanical_summary,
    packing_of,
    restart,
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


STATE_FIELDS = ("velocity", "spin", "tangential", "wall_tangential", "wall_load")


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """A 300-disk packing written and read back."""
    p = make_packing(small_spec(300))
    path = save_packing(p, tmp_path_factory.mktemp("state") / "p.h5")
    return p, load_packing(path), path


def test_the_file_keeps_the_mechanical_state_with_units(saved):
    p, q, path = saved
    assert p.state is not None and q.state is not None
    for name in STATE_FIELDS:
        assert np.array_equal(getattr(q.state, name), getattr(p.state, name)), name
    assert np.any(q.state.tangential != 0)  # friction holds the packing: the springs matter
    with h5py.File(path, "r") as f:
        units = {}
        f.visititems(lambda name, obj: units.update({name: obj.attrs.get("units")})
                     if isinstance(obj, h5py.Dataset) else None)
    assert None not in units.values(), units
    assert units["state/velocity"] == "m/s" and units["contacts/tangential"] == "N/m"


def test_a_restart_continues_the_run_it_was_saved_from(saved, tmp_path):
    """Running 2 × 500 steps with a save and a restart between them lands where 1000 steps
    without one land, to round-off (the state is complete: positions, half-step velocities,
    spins, every spring)."""
    _, q, _ = saved
    straight = restart(q)
    straight.run(1000)
    first = restart(q)
    first.run(500)
    middle = load_packing(save_packing(packing_of(first, q.spec), tmp_path / "mid.h5"))
    second = restart(middle)
    second.run(500)
    assert np.max(np.abs(second.particles.position - straight.particles.position)) < 1e-12


def _mean_heat(packing: Packing) -> np.ndarray:
    graph = heated_graph(packing, packing.spec.material, 100.0)
    solution = solve_heat(graph, np.pi * packing.radius**2, np.zeros(packing.n, np.int64),
                          [np.array([0])], ((4.0, 1 / 32), (40.0, 0.25)), "bdf2", (40.0,))
    return solution.mean


def test_a_restart_leaves_the_heat_reference_where_it_was(saved):
    """The issue's bound: resumed from the file and run on, the DEM heat reference (the mean
    temperature over 40 s of heating) moves < 0.05 K (measured 1e-4 K: the relaxation ends
    with the touching pairs unchanged); resumed with every spring at zero, as a file without
    the state forces, it moves by more (measured 0.85 K: the disks slip and resettle)."""
    _, q, _ = saved
    reference = _mean_heat(q)

    def rerun(zero_springs: bool) -> float:
        sim = restart(q)
        if zero_springs:
            sim.lists.ft[:] = 0.0
            sim.lists.wall_ft[:] = 0.0
        sim.run(4000)
        return float(np.max(np.abs(_mean_heat(packing_of(sim, q.spec)) - reference)))

    assert rerun(zero_springs=False) < 0.05
    assert rerun(zero_springs=True) > 0.05


def test_a_packing_without_a_state_cannot_restart(saved):
    _, q, _ = saved
    with pytest.raises(ValueError, match="no mechanical state"):
        restart(Packing(q.position, q.radius, q.walls, q.pairs, q.spec))


def test_mechanical_summary_counts_contacts_and_wall_stresses():
    """Four disks by hand in a 1 m × 0.5 m box: 0–1 touch each other, 1 touches the right
    wall, 2 touches nothing (a rattler), 3 touches only the floor (a single contact)."""
    x = np.array([[0.3, 0.25], [0.38, 0.25], [0.6, 0.25], [0.8, 0.04]])
    r = np.full(4, 0.05)
    x[1, 0] = 1.0 - 0.04  # 1 overlaps the right wall by 1 cm
    x[0, 0] = x[1, 0] - 0.09  # and disk 0 by 1 cm
    state = MechanicalState(np.zeros((4, 2)), np.zeros(4), np.zeros(1), np.zeros((4, 4)),
                            np.array([0.0, 200.0, 300.0, 0.0]))
    p = Packing(x, r, np.array([0.0, 1.0, 0.0, 0.5]), np.array([[0, 1]]), PackingSpec(),
                state=state)
    m = mechanical_summary(p)
    assert m["coordination"] == pytest.approx((1 + 2 + 0 + 1) / 4)
    assert m["coordination_of_touching_disks"] == pytest.approx(4 / 3)
    assert m["rattlers"] == 1 and m["single_contact_disks"] == 2
    assert m["wall_stress_xx_pa"] == pytest.approx(0.5 * 200.0 / 0.5)
    assert m["wall_stress_yy_pa"] == pytest.approx(0.5 * 300.0 / 1.0)
    assert m["wall_stress_ratio_yy_xx"] == pytest.approx(150.0 / 200.0)
