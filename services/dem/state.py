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
