"""Small scenes for the DEM tests."""
from __future__ import annotations

import numpy as np

from grainheat.services.dem.driver import DemSimulation
from grainheat.services.dem.params import Material, RunSettings
from grainheat.services.dem.state import Particles, Walls

FAR = 10.0  # m: walls far enough never to touch


def simulation(position, radius, velocity=None, spin=None, walls=None, material=None,
               **settings) -> DemSimulation:
    material = material or Material(damping=0.0)
    q = Particles.at_rest(np.asarray(position, float), np.asarray(radius, float),
                          material.density)
    if velocity is not None:
        q.velocity[:] = velocity
    if spin is not None:
        q.spin[:] = spin
    walls = walls or Walls.box(-FAR, FAR, -FAR, FAR)
    return DemSimulation(q, walls, material, RunSettings(**settings))


def random_dense_packing(n, rng, side=None):
    """Disks on a jittered grid with overlaps of a few % of a radius, m."""
    k = int(np.ceil(np.sqrt(n)))
    spacing = 0.0095
    g = np.stack(np.meshgrid(np.arange(k), np.arange(k)), -1).reshape(-1, 2)[:n] * spacing
    x = g + rng.uniform(-0.0005, 0.0005, g.shape)
    r = rng.uniform(0.0046, 0.0052, n)
    return x - x.mean(axis=0), r
