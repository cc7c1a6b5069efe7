"""Blow-up guards and the time-step bound (docs/method.md §2)."""
import numpy as np
import pytest

from grainheat.services.dem.driver import SimulationError
from grainheat.services.dem.params import Material, ParameterError
from grainheat.services.dem.state import Walls

from .helpers import random_dense_packing, simulation

R = 0.005


def test_time_step_above_critical_is_refused():
    sim = simulation([[0, 0]], [R])
    with pytest.raises(ParameterError, match="above the critical step"):
        simulation([[0, 0]], [R], time_step=1.01 * sim.critical_time_step)
    assert sim.dt == pytest.approx(0.1 * sim.critical_time_step)


def test_critical_step_is_the_single_contact_stability_limit():
    """Equal smallest disks: ω_max² = 3ν s_n/m* (tangential spring on translation and
    rotation, above the normal ω² = s_n/m* as 3ν = 2.4 > 1), dt_crit = 2/ω_max."""
    sim = simulation([[-R + 1e-6, 0], [R - 1e-6, 0]], [R, R])
    m_eff, s_n = sim.particles.mass[0] / 2, 600e6 * R
    assert sim.critical_time_step == pytest.approx(2 / np.sqrt(2.4 * s_n / m_eff), rel=1e-12)


def test_overlap_guard_names_step_and_disks():
    sim = simulation([[-R - 1e-4, 0], [R + 1e-4, 0]], [R, R],
                     velocity=[[50.0, 0], [-50.0, 0]])
    with pytest.raises(SimulationError, match=r"overlap with disk 1 .* at step \d+ .* disk 0"):
        sim.run(2000)


def test_wall_overlap_guard():
    walls = Walls.box(-0.02, 0.02, -0.02, 0.02)
    sim = simulation([[0, 0]], [R], velocity=[[100.0, 0]], walls=walls)
    with pytest.raises(SimulationError, match="overlap with a wall"):
        sim.run(5000)


def test_non_finite_state_is_caught():
    sim = simulation([[0, 0], [0.1, 0]], [R, R])
    sim.particles.velocity[1, 0] = np.nan
    with pytest.raises(SimulationError, match="non-finite .* disk 1"):
        sim.run(10)


def test_energy_growth_in_undamped_closed_system_is_caught(rng):
    """A step near the single-contact bound is unstable for disks with many contacts."""
    x, r = random_dense_packing(25, rng)
    walls = Walls.box(x[:, 0].min() - 0.0045, x[:, 0].max() + 0.0045,
                      x[:, 1].min() - 0.0045, x[:, 1].max() + 0.0045)
    probe = simulation(x, r, walls=walls)
    sim = simulation(x, r, walls=walls, material=Material(damping=0.0, friction_angle=0.0),
                     time_step=0.99 * probe.critical_time_step, chunk_steps=5,
                     energy_growth_tolerance=0.01, max_overlap_fraction=0.99)
    with pytest.raises(SimulationError, match=r"energy .* grew .* by step \d+; disk \d+"):
        sim.run(20000)


def test_disk_outside_walls_is_refused():
    walls = Walls.box(-0.01, 0.01, -0.01, 0.01)
    with pytest.raises(ParameterError, match="overlaps wall x_hi"):
        simulation([[0.0099, 0]], [R], walls=walls)


def test_list_overflow_regrows_and_gives_the_same_run(rng):
    """A list too small for the packing is regrown, never truncated: same trajectory."""
    x, r = random_dense_packing(40, rng)
    velocity = rng.normal(0, 0.05, (40, 2))
    reference = simulation(x, r, velocity=velocity, material=Material(damping=0.1))
    reference.run(500)
    small = simulation(x, r, velocity=velocity, material=Material(damping=0.1))
    small.lists.regrow(2)  # capacity 19 entries, far below the ~70 this packing lists
    report = small.run(500)
    assert report.regrows >= 1
    assert np.array_equal(small.particles.position, reference.particles.position)
    assert np.array_equal(small.particles.spin, reference.particles.spin)
