"""Two-disk and disk–wall contacts against the linear-spring closed forms (Eq. 5–8)."""
import math

import numpy as np
import pytest

from grainheat.services.dem.params import Material
from grainheat.services.dem.state import Walls
from grainheat.services.dem.walls import INWARD_NORMALS

from .helpers import simulation

R = 0.005
E = 600e6
RHO = 2650.0
MASS = RHO * math.pi * R * R


def _record(sim, steps):
    """Per-step (overlap, tangential force, normal force) of the pair (0, 1).

    The forces are those the step used (``sim.force`` holds the last evaluation):
    |F|² = f_n² + f_t² for the only contact.
    """
    rows = []

    def after_step(_):
        x, r = sim.particles.position, sim.particles.radius
        overlap = r[0] + r[1] - np.linalg.norm(x[1] - x[0])
        f_t = float(sim.lists.ft[0]) if sim.lists.start[-1] else 0.0
        f_n = math.sqrt(max(float(np.sum(sim.force[0] ** 2)) - f_t * f_t, 0.0))
        rows.append((overlap, f_t, f_n))

    sim.run(steps, progress=after_step)
    return np.array(rows)


def test_head_on_collision_time_restitution_energy(tol):
    """Contact lasts π√(m*/s_n), restitution 1, energy conserved (undamped, Eq. 5, 7)."""
    m_eff, s_n = MASS / 2, E * R
    contact_time = math.pi * math.sqrt(m_eff / s_n)
    dt = contact_time / 500
    v0 = 0.1
    sim = simulation([[-R - 2e-5, 0], [R + 2e-5, 0]], [R, R], velocity=[[v0, 0], [-v0, 0]],
                     time_step=dt, chunk_steps=1)
    e0 = sim.energy()["total"]
    rows = _record(sim, 800)
    in_contact = np.count_nonzero(rows[:, 0] > 0) * dt
    assert in_contact == pytest.approx(contact_time, rel=tol["contact_time"])
    v = sim.particles.velocity
    restitution = -(v[1, 0] - v[0, 0]) / (-2 * v0)
    assert restitution == pytest.approx(1.0, abs=tol["leapfrog_energy"])
    assert np.all(np.abs(v[:, 1]) < 1e-15)  # head-on: no tangential motion, no spin
    assert sim.energy()["total"] == pytest.approx(e0, rel=tol["leapfrog_energy"])


def _oblique(tangential_speed):
    v_n = 0.1
    m = Material(damping=0.0)
    contact_time = math.pi * math.sqrt(MASS / 2 / (E * R))
    sim = simulation([[-R - 1e-5, 0], [R + 1e-5, 0]], [R, R], material=m,
                     velocity=[[v_n, tangential_speed / 2], [-v_n, -tangential_speed / 2]],
                     time_step=contact_time / 400, chunk_steps=1)
    rows = _record(sim, 600)
    return rows, m.friction_coefficient


def test_oblique_contact_slides_above_coulomb_limit():
    """A large tangential speed saturates f_t at tan φ · f_n while loaded (Eq. 6)."""
    rows, mu = _oblique(tangential_speed=1.0)
    loaded = rows[:, 2] > 0.1 * rows[:, 2].max()
    ratio = np.abs(rows[loaded, 1]) / (mu * rows[loaded, 2])
    assert np.allclose(ratio, 1.0, rtol=1e-12)
    # the friction opposes the slip: disk 0 moves +y relative to disk 1, t = (0, 1)
    assert np.all(rows[loaded, 1] < 0)


def test_oblique_contact_sticks_below_coulomb_limit():
    """A small tangential speed keeps |f_t| < tan φ · f_n while loaded (Eq. 6)."""
    rows, mu = _oblique(tangential_speed=0.005)
    loaded = rows[:, 2] > 0.5 * rows[:, 2].max()
    assert np.all(np.abs(rows[loaded, 1]) < 0.9 * mu * rows[loaded, 2])
    assert np.any(np.abs(rows[loaded, 1]) > 0)


@pytest.mark.parametrize("wall", range(4))
def test_disk_pressed_against_each_wall(wall):
    """Overlap δ with wall w gives the force 2 E r δ along the wall's inward normal (Eq. 7)."""
    delta = 1e-5
    e = np.array(INWARD_NORMALS[wall])
    walls = Walls.box(-0.1, 0.1, -0.1, 0.1)
    position = -e * (0.1 - R + delta)  # centre at r − δ from the wall
    sim = simulation([position], [R], walls=walls, time_step=1e-7)
    sim.run(1)
    expected = 2 * E * R * delta
    assert sim.force[0] == pytest.approx(expected * e, rel=1e-6, abs=1e-9)
    assert sim.wall_load[wall] == pytest.approx(expected, rel=1e-6)
    assert np.count_nonzero(sim.wall_load) == 1


