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
    # at most MAX_SPECS RVEs of at most MAX_PARTICLES disks (overridable at plan time)
    [material]   young_modulus = 600e6 ...   # services.dem.params.Material fields
    [sizes]      r_min = 0.003 ...
    [protocol]   wall_speed = 0.005 ...      # services.rve.protocol.ProtocolSettings fields
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from ..contracts.limits import MAX_PARTICLES, MAX_RVE_STEPS, MAX_SPECS
from ..dem.params import Material, SizeDistribution
from ..rve.protocol import ProtocolSettings, RveSpec, check_step_budget
from ..toml_config import load_toml_model, validation_lines


class CampaignError(ValueError):
    """A campaign file is malformed; the message names the field."""


MAX_SEED = 2**62         # seeds stay well inside SQLite's signed 64-bit integers


class Range(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)
    start: float = Field(gt=0, lt=0.5)
    stop: float = Field(gt=0, lt=0.5)
    step: float = Field(gt=0)

    @model_validator(mode="after")
    def _ordered(self):
        if self.stop < self.start:
            raise ValueError(f"stop ({self.stop}) must be >= start ({self.start})")
        return self

    def count(self) -> int:
        """Levels from start to stop; a step so small that they cannot be counted gives a
        count above any cap (``--max-specs`` refuses it, naming porosities)."""
        levels = (self.stop - self.start) / self.step
        return int(round(levels)) + 1 if levels < 2**62 else 2**62


class Count(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")
    count: int = Field(ge=1, le=1000)


class Campaign(BaseModel):
    """A grid of target porosities × wall-speed ratios (docs/method.md §4), optionally × the
    turns of a turning strain path (``RveSpec.turn``; None: the method's one stretch)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)
    name: str = Field(min_length=1)
    particles: int = Field(500, ge=10)
    seed: int = Field(1000, ge=0, le=MAX_SEED)
    porosities: list[float] | Range = Range(start=0.10, stop=0.18, step=0.005)
    ratios: list[float] | Count = Count(count=8)
    turns: list[float | None] = Field([None], min_length=1,
                                      description="porosity margins where the strain path "
                                                  "turns (None: no turn)")
    material: Material = Material()
    sizes: SizeDistribution = SizeDistribution()
    protocol: ProtocolSettings = ProtocolSettings()

    @field_validator("porosities", "ratios")
    @classmethod
    def _not_empty(cls, value):
        if isinstance(value, list) and not value:
            raise ValueError("at least one level")
        return value

    def size(self) -> int:
        """Number of RVEs, without building them."""
        p, r = self.porosities, self.ratios
        return ((p.count() if isinstance(p, Range) else len(p))
                * (r.count if isinstance(r, Count) else len(r)) * len(self.turns))

    def check_limits(self, max_specs: int = MAX_SPECS,
                     max_particles: int = MAX_PARTICLES) -> None:
        """Refuse, before anything is built, a campaign above the caps (CampaignError)."""
        if self.size() > max_specs:
            raise CampaignError(f"porosities × ratios × turns: {self.size()} RVEs, more than the "
                                f"limit {max_specs} (fewer levels, or raise "
                                "--max-specs)")
        if self.particles > max_particles:
            raise CampaignError(f"particles: {self.particles} disks per RVE, more than the "
                                f"limit {max_particles} (raise --max-particles)")

    def porosity_levels(self) -> list[float]:
        p = self.porosities
        if isinstance(p, Range):
            return [round(p.start + i * p.step, 10) for i in range(p.count())]
        return list(p)

    def ratio_levels(self) -> list[float]:
        r = self.ratios
        if isinstance(r, Count):
            return [1.0] if r.count == 1 else np.linspace(1.0, 0.0, r.count).round(12).tolist()
        return list(r)

    def check_step_budget(self, max_steps: int = MAX_RVE_STEPS) -> None:
        """Refuse, before anything is enqueued, a campaign whose RVEs would take more DEM
        steps each than ``max_steps`` (CampaignError naming the fields that set them)."""
        seen = set()
        for spec in self.specs():
            shape = (spec.porosity, spec.ratio)
            if shape in seen:  # the estimate depends on the target and the ratio only (a
                # turn is estimated as one stretch)
                continue
            seen.add(shape)
            try:
                check_step_budget(spec, max_steps, what=f"the RVE of porosity {spec.porosity:g}"
                                  f" and ratio {spec.ratio:g}")
            except ValueError as err:
                raise CampaignError(str(err)) from None

    def specs(self) -> list[RveSpec]:
        """One spec per (porosity, ratio, turn), seeds seed, seed + 1, … in that order."""
        out = []
        for i, (eta, ratio, turn) in enumerate((e, r, t) for e in self.porosity_levels()
                                               for r in self.ratio_levels()
                                               for t in self.turns):
            out.append(RveSpec(particles=self.particles, porosity=eta, ratio=ratio, turn=turn,
                               seed=self.seed + i, material=self.material, sizes=self.sizes,
                               protocol=self.protocol))
        return out


PRESETS = {
    "paper": Campaign(name="paper"),
    # RVEs whose stress anisotropy is set apart from their fabric: a horizontal (or mixed)
    # compression that turns vertical for its last 1–4 % of porosity (docs/method.md §4)
    "paths": Campaign(name="paths", seed=5000, porosities=Range(start=0.10, stop=0.18,
                                                                step=0.01),
                      ratios=[0.0, 0.25, 0.5], turns=[0.01, 0.02, 0.04]),
}


def load_campaign(path: Path, max_specs: int = MAX_SPECS,
                  max_particles: int = MAX_PARTICLES,
                  max_steps: int = MAX_RVE_STEPS) -> Campaign:
    """Read a campaign TOML; any bad field, a size above the caps, or RVEs above the step
    budget raise :class:`CampaignError` naming it."""
    campaign = load_toml_model(path, Campaign, CampaignError)
    try:
        campaign.check_limits(max_specs, max_particles)
    except CampaignError as err:
        raise CampaignError(f"{path}: {err}") from None
    try:
        campaign.specs()
    except ValidationError as err:
        raise CampaignError(f"{path}: " + validation_lines(err)) from None
    try:
        campaign.check_step_budget(max_steps)
    except CampaignError as err:
        raise CampaignError(f"{path}: {err}") from None
    return campaign
