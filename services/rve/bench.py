"""Throughput of the DEM engine on the 500-disk wall-compression scene (``grainheat bench dem``).

The scene is docs/method.md §3 steps 1–2 with §1's material: the recipe of the DEM peer
baseline (LAMMPS; 500 disks, U[3, 7] mm, box porosity 0.575, walls at 5 mm/s each,
dt = 2·10⁻⁵ s, run to box porosity 0.16 unless a step count is given).

Phase shares: the kernel runs whole chunks compiled, so the split is sampled. At ``samples``
points along the run the pair-force kernel and the list build are timed alone on the current
state; their cost times the steps (and builds) of that segment, over the total, gives the shares
of "forces" and "neighbours"; the rest (walls, damping, kick and drift) is "integration".
"""
from __future__ import annotations

import time

import numpy as np
from numba import njit

from ..dem.driver import DemSimulation
from ..dem.forces import accumulate_pair_forces
from ..dem.neighbors import build_verlet_list
from ..dem.params import Material, RunSettings
from ..dem.state import Particles, Walls
from ..dem.thermal import (
    FrozenNetwork,
    conductance_sums,
    explicit_stable_step,
    integrate_explicit_heat,
)
from .compression import compression_scene, steps_to_box_porosity

ANCHOR_DT = 2e-5
ANCHOR_END_POROSITY = 0.16


@njit(cache=True)
def _repeat_pair_forces(repeats, x, v, omega, radius, start, nbr, ft, young, nu, mu, dt, guard,
                        force, torque, info):
    for _ in range(repeats):
        ft_work = ft.copy()
        accumulate_pair_forces(x, v, omega, radius, start, nbr, ft_work, young, nu, mu, dt,
                               guard, force, torque, info)


@njit(cache=True)
def _repeat_builds(repeats, x, radius, skin, start, nbr):
    for _ in range(repeats):
        build_verlet_list(x, radius, skin, start, nbr)


def _time(fn, *args) -> float:
    t0 = time.perf_counter()
    fn(*args)
    return time.perf_counter() - t0


