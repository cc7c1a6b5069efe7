"""Heat through the contact network (Eq. 10–11): analytic two-disk exchange, series chains,
the frozen network against the explicit pipe model, and the energy balance."""
import math

import numpy as np
import pytest

from grainheat.services.dem import contact_laws as cl
from grainheat.services.dem.params import Material
from grainheat.services.dem.state import Walls
from grainheat.services.dem.thermal import (
    FrozenNetwork,
    conductance_sums,
    explicit_stable_step,
    frozen_pipe_conductances,
    integrate_explicit_heat,
    integrate_explicit_heat_frozen,
)

from .helpers import random_dense_packing, simulation

R = 0.005
K = 100.0
CP = 100.0


def _graph(sim):
    return sim.conductance_graph()  # the test material has K = 100, CP = 100 (SPEC §1)


def _squeezed_pair(**settings):
    """Two equal disks between x_lo and x_hi in force balance: δ_pair = 2 δ_wall."""
    d_wall, d_pair = 1e-5, 2e-5
    x0 = R - d_wall
    x1 = x0 + 2 * R - d_pair
    walls = Walls.box(0.0, x1 + R - d_wall, -1.0, 1.0)
    sim = simulation([[x0, 0.0], [x1, 0.0]], [R, R], walls=walls,
                     material=Material(damping=0.1), **settings)
    sim.particles.temperature[:] = [100.0, 0.0]
    distance = x1 - x0
    g = cl.pipe_conductance(K, cl.overlap_chord(R, R, distance), distance)
    c = sim.particles.mass[0] * CP
    return sim, 2.0 * g / c  # decay rate of T0 − T1, 1/s


def test_two_disks_exchange_heat_exponentially_frozen(tol):
    sim, rate = _squeezed_pair()
    network = FrozenNetwork(_graph(sim))
    t_end = 2.0 / rate
    times, temps = network.integrate(sim.particles.temperature, t_end, t_end / 2000,
                                     scheme="bdf2", output_times=[0.5 * t_end, t_end])
    for t, row in zip(times, temps):
        assert row[0] - row[1] == pytest.approx(100.0 * math.exp(-rate * t), rel=1e-5)
        assert row.sum() == pytest.approx(100.0, rel=tol["roundoff"])


def test_two_disks_exchange_heat_exponentially_coupled_dem(tol):
    """The explicit pipe model inside the mechanical step (thermal=True)."""
    sim, rate = _squeezed_pair(thermal=True, thermal_safety_factor=5e-4)
    t_end = 2.0 / rate
    sim.run(int(round(t_end / sim.dt)))
    dT = sim.particles.temperature[0] - sim.particles.temperature[1]
    assert dT == pytest.approx(100.0 * math.exp(-rate * sim.time), rel=tol["explicit_heat"])
    assert sim.particles.temperature.sum() == pytest.approx(100.0, rel=tol["roundoff"])


def test_mechanics_only_never_touches_temperature():
    sim, _ = _squeezed_pair(thermal=False)
    sim.run(5000)
    assert sim.particles.temperature.tolist() == [100.0, 0.0]


def _chain(n, far_wall_fixed):
    """n disks in a row from a hot wall (x_lo, 100 K) to a cold (0 K) or insulated x_hi."""
    gap = 0.1 * R  # overlap between neighbours and with the walls
    x = R - gap / 2 + np.arange(n) * (2 * R - gap)
    walls = Walls.box(0.0, x[-1] + R - gap / 2, -1.0, 1.0, temperature=(100.0, 0.0, 0, 0),
                      fixed_temperature=(True, far_wall_fixed, False, False))
    sim = simulation(np.column_stack([x, np.zeros(n)]), np.full(n, R), walls=walls)
    g_pair = cl.pipe_conductance(K, cl.overlap_chord(R, R, 2 * R - gap), 2 * R - gap)
    g_wall = cl.pipe_conductance(K, cl.wall_chord(R, R - gap / 2), R - gap / 2)
    return sim, g_pair, g_wall


def test_chain_between_hot_and_cold_wall_reaches_series_conductance():
    n = 6
    sim, g_pair, g_wall = _chain(n, far_wall_fixed=True)
    network = FrozenNetwork(_graph(sim))
    _, temps = network.integrate(np.zeros(n), 1e7, 1e5, scheme="euler", output_times=[1e7])
    resistance = np.concatenate([[1 / g_wall], np.full(n - 1, 1 / g_pair), [1 / g_wall]])
    q = 100.0 / resistance.sum()
    expected = 100.0 - q * np.cumsum(resistance)[:-1]
    assert temps[-1] == pytest.approx(expected, abs=1e-9)
    assert network.wall_heat_flow(temps[-1]) == pytest.approx(0.0, abs=1e-9 * q)