@pytest.mark.parametrize("wall", range(4))
def test_disk_bounces_off_each_wall(wall, tol):
    """Contact with a wall lasts π√(m/(2Er)); the normal velocity reverses, undamped."""
    e = np.array(INWARD_NORMALS[wall])
    contact_time = math.pi * math.sqrt(MASS / (2 * E * R))
    walls = Walls.box(-0.1, 0.1, -0.1, 0.1)
    sim = simulation([-e * (0.1 - R - 1e-5)], [R], velocity=[-0.2 * e], walls=walls,
                     time_step=contact_time / 500, chunk_steps=1)
    touching = []
    sim.run(800, progress=lambda _: touching.append(sim.wall_load[wall] > 0))
    assert np.count_nonzero(touching) * sim.dt == pytest.approx(contact_time,
                                                                rel=tol["contact_time"])
    assert sim.particles.velocity[0] == pytest.approx(0.2 * e, rel=tol["leapfrog_energy"],
                                                      abs=1e-12)


@pytest.mark.parametrize("wall", range(4))
def test_disk_sliding_on_a_frictional_wall(wall):
    """A disk pressed into wall w (overlap δ) and sliding along it at 5 m/s: once the
    tangential spring has loaded, the wall's tangential force is the Coulomb cap
    |f_t| = μ_w f_n (Eq. 6 with the wall's coefficient), it opposes the slip, and its torque
    about the centre is the lever (r − δ) times f_t. The normal load is held by a tiny step
    (δ changes by ~1e-9 m over the window)."""
    mu_w, delta = 0.3, 1e-5
    e = np.array(INWARD_NORMALS[wall])
    t = np.array([-e[1], e[0]])  # the wall's tangent
    walls = Walls.box(-0.1, 0.1, -0.1, 0.1)
    material = Material(damping=0.0, wall_friction=mu_w)
    sim = simulation([-e * (0.1 - R + delta)], [R], velocity=[5.0 * t], walls=walls,
                     material=material, time_step=1e-8, chunk_steps=1)
    sim.run(200)  # the spring loads by s_t · v · dt = 0.24 N per step, the cap is 18 N
    f = sim.force[0]
    f_n, f_t = f @ e, f @ t
    overlap = R - (0.1 - abs(sim.particles.position[0] @ e))
    # the force was computed at the start of the last step: δ has moved by v_n dt since
    # (~1e-6 of δ here), hence 1e-5
    assert f_n == pytest.approx(2 * E * R * overlap, rel=1e-5)
    assert abs(f_t) == pytest.approx(mu_w * f_n, rel=1e-9)
    assert f_t < 0  # against the slip
    lever = R - overlap
    assert abs(sim.torque[0]) == pytest.approx(lever * abs(f_t), rel=1e-5)


def test_frictionless_walls_exert_no_tangential_force():
    walls = Walls.box(-0.1, 0.1, -0.1, 0.1)
    sim = simulation([[0.0, -(0.1 - R + 1e-5)]], [R], velocity=[[0.5, 0.0]], walls=walls,
                     time_step=1e-8)
    sim.run(300)
    assert sim.force[0, 0] == 0.0 and sim.torque[0] == 0.0


@pytest.mark.parametrize("damp_rotation", [True, False])
def test_torque_damping_follows_the_setting(damp_rotation):
    """A spinning disk on a frictional wall: its spin changes by dt·M/I with the undamped wall
    torque M when the setting is off, and by dt·(M − μ|M| sign ω)/I when on (Eq. 9's damping
    applied to the torque)."""
    mu, mu_w = 0.1, 0.3
    walls = Walls.box(-0.1, 0.1, -0.1, 0.1)
    material = Material(damping=mu, wall_friction=mu_w)
    sim = simulation([[0.0, -(0.1 - R + 1e-5)]], [R], spin=[50.0], walls=walls,
                     material=material, time_step=1e-8, chunk_steps=1,
                     damp_rotation=damp_rotation)
    sim.run(100)
    inertia = sim.particles.inertia[0]
    before = sim.particles.spin[0]
    sim.run(1)
    torque = sim.torque[0]  # the undamped contact torque of that step
    assert torque != 0.0
    expected = torque - (mu * abs(torque) * np.sign(before) if damp_rotation else 0.0)
    assert (sim.particles.spin[0] - before) * inertia / sim.dt == pytest.approx(expected,
                                                                                rel=1e-9)
