"""Typed, validated parameters of the DEM engine (docs/method.md §1–2).

Every physical field carries its SI unit in its description. The models are frozen and refuse
unknown keys, NaN and infinities; :func:`validated` turns pydantic's error into a
:class:`ParameterError` whose message names the field, the allowed range and the value given.
"""
from __future__ import annotations

import math
from typing import Any, TypeVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from ..contracts.errors import ParameterError, describe_validation_error


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


class Material(_Frozen):
    """Particle material of the reference study (docs/method.md §1 defaults)."""

    density: float = Field(2650.0, gt=0, description="particle density ρs, kg/m³")
    young_modulus: float = Field(600e6, gt=0, description="Young's modulus E, Pa (Eq. 7)")
    stiffness_ratio: float = Field(
        0.8, ge=0, le=1, description="tangential-to-normal stiffness ratio ν = s_t/s_n (Eq. 8)")
    friction_angle: float = Field(
        0.5, ge=0, lt=math.pi / 2,
        description="friction angle φ, rad; the Coulomb coefficient is tan φ (Eq. 6)")
    wall_friction: float = Field(
        0.0, ge=0, description="particle–wall Coulomb coefficient, dimensionless (0: frictionless)")
    conductivity: float = Field(100.0, gt=0, description="thermal conductivity k, W/(m·K)")
    heat_capacity: float = Field(100.0, gt=0, description="specific heat capacity cp, J/(kg·K)")
    damping: float = Field(
        0.1, ge=0, lt=1,
        description="non-viscous damping fraction μ of Eq. 9, dimensionless (0: undamped)")

    @property
    def friction_coefficient(self) -> float:
        """Coulomb coefficient tan φ (docs/method.md §1)."""
        return math.tan(self.friction_angle)


class SizeDistribution(_Frozen):
    """Disk radii, uniform in [r_min, r_max] (docs/method.md §1: 3–7 mm)."""

    r_min: float = Field(3e-3, gt=0, description="smallest radius, m")
    r_max: float = Field(7e-3, gt=0, description="largest radius, m")

    @model_validator(mode="after")
    def _ordered(self) -> SizeDistribution:
        if self.r_min > self.r_max:
            raise ValueError(
                f"r_min must be <= r_max (got r_min={self.r_min} m > r_max={self.r_max} m)")
        return self

    @property
    def r_mean(self) -> float:
        return 0.5 * (self.r_min + self.r_max)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` radii in m, uniform in [r_min, r_max], shape [n]."""
        return rng.uniform(self.r_min, self.r_max, n)


class RunSettings(_Frozen):
    """Numerical settings of a DEM run (docs/method.md §2)."""

    time_step: float | None = Field(
        None, gt=0,
        description="mechanical time step, s; None: safety_factor × the critical step. "
                    "A step above the critical step is refused")
    safety_factor: float = Field(
        0.1, gt=0, le=1,
        description="fraction of the critical step used when time_step is None, dimensionless; "
                    "the critical step bounds one contact, 0.1 leaves room for ~6 contacts a disk")
    skin: float = Field(
        0.3e-3, gt=0,
        description="Verlet skin, m; the list is rebuilt when a disk has moved by half of it")
    wall_stiffness_factor: float = Field(
        2.0, gt=0,
        description="wall stiffness s_n = factor × E × r, dimensionless (the method's text: 2; "
                    "the source's DEM code: 1)")
    max_overlap_fraction: float = Field(
        0.6, gt=0, lt=1,
        description="blow-up guard: largest overlap as a fraction of the smaller radius")
    energy_growth_tolerance: float = Field(
        0.05, gt=0,
        description="blow-up guard for undamped runs with fixed walls: largest relative growth "
                    "of the total mechanical energy, dimensionless")
    damp_rotation: bool = Field(
        True, description="apply Eq. 9's damping to the torque as well (−μ|M| sign ω)")
    thermal: bool = Field(
        False, description="integrate the explicit thermal pipe model (Eq. 10–11); "
                           "False: mechanics only, temperature never touched")
    thermal_safety_factor: float = Field(
        0.5, gt=0, le=1,
        description="fraction of the explicit thermal stability bound used as heat step")
    chunk_steps: int = Field(
        2000, ge=1, description="steps per compiled call: the driver regains control between")


T = TypeVar("T", bound=BaseModel)


def validated(model: type[T], **values: Any) -> T:
    """Build ``model`` from ``values``; a bad value raises :class:`ParameterError`."""
    try:
        return model(**values)
    except ValidationError as err:
        raise ParameterError(describe_validation_error(model, err)) from None
