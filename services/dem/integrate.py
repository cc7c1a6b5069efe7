"""Time integration: the critical step and the many-steps-per-call leapfrog kernel
(docs/method.md §2).

The integrator is leapfrog (kick–drift, symplectic, second order): velocities and spins live
at half steps, ``v^{n+1/2} = v^{n−1/2} + dt (f^n + f_d^n)/m`` and
``x^{n+1} = x^n + dt v^{n+1/2}``. Forces at step n use ``v^{n−1/2}`` for the tangential slip
(exactly the displacement of the last step) and for Eq. 9's damping.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from .contact_laws import damping_factor, pair_stiffness, wall_stiffness
from .forces import (
    STATUS_LIST_OVERFLOW,
    STATUS_NOT_FINITE,
    STATUS_OK,
    STATUS_OVERLAP,
    accumulate_pair_forces,
)
from .neighbors import build_verlet_list, max_displacement_sq, transfer_history
from .params import Material
from .thermal import accumulate_heat_flows
from .walls import wall_forces_on


class KernelParams(NamedTuple):
    """The scalars of one :func:`advance` call, by name (SI units)."""

    dt: float  # s
    young_modulus: float  # E, Pa (Eq. 7)
    stiffness_ratio: float  # ν = s_t/s_n (Eq. 8)
    friction: float  # tan φ between disks (Eq. 6)
    wall_friction: float  # Coulomb coefficient at the walls
    damping: float  # μ of Eq. 9
    damp_rotation: bool  # Eq. 9's damping on the torque too
    wall_factor: float  # wall s_n = factor · E · r
    max_overlap: float  # blow-up guard, fraction of the smaller radius
    skin: float  # Verlet skin, m
    conductivity: float  # k, W/(m·K) (Eq. 11)
    heat_capacity: float  # cp, J/(kg·K)
    thermal_every: int  # explicit heat step every that many steps; 0: no heat


class KernelState(NamedTuple):
    """Every array :func:`advance` reads or writes, by name (shapes and units as in
    :class:`.state.Particles`, :class:`.state.Walls` and :class:`.state.Contacts`)."""

    x: np.ndarray  # m, [n, 2]
    v: np.ndarray  # m/s, [n, 2]
    omega: np.ndarray  # rad/s, [n]
    radius: np.ndarray  # m, [n]
    mass: np.ndarray  # kg, [n]
    inertia: np.ndarray  # kg·m², [n]
    temperature: np.ndarray  # K, [n]
    force: np.ndarray  # N, [n, 2], out
    torque: np.ndarray  # N·m, [n], out
    heat_flow: np.ndarray  # W, [n], work
    start: np.ndarray  # the half list and its history (Contacts)
    nbr: np.ndarray
    ft: np.ndarray
    start_new: np.ndarray
    nbr_new: np.ndarray
    ft_new: np.ndarray
    x_build: np.ndarray
    wall_ft: np.ndarray  # N, [n, 4]
    wall_pos: np.ndarray  # m, [4]
    wall_vel: np.ndarray  # m/s, [4]
    wall_temp: np.ndarray  # K, [4]
    wall_fixed: np.ndarray  # int64 [4]
    wall_load: np.ndarray  # N, [4], out


# Slots of the int64 ``info`` vector.
I_STATUS = 0
I_STEPS = 1
I_PARTICLE = 2
I_OTHER = 3
I_REBUILDS = 4
I_NEEDED = 5
I_HEAT_PHASE = 6
N_INFO = 7


def critical_time_step(material: Material, r_min: float, r_max: float,
                       wall_stiffness_factor: float = 2.0, samples: int = 33) -> float:
    """Leapfrog stability limit of the stiffest, lightest single contact, s.

    One contact is an oscillator; leapfrog is stable for ω dt < 2. With the normal spring
    ω² = s_n/m*, and with the tangential spring acting on translation and rotation of both
    disks (I = m r²/2, lever ≈ r) ω² = 3 ν s_n/m*. So ``dt_crit = 2/ω_max`` with
    ω_max² = max(1, 3ν) s_n / m*, minimized over radii in [r_min, r_max] for disk pairs
    (m* = m1 m2/(m1 + m2), Eq. 7's s_n) and disk–wall contacts (m* = m, s_n = factor·E·r).
    Several contacts on one disk raise ω further, which the run's safety factor covers.
    """
    radii = np.linspace(r_min, r_max, samples)
    r1, r2 = np.meshgrid(radii, radii)
    rod_mass = material.density * np.pi
    m1, m2 = rod_mass * r1**2, rod_mass * r2**2
    m_pair = m1 * m2 / (m1 + m2)
    s_pair = pair_stiffness(material.young_modulus, r1, r2)
    s_wall = wall_stiffness(material.young_modulus, radii, wall_stiffness_factor)
    m_wall = rod_mass * radii**2
    spring = max(1.0, 3.0 * material.stiffness_ratio)
    omega2 = spring * max(np.max(s_pair / m_pair), np.max(s_wall / m_wall))
    return 2.0 / math.sqrt(omega2)


@njit(cache=True)
def advance(n_steps, state, p, info):
    """Advance the packing by up to ``n_steps`` mechanical steps in one compiled call.

    Per step: rebuild the Verlet list if a disk has moved more than half the skin (history
    carried by pair key), pair forces (Eq. 5–8), wall forces, Eq. 9 damping, leapfrog kick and
    drift, wall motion, and — if ``p.thermal_every > 0`` — the explicit heat update
    (Eq. 10–11) every that many steps with the heat step ``that × dt``.

    ``state`` is a :class:`KernelState` (arrays updated in place), ``p`` a
    :class:`KernelParams`. ``info[I_STEPS]`` returns the steps done. Returns a status: STATUS_OK,
    STATUS_LIST_OVERFLOW (the list needs ``info[I_NEEDED]`` entries; state is consistent,
    regrow and call again), STATUS_NOT_FINITE or STATUS_OVERLAP (blow-up: ``info`` names the
    disk and the other body, −1 for a wall).
    """
    x, v, omega, radius = state.x, state.v, state.omega, state.radius
    mass, inertia, temperature = state.mass, state.inertia, state.temperature
    force, torque, heat_flow = state.force, state.torque, state.heat_flow
    start, nbr, ft = state.start, state.nbr, state.ft
    start_new, nbr_new, ft_new = state.start_new, state.nbr_new, state.ft_new
    x_build = state.x_build
    wall_ft, wall_pos, wall_vel = state.wall_ft, state.wall_pos, state.wall_vel
    wall_temp, wall_fixed, wall_load = state.wall_temp, state.wall_fixed, state.wall_load
    n = x.shape[0]
    dt = p.dt
    young = p.young_modulus
    nu = p.stiffness_ratio
    mu_f = p.friction
    mu_w = p.wall_friction
    damping = p.damping
    damp_rotation = p.damp_rotation
    wall_factor = p.wall_factor
    max_overlap = p.max_overlap
    skin = p.skin
    half_skin2 = 0.25 * skin * skin
    conductivity = p.conductivity
    heat_capacity = p.heat_capacity
    thermal_every = p.thermal_every
    worst_disp2 = max_displacement_sq(x, x_build)
    info[I_STATUS] = STATUS_OK
    for step in range(n_steps):
        info[I_STEPS] = step
        if worst_disp2 > half_skin2:
            needed = build_verlet_list(x, radius, skin, start_new, nbr_new)
            if needed > nbr_new.shape[0]:
                info[I_STATUS] = STATUS_LIST_OVERFLOW
                info[I_NEEDED] = needed
                return STATUS_LIST_OVERFLOW
            transfer_history(start, nbr, ft, start_new, nbr_new, ft_new)
            start[:] = start_new
            nbr[:needed] = nbr_new[:needed]
            ft[:needed] = ft_new[:needed]
            x_build[:, :] = x
            info[I_REBUILDS] += 1
            worst_disp2 = 0.0
        force[:, :] = 0.0
        torque[:] = 0.0
        wall_load[:] = 0.0
        status = accumulate_pair_forces(x, v, omega, radius, start, nbr, ft, young, nu, mu_f,
                                        dt, max_overlap, force, torque, info)
        if status != STATUS_OK:
            info[I_STATUS] = status
            return status
        for i in range(n):
            fwx, fwy, twall, wall_overlap = wall_forces_on(
                i, x, v, omega, radius, wall_pos, wall_ft, young, wall_factor, nu, mu_w, dt,
                wall_load)
            if wall_overlap > max_overlap * radius[i]:
                info[I_STATUS] = STATUS_OVERLAP
                info[I_PARTICLE] = i
                info[I_OTHER] = -1
                return STATUS_OVERLAP
            fx = force[i, 0] + fwx
            fy = force[i, 1] + fwy
            tq = torque[i] + twall
            force[i, 0] = fx
            force[i, 1] = fy
            torque[i] = tq
            vx = v[i, 0]
            vy = v[i, 1]
            if damping > 0.0:
                speed = math.sqrt(vx * vx + vy * vy)
                if speed > 0.0:  # tested here too: the loop stays branch-light (measured)
                    c = damping_factor(damping, math.sqrt(fx * fx + fy * fy), speed)
                    fx -= c * vx
                    fy -= c * vy
                if damp_rotation and omega[i] != 0.0:
                    tq -= damping * abs(tq) * math.copysign(1.0, omega[i])
            vx += dt * fx / mass[i]
            vy += dt * fy / mass[i]
            v[i, 0] = vx
            v[i, 1] = vy
            omega[i] += dt * tq / inertia[i]
            px = x[i, 0] + dt * vx
            py = x[i, 1] + dt * vy
            if not (math.isfinite(px) and math.isfinite(py) and math.isfinite(omega[i])):
                info[I_STATUS] = STATUS_NOT_FINITE
                info[I_PARTICLE] = i
                info[I_OTHER] = -2
                return STATUS_NOT_FINITE
            x[i, 0] = px
            x[i, 1] = py
            dx = px - x_build[i, 0]
            dy = py - x_build[i, 1]
            d2 = dx * dx + dy * dy
            if d2 > worst_disp2:
                worst_disp2 = d2
        for w in range(4):
            wall_pos[w] += dt * wall_vel[w]
        if thermal_every > 0:
            info[I_HEAT_PHASE] += 1
            if info[I_HEAT_PHASE] >= thermal_every:
                info[I_HEAT_PHASE] = 0
                accumulate_heat_flows(x, radius, start, nbr, temperature, conductivity,
                                      wall_pos, wall_temp, wall_fixed, heat_flow)
                dt_heat = thermal_every * dt
                for i in range(n):
                    temperature[i] += dt_heat * heat_flow[i] / (mass[i] * heat_capacity)
    info[I_STEPS] = n_steps
    return STATUS_OK
