"""Time integration: the critical step and the many-steps-per-call leapfrog kernel
(docs/method.md §2).

The integrator is leapfrog (kick–drift, symplectic, second order): velocities and spins live
at half steps, ``v^{n+1/2} = v^{n−1/2} + dt (f^n + f_d^n)/m`` and
``x^{n+1} = x^n + dt v^{n+1/2}``. Forces at step n use ``v^{n−1/2}`` for the tangential slip
(exactly the displacement of the last step) and for Eq. 9's damping.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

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

# Slots of the float parameter vector ``p`` handed to :func:`advance`.
P_DT = 0
P_YOUNG = 1
P_STIFFNESS_RATIO = 2
P_FRICTION = 3
P_WALL_FRICTION = 4
P_DAMPING = 5
P_DAMP_ROTATION = 6
P_WALL_FACTOR = 7
P_MAX_OVERLAP = 8
P_SKIN = 9
P_CONDUCTIVITY = 10
P_HEAT_CAPACITY = 11
P_THERMAL_EVERY = 12
N_PARAMS = 13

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
    s_pair = 2.0 * material.young_modulus * r1 * r2 / (r1 + r2)
    s_wall = wall_stiffness_factor * material.young_modulus * radii
    m_wall = rod_mass * radii**2
    spring = max(1.0, 3.0 * material.stiffness_ratio)
    omega2 = spring * max(np.max(s_pair / m_pair), np.max(s_wall / m_wall))
    return 2.0 / math.sqrt(omega2)


@njit(cache=True)
def advance(n_steps, x, v, omega, radius, mass, inertia, force, torque, start, nbr, ft,
            start_new, nbr_new, ft_new, x_build, wall_pos, wall_vel, wall_ft, wall_load,
            temperature, heat_flow, wall_temp, wall_fixed, p, info):
    """Advance the packing by up to ``n_steps`` mechanical steps in one compiled call.

    Per step: rebuild the Verlet list if a disk has moved more than half the skin (history
    carried by pair key), pair forces (Eq. 5–8), wall forces, Eq. 9 damping, leapfrog kick and
    drift, wall motion, and — if ``p[P_THERMAL_EVERY] > 0`` — the explicit heat update
    (Eq. 10–11) every that many steps with the heat step ``that × dt``.

    All arrays are updated in place (shapes as in :class:`.state.Particles`, ``.Walls`` and
    ``.Contacts``). ``info[I_STEPS]`` returns the steps done. Returns a status: STATUS_OK,
    STATUS_LIST_OVERFLOW (the list needs ``info[I_NEEDED]`` entries; state is consistent,
    regrow and call again), STATUS_NOT_FINITE or STATUS_OVERLAP (blow-up: ``info`` names the
    disk and the other body, −1 for a wall).
    """
    n = x.shape[0]
    dt = p[P_DT]
    young = p[P_YOUNG]
    nu = p[P_STIFFNESS_RATIO]
    mu_f = p[P_FRICTION]
    mu_w = p[P_WALL_FRICTION]
    damping = p[P_DAMPING]
    damp_rotation = p[P_DAMP_ROTATION] != 0.0
    wall_factor = p[P_WALL_FACTOR]
    max_overlap = p[P_MAX_OVERLAP]
    half_skin2 = 0.25 * p[P_SKIN] * p[P_SKIN]
    conductivity = p[P_CONDUCTIVITY]
    heat_capacity = p[P_HEAT_CAPACITY]
    thermal_every = int(p[P_THERMAL_EVERY])
    worst_disp2 = max_displacement_sq(x, x_build)
    info[I_STATUS] = STATUS_OK
    for step in range(n_steps):
        info[I_STEPS] = step
        if worst_disp2 > half_skin2:
            needed = build_verlet_list(x, radius, p[P_SKIN], start_new, nbr_new)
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
                if speed > 0.0:
                    c = damping * math.sqrt(fx * fx + fy * fy) / speed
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
