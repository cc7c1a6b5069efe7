"""numba kernels against their O(N²) NumPy twins (STYLE.md practice 13)."""
import numpy as np
import pytest

from grainheat.services.dem.forces import STATUS_OK, accumulate_pair_forces
from grainheat.services.dem.neighbors import build_verlet_list, transfer_history
from grainheat.services.dem.params import Material, RunSettings
from grainheat.services.rve.compression import compression_scene

from .helpers import random_dense_packing
from .reference import brute_force_pairs, pair_forces_reference


def _list(x, r, skin, capacity=None):
    start = np.zeros(len(r) + 1, np.int64)
    nbr = np.zeros(capacity or 10 * len(r), np.int64)
    needed = build_verlet_list(x, r, skin, start, nbr)
    return start, nbr, needed


@pytest.mark.parametrize("seed", range(5))
def test_neighbour_list_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    n = 80
    x = rng.uniform(-0.05, 0.05, (n, 2))
    r = rng.uniform(0.003, 0.007, n)
    skin = rng.uniform(1e-4, 3e-3)
    start, nbr, needed = _list(x, r, skin)
    listed = {(i, int(j)) for i in range(n) for j in nbr[start[i]:start[i + 1]]}
    assert listed == brute_force_pairs(x, r, skin)
    assert needed == len(listed)
    for i in range(n):  # each row sorted, each pair once (j > i)
        row = nbr[start[i]:start[i + 1]]
        assert np.all(np.diff(row) > 0) and np.all(row > i)


def test_neighbour_list_reports_overflow_without_writing_past_capacity():
    rng = np.random.default_rng(1)
    x = rng.uniform(-0.02, 0.02, (50, 2))
    r = np.full(50, 0.005)
    full = len(brute_force_pairs(x, r, 1e-3))
    nbr = np.full(10, -7, np.int64)
    start = np.zeros(51, np.int64)
    assert build_verlet_list(x, r, 1e-3, start, nbr) == full > 10
    big = np.zeros(full + 5, np.int64)
    assert build_verlet_list(x, r, 1e-3, start, big) == full


def test_history_follows_pair_key():
    old_start = np.array([0, 2, 3, 3])
    old_nbr = np.array([1, 2, 2])
    old_ft = np.array([1.0, 2.0, 3.0])
    new_start = np.array([0, 1, 2, 2])
    new_nbr = np.array([2, 2])
    new_ft = np.zeros(2)
    transfer_history(old_start, old_nbr, old_ft, new_start, new_nbr, new_ft)
    assert new_ft.tolist() == [2.0, 3.0]  # (0, 2) and (1, 2) keep theirs; (0, 1) dropped


def test_list_stays_valid_while_walls_move():
    """Every overlapping pair is always in the list (walls compressing fast, list rebuilt)."""
    sim = compression_scene(n=60, initial_porosity=0.5, seed=3, speed=0.1,
                            settings=RunSettings(chunk_steps=150))
    checked = 0
    for _ in range(30):
        sim.run(150)
        listed = set(map(tuple, sim.list_pairs().tolist()))
        touching = brute_force_pairs(sim.particles.position, sim.particles.radius, 0.0)
        assert touching <= listed
        checked += len(touching)
    assert checked > 100


@pytest.mark.parametrize("seed", range(4))
def test_pair_force_kernel_matches_numpy_reference(seed):
    rng = np.random.default_rng(100 + seed)
    x, r = random_dense_packing(49, rng)
    n = len(r)
    v = rng.normal(0, 0.1, (n, 2))
    omega = rng.normal(0, 10.0, n)
    m = Material()
    dt = 1e-5
    start, nbr, needed = _list(x, r, 5e-4)
    ft = rng.normal(0, 0.5, needed)  # arbitrary history, some above the cap
    history = {(i, int(nbr[k])): ft[k] for i in range(n) for k in range(start[i], start[i + 1])}
    force, torque, info = np.zeros((n, 2)), np.zeros(n), np.zeros(8, np.int64)
    status = accumulate_pair_forces(x, v, omega, r, start, nbr, ft, m.young_modulus,
                                    m.stiffness_ratio, m.friction_coefficient, dt, 0.9,
                                    force, torque, info)
    assert status == STATUS_OK
    f_ref, t_ref, ft_ref = pair_forces_reference(x, v, omega, r, history, m.young_modulus,
                                                 m.stiffness_ratio, m.friction_coefficient, dt)
    assert len(ft_ref) > n  # a dense packing: many contacts
    scale = np.abs(f_ref).max()
    assert np.allclose(force, f_ref, rtol=0, atol=1e-12 * scale)
    assert np.allclose(torque, t_ref, rtol=0, atol=1e-12 * scale * r.max())
    for i in range(n):
        for k in range(start[i], start[i + 1]):
            pair = (i, int(nbr[k]))
            assert ft[k] == pytest.approx(ft_ref.get(pair, 0.0), rel=1e-12, abs=1e-15)