def run_dem_benchmark(steps: int | None = None, packing: np.ndarray | None = None,
                      samples: int = 8, repeats: int = 200) -> dict:
    """Run the scene and return throughput, dt and phase shares (one core)."""
    settings = RunSettings(time_step=ANCHOR_DT)
    sim = compression_scene(n=500, initial_porosity=0.575, seed=12345, packing=packing,
                            settings=settings)
    if steps is None:
        steps = steps_to_box_porosity(sim, ANCHOR_END_POROSITY)
    warm = compression_scene(n=20, initial_porosity=0.6, seed=1, settings=settings)
    warm.run(10)  # compile (or load the cache) outside the timing
    m, q = sim.material, sim.particles
    segment = max(1, steps // samples)
    total = pair_time = build_time = 0.0
    done = 0
    builds = 0
    while done < steps:
        k = min(segment, steps - done)
        report = sim.run(k)
        total += report.wall_time
        done += report.steps
        builds += report.rebuilds
        f, t, info = np.zeros_like(sim.force), np.zeros_like(sim.torque), np.zeros(8, np.int64)
        c = sim.lists
        args = (q.position, q.velocity, q.spin, q.radius, c.start, c.nbr, c.ft,
                m.young_modulus, m.stiffness_ratio, m.friction_coefficient, sim.dt,
                settings.max_overlap_fraction, f, t, info)
        _repeat_pair_forces(1, *args)
        pair_time += k * _time(_repeat_pair_forces, repeats, *args) / repeats
        start, nbr = np.zeros_like(sim.lists.start), np.zeros_like(sim.lists.nbr)
        build_args = (q.position, q.radius, settings.skin, start, nbr)
        build_time += report.rebuilds * _time(_repeat_builds, 20, *build_args) / 20
    pairs, _ = sim.contacts()
    neighbours = min(build_time / total, 1.0)
    forces = min(pair_time / total, 1.0 - neighbours)
    return {
        "scene": "500-disk isotropic wall compression (docs/method.md §3 steps 1-2, §1 material)",
        "packing": "anchor packing.csv" if packing is not None else "generated, seed 12345",
        "particles": q.n,
        "steps": done,
        "time_step_s": sim.dt,
        "critical_time_step_s": sim.critical_time_step,
        "wall_time_s": total,
        "particle_steps_per_s": q.n * done / total,
        "final_box_porosity": sim.box_porosity(),
        "contacts_at_end": int(len(pairs)),
        "list_builds": builds,
        "share": {"neighbours": neighbours, "forces": forces,
                  "integration": max(0.0, 1.0 - neighbours - forces)},
        "threads": 1,
    }


def lattice_packing(n: int, width: float, height: float, seed: int = 0) -> np.ndarray:
    """A quick dense packing of exactly ``n`` disks (m, [n, 3] rows x y r) in
    [0, width] × [0, height].

    A jittered triangular lattice, with the largest spacing s that holds ``n`` sites, radii
    uniform in [0.51 s, 0.57 s], so that every lattice neighbour overlaps (by 2–14 % of s) and
    the bottom row overlaps the wall y = 0; surplus sites are dropped from the top row.
    Made for heat benchmarks, not mechanics.
    """
    rng = np.random.default_rng(seed)
    s = np.sqrt(2.0 * width * height / (np.sqrt(3.0) * n))
    while True:
        rows = int(np.floor((height - s) / (0.5 * np.sqrt(3.0) * s))) + 1
        cols = int(np.floor(width / s - 0.5))
        if rows * cols >= n:
            break
        s *= 0.999
    j, i = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    x = ((i + 0.5 + 0.5 * (j % 2)) * s).ravel()[:n]
    y = (0.48 * s + j * 0.5 * np.sqrt(3.0) * s).ravel()[:n]
    x = x + rng.uniform(-0.01, 0.01, n) * s
    radius = rng.uniform(0.51, 0.57, n) * s
    return np.column_stack([x, y, radius])


def heated_lattice(n: int = 13500):
    """:func:`lattice_packing` in the docs/method.md §6 box (2.5384 × 0.5077 m), bottom wall at
    100 K, the others insulated, docs/method.md §1 material: a static DEM state for heat
    benchmarks."""
    width, height = 2.5384, 0.5077
    packing = lattice_packing(n, width, height)
    material = Material()
    particles = Particles.at_rest(packing[:, :2], packing[:, 2], material.density)
    walls = Walls.box(0.0, width, 0.0, height, temperature=(0, 0, 100.0, 0),
                      fixed_temperature=(False, False, True, False))
    return DemSimulation(particles, walls, material, RunSettings(skin=1e-4))


def run_heat_benchmark(n: int = 13500, t_end: float = 5000.0, dt: float = 1.0,
                       explicit_window: float = 100.0) -> dict:
    """Frozen-network heating of a ≈``n``-disk packing (docs/method.md §6 box and conditions).

    Bottom wall at 100 K, the others insulated, T(0) = 0 K, k = 100 W/(m·K),
    cp = 100 J/(kg·K). The frozen network (BDF2) runs to ``t_end``; the explicit pipe
    model (forward Euler at half its stable step) runs ``explicit_window`` s, and both
    are compared at the window's end.
    """
    sim = heated_lattice(n)
    particles, walls, material = sim.particles, sim.walls, sim.material
    t0 = time.perf_counter()
    graph = sim.conductance_graph()
    network = FrozenNetwork(graph)
    t_build = time.perf_counter() - t0
    volume = particles.radius**2
    t0 = time.perf_counter()
    times, temps = network.integrate(np.zeros(particles.n), t_end, dt, scheme="bdf2",
                                     output_times=np.array([explicit_window, t_end]))
    t_frozen = time.perf_counter() - t0
    mean_end = float(np.sum(volume * temps[-1]) / np.sum(volume))

    sums = np.zeros(particles.n)
    fixed = walls.fixed_temperature.astype(np.int64)
    conductance_sums(particles.position, particles.radius, sim.lists.start, sim.lists.nbr,
                     material.conductivity, walls.position, fixed, sums)
    dt_explicit = 0.5 * explicit_stable_step(particles.mass * material.heat_capacity, sums)
    steps = int(np.ceil(explicit_window / dt_explicit))
    dt_explicit = explicit_window / steps
    t_explicit_state = np.zeros(particles.n)
    t0 = time.perf_counter()
    integrate_explicit_heat(steps, dt_explicit, particles.position, particles.radius,
                            particles.mass, material.heat_capacity, sim.lists.start, sim.lists.nbr,
                            t_explicit_state, material.conductivity, walls.position,
                            walls.temperature, fixed, np.zeros(particles.n))
    t_explicit = time.perf_counter() - t0
    fine = FrozenNetwork(graph)
    _, temps_fine = fine.integrate(np.zeros(particles.n), explicit_window, dt_explicit,
                                   scheme="bdf2", output_times=np.array([explicit_window]))
    return {
        "particles": int(particles.n),
        "contacts": int(len(graph.pairs)),
        "wall_contacts": int(len(graph.wall_links)),
        "t_end_s": t_end,
        "frozen_dt_s": dt,
        "frozen_steps": int(round(t_end / dt)),
        "frozen_build_s": t_build,
        "frozen_integrate_s": t_frozen,
        "mean_temperature_at_end_k": mean_end,
        "explicit_dt_s": dt_explicit,
        "explicit_window_s": explicit_window,
        "explicit_steps": steps,
        "explicit_wall_time_s": t_explicit,
        "explicit_estimated_full_run_s": t_explicit * t_end / explicit_window,
        "max_abs_diff_at_window_k": {
            f"frozen dt={dt:g} s": float(np.max(np.abs(temps[0] - t_explicit_state))),
            "frozen dt=explicit dt": float(np.max(np.abs(temps_fine[-1] - t_explicit_state))),
        },
    }
