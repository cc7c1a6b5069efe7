"""Seeded random placement (docs/method.md §3 step 1) and reproducible compression."""
import numpy as np
import pytest

from grainheat.services.dem.params import RunSettings
from grainheat.services.rve.compression import compression_scene, steps_to_box_porosity
from grainheat.services.rve.placement import PlacementError, box_side_for_porosity, random_placement


def test_placement_has_no_overlap_and_stays_in_the_box(rng):
    r = rng.uniform(0.003, 0.007, 300)
    side = box_side_for_porosity(r, 0.6)
    x = random_placement(r, side, seed=7)
    i, j = np.triu_indices(len(r), 1)
    assert np.all(np.linalg.norm(x[i] - x[j], axis=1) >= r[i] + r[j])
    assert np.all(np.abs(x) <= side / 2 - r[:, None] + 1e-15)


def test_placement_is_reproducible_and_seed_dependent(rng):
    r = rng.uniform(0.003, 0.007, 100)
    side = box_side_for_porosity(r, 0.6)
    a, b = random_placement(r, side, 3), random_placement(r, side, 3)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, random_placement(r, side, 4))


def test_too_dense_a_box_is_a_clear_error():
    r = np.full(50, 0.005)
    with pytest.raises(PlacementError, match="no free spot"):
        random_placement(r, box_side_for_porosity(r, 0.05), 1, max_attempts=1000)


def test_a_seed_reproduces_its_compression_bit_for_bit():
    runs = []
    for _ in range(2):
        sim = compression_scene(n=50, initial_porosity=0.5, seed=11, speed=0.05,
                                settings=RunSettings(chunk_steps=500))
        sim.run(3000)
        runs.append(sim.particles.position.copy())
    assert np.array_equal(runs[0], runs[1])


def test_walls_stop_at_the_target_box_porosity():
    for ratio in (1.0, 0.5, 0.0):
        sim = compression_scene(n=40, initial_porosity=0.6, seed=2, ratio=ratio)
        steps = steps_to_box_porosity(sim, 0.45)
        sim.run(steps)
        # overshoot at most one step of wall travel
        assert 0.45 - 1e-4 < sim.box_porosity() <= 0.45
