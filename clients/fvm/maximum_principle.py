"""The discrete maximum principle as a check of a finished FVM run (docs/fvm.md)."""
from __future__ import annotations

import numpy as np

from .scene import Scene

DMP_TOLERANCE = 1e-9  # relative to the bounds' span (at least 1 K): the solves are exact to
                      # round-off, O(n eps) ~ 1e-12 for 10⁴ cells; three decades of margin


def maximum_principle(scene: Scene, diagonal: bool, fields) -> dict:
    """The discrete maximum principle: with no flux side and no source, the exact solution
    stays within [min, max] of the initial temperature and the boundary ones (T̄ of a
    temperature side, and T∞ of a convective side, which enters the scheme as a T̄ behind a
    larger resistance: a positive diagonal term and its source, no new coupling), for any
    SPD K. A value that varies along a side or in time counts with its min and max over the
    side and all times. Only implicit Euler at a fixed step with diagonal K (an M-matrix)
    guarantees it (``guaranteed``); BDF2, Crank–Nicolson, the error controller and K_xy do
    not, and they are checked all the same (the stress campaign in docs/benchmarks.md). The
    controller's answer may leave the bounds by its own local error: ``within_tolerance``
    says whether the excursion is within ``time.tolerance``. ``fields``: what the run
    recorded (probes and mean at every step, the fields at the output times and at the
    end)."""
    sides = scene.boundary.values()
    if any(b.kind == "flux" and b.value_range() != (0, 0) for b in sides):
        return {"checked": False, "why": "a flux side adds heat (no maximum principle)"}
    # a value along a side or in time: its min and max over the side and all times (linear
    # in time between its entries, so the extremes are entries)
    fixed = [v for b in sides if b.kind in ("temperature", "convective")
             for v in b.value_range()]
    lo = min([scene.initial["temperature"], *fixed])
    hi = max([scene.initial["temperature"], *fixed])
    values = [np.asarray(f) for f in fields if np.size(f)]
    t_min = float(min(v.min() for v in values))
    t_max = float(max(v.max() for v in values))
    slack = DMP_TOLERANCE * max(hi - lo, 1.0)
    held = bool(lo - slack <= t_min and t_max <= hi + slack)
    tolerance = scene.time.tolerance
    out = {"checked": True, "held": held,
           "guaranteed": diagonal and scene.time.scheme == "euler" and tolerance is None,
           "bounds_k": [lo, hi], "min_k": t_min, "max_k": t_max,
           "on": "probes and mean at every step, every cell at the output times and the end"}
    if not diagonal:
        out["why"] = "K has off-diagonal terms: the scheme does not guarantee the bounds"
    if not held and tolerance is not None:
        out["within_tolerance"] = bool(max(lo - t_min, t_max - hi) <= tolerance)
    return out
