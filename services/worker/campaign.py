"""Campaigns: the grid of RVE job specs (docs/method.md §4) from a preset or a TOML file.

The paper preset: target porosity 10.0 % … 18.0 % in steps of 0.5 % (17 levels) × 8
horizontal/vertical wall-speed ratios from isotropic (1) to purely horizontal (0), 500 disks,
a distinct seed for each RVE (its own initial layout): 136 specs.

A campaign file (all keys optional but ``name``)::

    name = "my-grid"
    particles = 500
    seed = 1000                      # first seed; RVE i gets seed + i
    porosities = [0.12, 0.14]        # or {start = 0.10, stop = 0.18, step = 0.005}
    ratios = [1.0, 0.5, 0.0]         # or {count = 8} (evenly from 1 to 0)
    [material]   young_modulus = 600e6 ...   # services.dem.params.Material fields
    [sizes]      r_min = 0.003 ...
    [protocol]   wall_speed = 0.005 ...      # services.rve.protocol.ProtocolSettings fields
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..dem.params import Material, SizeDistribution
from ..rve.protocol import ProtocolSettings, RveSpec


class CampaignError(ValueError):
    """A campaign file is malformed; the message names the field."""


class Range(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)
    start: float = Field(gt=0, lt=0.5)
    stop: float = Field(gt=0, lt=0.5)
    step: float = Field(gt=0)


class Count(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")
    count: int = Field(ge=1, le=1000)


class Campaign(BaseModel):
    """A grid of target porosities × wall-speed ratios (docs/method.md §4)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)
    name: str = Field(min_length=1)
    particles: int = Field(500, ge=10)
    seed: int = Field(1000, ge=0)
    porosities: list[float] | Range = Range(start=0.10, stop=0.18, step=0.005)
    ratios: list[float] | Count = Count(count=8)
    material: Material = Material()
    sizes: SizeDistribution = SizeDistribution()
    protocol: ProtocolSettings = ProtocolSettings()

    def porosity_levels(self) -> list[float]:
        p = self.porosities
        if isinstance(p, Range):
            n = int(round((p.stop - p.start) / p.step)) + 1
            return [round(p.start + i * p.step, 10) for i in range(n)]
        return list(p)

    def ratio_levels(self) -> list[float]:
        r = self.ratios
        if isinstance(r, Count):
            return [1.0] if r.count == 1 else np.linspace(1.0, 0.0, r.count).round(12).tolist()
        return list(r)

    def specs(self) -> list[RveSpec]:
        """One spec per (porosity, ratio), seeds seed, seed + 1, … in that order."""
        out = []
        for i, (eta, ratio) in enumerate((e, r) for e in self.porosity_levels()
                                         for r in self.ratio_levels()):
            out.append(RveSpec(particles=self.particles, porosity=eta, ratio=ratio,
                               seed=self.seed + i, material=self.material, sizes=self.sizes,
                               protocol=self.protocol))
        return out


PRESETS = {"paper": Campaign(name="paper")}


def load_campaign(path: Path) -> Campaign:
    """Read a campaign TOML; any bad field raises :class:`CampaignError` naming it."""
    from ..toml_config import load_toml_model, validation_lines

    campaign = load_toml_model(path, Campaign, CampaignError)
    try:
        campaign.specs()
    except ValidationError as err:
        raise CampaignError(f"{path}: " + validation_lines(err)) from None
    return campaign
