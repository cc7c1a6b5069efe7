"""The wall-compression scene of docs/method.md §3 steps 1–2: disks placed at random in a square
box, four frictionless walls moving inward; and the step count to a target *box* porosity.

The DEM benchmark runs this scene; ``grainheat rve`` compresses with it (the stop on the hull
porosity and the relaxation criterion of docs/method.md §3 steps 3–4 are issue 3's open work).
"""
from __future__ import annotations

import math

import numpy as np

from ..dem.driver import DemSimulation
from ..dem.params import Material, RunSettings, SizeDistribution
from ..dem.state import Particles, Walls
from .placement import box_side_for_porosity, random_placement


def wall_velocities(speed: float, ratio: float) -> tuple[float, float, float, float]:
    """Inward velocities (m/s) of (x_lo, x_hi, y_lo, y_hi).

    The vertical walls (x_lo, x_hi) move at ``speed``; the horizontal walls at
    ``ratio × speed``: ratio 1 is isotropic, ratio 0 purely horizontal compression.
    """
    if not (0.0 <= ratio <= 1.0):
        raise ValueError(f"ratio must be in [0, 1] (horizontal/vertical wall speed), got {ratio}")
    if not (speed > 0.0 and math.isfinite(speed)):
        raise ValueError(f"wall speed must be > 0 m/s, got {speed}")
    return (speed, -speed, ratio * speed, -ratio * speed)


def compression_scene(n: int = 500, initial_porosity: float = 0.575, seed: int = 12345,
                      ratio: float = 1.0, speed: float | None = None,
                      material: Material | None = None, sizes: SizeDistribution | None = None,
                      settings: RunSettings | None = None,
                      packing: np.ndarray | None = None) -> DemSimulation:
    """A box of ``n`` disks at ``initial_porosity`` with walls moving inward.

    ``speed`` defaults to the mean radius per second (docs/method.md §3: 5 mm/s). ``packing``
    (m, [n, 3] rows x y r, box centred at 0) replaces the random layout, e.g. the anchor's
    ``packing.csv``.
    """
    material = material or Material()
    sizes = sizes or SizeDistribution()
    if packing is None:
        if n < 1:
            raise ValueError(f"n must be >= 1, got {n}")
        radius = sizes.sample(n, np.random.default_rng(seed))
        side = box_side_for_porosity(radius, initial_porosity)
        position = random_placement(radius, side, seed)
    else:
        packing = np.asarray(packing, dtype=float)
        position, radius = packing[:, :2], packing[:, 2]
        side = box_side_for_porosity(radius, initial_porosity)
    speed = sizes.r_mean if speed is None else speed
    half = 0.5 * side
    walls = Walls.box(-half, half, -half, half, velocity=wall_velocities(speed, ratio))
    return DemSimulation(Particles.at_rest(position, radius, material.density), walls,
                         material, settings)


def steps_to_box_porosity(sim: DemSimulation, target: float) -> int:
    """Steps until the moving walls bring the box porosity to ``target`` (walls as now)."""
    solid = float(np.sum(np.pi * sim.particles.radius**2))
    area_target = solid / (1.0 - target)
    w, v = sim.walls.position, sim.walls.velocity
    width, height = w[1] - w[0], w[3] - w[2]
    rate_w, rate_h = v[1] - v[0], v[3] - v[2]
    # (width + rate_w t)(height + rate_h t) = area_target, smallest t >= 0
    a, b, c = rate_w * rate_h, width * rate_h + height * rate_w, width * height - area_target
    if c <= 0:
        return 0
    if abs(a) < 1e-300:
        t = -c / b if b < 0 else math.inf
    else:
        disc = b * b - 4 * a * c
        roots = [(-b - s * math.sqrt(max(disc, 0.0))) / (2 * a) for s in (1, -1)]
        positive = [r for r in roots if r >= 0]
        t = min(positive) if positive and disc >= 0 else math.inf
    if not math.isfinite(t):
        raise ValueError(f"the walls never reach box porosity {target}")
    return int(math.ceil(t / sim.dt))
