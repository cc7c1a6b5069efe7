"""State of a DEM run: small frozen dataclasses of arrays with documented shapes and units.

The dataclasses are frozen (their fields cannot be rebound); the kernels update the arrays in
place. Disks are rods of unit length: mass m = ρ π r² · 1 m, inertia I = m r²/2 (docs/method.md §1).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .walls import WALL_NAMES


@dataclass(frozen=True)
class Particles:
    """Disks.

    Attributes:
        position: centres, m, float64 [n, 2].
        velocity: m/s, [n, 2] (at half steps while a leapfrog run is under way).
        spin: angular velocity, rad/s, [n].
        radius: m, [n]. mass: kg (per metre of rod), [n]. inertia: kg·m², [n].
        temperature: K, [n].
    """

    position: np.ndarray
    velocity: np.ndarray
    spin: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    temperature: np.ndarray

    @classmethod
    def at_rest(cls, position: np.ndarray, radius: np.ndarray, density: float,
                temperature: float | np.ndarray = 0.0) -> Particles:
        """Disks at rest at ``position`` (m, [n, 2]) with ``radius`` (m, [n]) and ρ (kg/m³)."""
        position = np.ascontiguousarray(position, dtype=np.float64).reshape(-1, 2).copy()
        radius = np.ascontiguousarray(radius, dtype=np.float64).copy()
        n = radius.shape[0]
        if position.shape[0] != n:
            raise ValueError(f"position has {position.shape[0]} rows but radius has {n}")
        if not (np.all(np.isfinite(position)) and np.all(np.isfinite(radius))):
            raise ValueError("position and radius must be finite")
        if np.any(radius <= 0):
            raise ValueError(f"radius must be > 0 m (disk {int(np.argmin(radius))} has "
                             f"{radius.min()})")
        mass = density * np.pi * radius**2
        return cls(position=position, velocity=np.zeros((n, 2)), spin=np.zeros(n),
                   radius=radius, mass=mass, inertia=0.5 * mass * radius**2,
                   temperature=np.broadcast_to(np.asarray(temperature, float), (n,)).copy())

    @property
    def n(self) -> int:
        return self.radius.shape[0]

    def copy(self) -> Particles:
        return Particles(*(np.array(getattr(self, f)) for f in self.__dataclass_fields__))


@dataclass(frozen=True)
class Walls:
    """Four axis-aligned walls, in the order x_lo, x_hi, y_lo, y_hi (see :mod:`.walls`).

    Attributes:
        position: wall coordinates, m, [4].
        velocity: rate of change of each coordinate, m/s, [4] (inward: +, −, +, −).
        temperature: K, [4]; used only where ``fixed_temperature`` is set.
        fixed_temperature: bool [4]; False: the wall is insulated.
    """

    position: np.ndarray
    velocity: np.ndarray
    temperature: np.ndarray
    fixed_temperature: np.ndarray

    @classmethod
    def box(cls, x_lo: float, x_hi: float, y_lo: float, y_hi: float,
            velocity=(0.0, 0.0, 0.0, 0.0), temperature=(0.0, 0.0, 0.0, 0.0),
            fixed_temperature=(False, False, False, False)) -> Walls:
        """A box [x_lo, x_hi] × [y_lo, y_hi] (m); walls insulated unless marked fixed."""
        position = np.array([x_lo, x_hi, y_lo, y_hi], dtype=np.float64)
        if not np.all(np.isfinite(position)) or x_hi <= x_lo or y_hi <= y_lo:
            raise ValueError(f"walls must be finite with x_lo < x_hi and y_lo < y_hi "
                             f"(got {dict(zip(WALL_NAMES, position.tolist()))})")
        velocity = np.array(velocity, dtype=np.float64)
        temperature = np.array(temperature, dtype=np.float64)
        if velocity.shape != (4,) or not np.all(np.isfinite(velocity)):
            raise ValueError(f"wall velocity must be 4 finite numbers, got {velocity}")
        if temperature.shape != (4,) or not np.all(np.isfinite(temperature)):
            raise ValueError(f"wall temperature must be 4 finite numbers, got {temperature}")
        return cls(position=position, velocity=velocity, temperature=temperature,
                   fixed_temperature=np.array(fixed_temperature, dtype=np.bool_))

    def copy(self) -> Walls:
        return Walls(*(np.array(getattr(self, f)) for f in self.__dataclass_fields__))


@dataclass
class Contacts:
    """The Verlet half list with the contact history, fixed capacity (docs/method.md §2).

    ``start`` [n + 1] and ``nbr`` [capacity] are the list in CSR form (pairs i < j), ``ft`` the
    tangential spring of each entry, N; the ``*_new`` arrays are the kernel's scratch for a
    rebuild, which carries the history across by pair key; ``x_build`` the positions at the
    last build, m, [n, 2] (inf: build at the next step); ``wall_ft`` the tangential spring of
    each disk at each wall, N, [n, 4]. On overflow the kernel reports the entries it needs and
    :meth:`regrow` makes room, never truncating.
    """

    start: np.ndarray
    nbr: np.ndarray
    ft: np.ndarray
    start_new: np.ndarray
    nbr_new: np.ndarray
    ft_new: np.ndarray
    x_build: np.ndarray
    wall_ft: np.ndarray

    @classmethod
    def empty(cls, n: int, capacity: int) -> Contacts:
        return cls(start=np.zeros(n + 1, np.int64), nbr=np.zeros(capacity, np.int64),
                   ft=np.zeros(capacity), start_new=np.zeros(n + 1, np.int64),
                   nbr_new=np.zeros(capacity, np.int64), ft_new=np.zeros(capacity),
                   x_build=np.full((n, 2), np.inf), wall_ft=np.zeros((n, 4)))

    @property
    def capacity(self) -> int:
        return self.nbr.shape[0]

    @property
    def built(self) -> bool:
        return bool(np.isfinite(self.x_build[0, 0]))

    def regrow(self, needed: int) -> None:
        """Room for at least ``needed`` entries (1.5 × + 16), keeping the entries in use."""
        capacity = int(1.5 * needed) + 16
        used = int(self.start[-1])
        nbr, ft = np.zeros(capacity, np.int64), np.zeros(capacity)
        nbr[:used], ft[:used] = self.nbr[:used], self.ft[:used]
        self.nbr, self.ft = nbr, ft
        self.nbr_new, self.ft_new = np.zeros(capacity, np.int64), np.zeros(capacity)

    def pairs(self) -> np.ndarray:
        """Candidate pairs of the current list, int64 [m, 2] (i < j)."""
        counts = np.diff(self.start)
        i = np.repeat(np.arange(self.start.shape[0] - 1), counts)
        return np.column_stack([i, self.nbr[: self.start[-1]]])
