"""A closed many-disk system: momentum and angular momentum conserved, energy bounded;
damping (Eq. 9) makes the energy fall."""
import numpy as np
import pytest

from grainheat.services.dem.params import Material
from grainheat.services.dem.state import Walls

from .helpers import random_dense_packing, simulation


def _linear_momentum(sim):
    q = sim.particles
    return np.sum(q.mass[:, None] * q.velocity, axis=0)


def _angular_momentum(sim):
    """Σ m x^{n+1} × v^{n+1/2} + I ω^{n+1/2}: the leapfrog invariant for contact forces."""
    q = sim.particles
    cross = q.position[:, 0] * q.velocity[:, 1] - q.position[:, 1] * q.velocity[:, 0]
    return float(np.sum(q.mass * cross + q.inertia * q.spin))


def _moving_packing(rng, material, n=40, walls=None):
    x, r = random_dense_packing(n, rng)
    r = 0.9 * r  # start apart, converging: many collisions
    velocity = -5.0 * x + rng.normal(0, 0.05, (n, 2))
    spin = rng.normal(0, 5.0, n)
    return simulation(x, r, velocity=velocity, spin=spin, material=material, walls=walls,
                      chunk_steps=100)


def test_momentum_conserved_and_energy_bounded_undamped(rng, tol):
    sim = _moving_packing(rng, Material(damping=0.0))
    p0, l0 = _linear_momentum(sim), _angular_momentum(sim)
    scale_p = np.sum(sim.particles.mass * np.linalg.norm(sim.particles.velocity, axis=1))
    e0 = sim.energy()["total"]
    contacts = []
    sim.run(3000, progress=lambda _: contacts.append(len(sim.contacts()[0])))
    assert sum(contacts) > 30  # the test exercises many contacts (sampled every 100 steps)
    assert np.allclose(_linear_momentum(sim), p0, atol=tol["roundoff"] * scale_p)
    assert _angular_momentum(sim) == pytest.approx(l0, abs=1e-10 * abs(l0) + 1e-14)
    # friction only dissipates: the energy may not grow beyond the leapfrog oscillation
    assert sim.energy()["total"] <= e0 * (1 + tol["leapfrog_energy"])


def test_damping_makes_energy_fall(rng):
    """Disks rattling in a fixed box lose energy to Eq. 9's damping (and to friction)."""
    box = Walls.box(-0.04, 0.04, -0.04, 0.04)
    sim = _moving_packing(rng, Material(damping=0.1), walls=box)
    energies = [sim.energy()["total"]]
    kinetic0 = sim.energy()["kinetic"]
    for _ in range(300):
        sim.run(100)
        energies.append(sim.energy()["total"])
    energies = np.array(energies)
    # non-increasing up to the O(dt) leapfrog oscillation (1e-3 relative)
    assert np.all(np.diff(energies) <= 1e-3 * energies[:-1])
    assert sim.energy()["kinetic"] < 0.05 * kinetic0
