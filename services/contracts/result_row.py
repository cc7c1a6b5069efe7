"""The typed row of one RVE result in the database's ``results`` table (method §3–4): what the
RVE protocol measures and the store writes (a test holds its fields equal to the table's)."""
from __future__ import annotations

from dataclasses import astuple, dataclass, fields


@dataclass(frozen=True)
class ResultRow:
    porosity: float           # η measured in the hull (not the target)
    porosity_at_stop: float   # η when the walls stopped
    fxx: float                # fabric F (Eq. 12), trace 1
    fyy: float
    fxy: float
    f: float                  # f = Fxx − Fyy
    kxx: float                # K̃ = K/k (Eq. 17), dimensionless
    kyy: float
    kxy: float
    particles: int
    internal: int
    contacts: int
    considered: int
    hull_area: float          # m²
    steps_compression: int
    steps_relaxation: int
    converged: int            # 0/1: the relaxation met its criterion
    kinetic_ratio: float
    unbalanced_ratio: float
    time_step: float          # s
    wall_time: float          # s, the RVE itself
    code_version: str

    @classmethod
    def from_summary(cls, s: dict, code_version: str) -> ResultRow:
        """The row of an ``RveResult.summary()``."""
        fabric, k = s["fabric"], s["conductivity_dimensionless"]
        counts, steps, equilibrium = s["counts"], s["steps"], s["equilibrium"]
        return cls(
            porosity=s["porosity"], porosity_at_stop=s["porosity_at_stop"],
            fxx=fabric["xx"], fyy=fabric["yy"], fxy=fabric["xy"], f=s["f"],
            kxx=k["xx"], kyy=k["yy"], kxy=k["xy"],
            particles=counts["particles"], internal=counts["internal"],
            contacts=counts["contacts"], considered=counts["considered"],
            hull_area=s["hull_area_m2"], steps_compression=steps["compression"],
            steps_relaxation=steps["relaxation"], converged=int(s["converged"]),
            kinetic_ratio=equilibrium["kinetic_ratio"],
            unbalanced_ratio=equilibrium["unbalanced_ratio"],
            time_step=s["time_step_s"], wall_time=s["wall_time_s"]["total"],
            code_version=code_version)

    def values(self) -> tuple:
        """The row's values in :data:`RESULT_COLUMNS` order."""
        return astuple(self)


RESULT_COLUMNS = tuple(f.name for f in fields(ResultRow))