def test_chain_between_hot_and_insulated_wall_reaches_hot_temperature():
    sim, _, _ = _chain(5, far_wall_fixed=False)
    network = FrozenNetwork(_graph(sim))
    _, temps = network.integrate(np.zeros(5), 1e7, 1e5, scheme="euler", output_times=[1e7])
    assert temps[-1] == pytest.approx(np.full(5, 100.0), abs=1e-9)


def _random_heated_packing(rng):
    x, r = random_dense_packing(36, rng)
    walls = Walls.box(x[:, 0].min() - 0.004, x[:, 0].max() + 0.004,
                      x[:, 1].min() - 0.0045, x[:, 1].max() + 0.01,
                      temperature=(0, 0, 100.0, 0), fixed_temperature=(False, False, True, False))
    sim = simulation(x, r, walls=walls)
    graph = _graph(sim)
    assert len(graph.pairs) > 30 and len(graph.wall_links) > 2
    return sim, graph


def _explicit(sim, t_end, fraction):
    q, w = sim.particles, sim.walls
    fixed = w.fixed_temperature.astype(np.int64)
    sums = np.zeros(q.n)
    conductance_sums(q.position, q.radius, sim.lists.start, sim.lists.nbr, K, w.position, fixed,
                     sums)
    steps = int(np.ceil(t_end / (fraction * explicit_stable_step(q.mass * CP, sums))))
    temperature = np.zeros(q.n)
    integrate_explicit_heat(steps, t_end / steps, q.position, q.radius, q.mass, CP, sim.lists.start,
                            sim.lists.nbr, temperature, K, w.position, w.temperature, fixed,
                            np.zeros(q.n))
    return temperature


def test_the_explicit_kernel_on_frozen_conductances_gives_the_same_bits(rng):
    """integrate_explicit_heat_frozen (the conductances evaluated once, the packing does not
    move) against the kernel the DEM step calls (every step from the geometry): the same
    temperatures to the bit, over the Verlet list (candidates that do not touch included)."""
    sim, _ = _random_heated_packing(rng)
    q, w = sim.particles, sim.walls
    fixed = w.fixed_temperature.astype(np.int64)
    start, nbr = sim.lists.start, sim.lists.nbr
    steps, dt = 300, 0.002
    direct = rng.uniform(0, 50, q.n)
    frozen = direct.copy()
    integrate_explicit_heat(steps, dt, q.position, q.radius, q.mass, CP, start, nbr, direct, K,
                            w.position, w.temperature, fixed, np.zeros(q.n))
    pair_g, wall_g = np.zeros(nbr.size), np.zeros((q.n, 4))
    frozen_pipe_conductances(q.position, q.radius, start, nbr, K, w.position, fixed, pair_g,
                             wall_g)
    assert np.count_nonzero(pair_g) < nbr.size and np.count_nonzero(wall_g) > 0
    integrate_explicit_heat_frozen(steps, dt, q.mass, CP, start, nbr, pair_g, wall_g, frozen,
                                   w.temperature, np.zeros(q.n))
    assert np.array_equal(direct, frozen)


def test_frozen_network_matches_explicit_on_random_packing(rng):
    """Both integrate the same network; their gap shrinks at forward Euler's first order."""
    sim, graph = _random_heated_packing(rng)
    t_end = 20.0
    _, frozen = FrozenNetwork(graph).integrate(np.zeros(sim.particles.n), t_end, 0.005,
                                               scheme="bdf2", output_times=[t_end])
    gap_coarse = np.max(np.abs(_explicit(sim, t_end, 0.2) - frozen[-1]))
    gap_fine = np.max(np.abs(_explicit(sim, t_end, 0.1) - frozen[-1]))
    assert frozen[-1].max() > 10.0  # heat has spread
    assert gap_fine < 0.05  # K, of a 100 K rise
    assert 1.7 < gap_coarse / gap_fine < 2.3


@pytest.mark.parametrize("scheme", FrozenNetwork.SCHEMES)
def test_frozen_network_energy_balance(rng, scheme, tol):
    """Stored heat Σ C ΔT equals the heat in through the hot wall, step by step (Euler)."""
    sim, graph = _random_heated_packing(rng)
    network = FrozenNetwork(graph)
    dt = 0.5
    times, temps = network.integrate(np.zeros(sim.particles.n), 50.0, dt, scheme=scheme)
    stored = (temps[1:] - temps[:-1]) @ graph.heat_capacity
    if scheme == "euler":
        inflow = np.array([network.wall_heat_flow(t) for t in temps[1:]]) * dt
        assert np.allclose(stored, inflow, rtol=1e-10, atol=tol["roundoff"] * stored.max())
        # implicit Euler on an M-matrix keeps the discrete maximum principle
        assert np.all(temps >= -1e-9) and np.all(temps <= 100.0 + 1e-9)
    else:
        assert np.all(temps >= -1.0) and np.all(temps <= 101.0)  # BDF2: no large overshoot
    assert network.factorizations == (1 if scheme == "euler" else 2)
