"""Error-controlled implicit time stepping of a linear system ``M dT/dt = −A T + b`` with a
diagonal capacity M and constant A, b: the frozen-network DEM heat and the FVM both have
this form. A leaf: it imports nothing of grainheat.

Method: extrapolated implicit Euler. Each step of size h takes one Euler step of h and two
of h/2; their difference e = T½ − T₁ estimates the local error, and the answer kept is the
Richardson extrapolation 2 T½ − T₁ (second order; its amplification factor
2/(1 − z/2)² − 1/(1 − z) tends to 0 as z → −∞, so it is L-stable, like Euler itself).

Control: a step is accepted when max|e| ≤ ``tolerance`` (K), and the next h is
0.9 h (tolerance / max|e|)^½, clipped to [h/4, 4h], then rounded *down* to the ladder
h₀·2ᵏ. So the matrix M + hA is factorized once per rung (cached), not once per step;
the steps that land exactly on a requested output time are the only other
factorizations.

Steady-state stop: when max|∂T/∂t| · (t_end − t) < ``tolerance`` even the current rate,
kept until the end, would change no value by more than the tolerance; integration stops,
and the remaining output times get the final state (said in the result).
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

Solver = Callable[[np.ndarray], np.ndarray]


@dataclass
class AdaptiveResult:
    """Output times (s), states there [m, n], the accepted step times (s) and counts."""

    times: np.ndarray
    states: np.ndarray
    step_times: list[float] = field(default_factory=list)
    steps: int = 0
    rejected: int = 0
    solves: int = 0
    factorizations: int = 0
    stopped_at: float | None = None  # s, when the steady-state test ended the run early

    def counts(self) -> dict:
        return {"steps": self.steps, "rejected_steps": self.rejected, "solves": self.solves,
                "factorizations": self.factorizations,
                "steady_state_stop_s": self.stopped_at}


def integrate_adaptive(factor: Callable[[float], Solver], capacity: np.ndarray,
                       source: np.ndarray, temperature: np.ndarray, t_end: float,
                       tolerance: float, output_times=(), first_step: float | None = None,
                       max_step: float | None = None, steady_stop: bool = True,
                       observe: Callable[[float, np.ndarray], None] | None = None
                       ) -> AdaptiveResult:
    """Integrate from T(0) = ``temperature`` (K, [n]) to ``t_end`` (s).

    ``factor(h)`` returns a solver of (M + hA) x = rhs; ``capacity`` is diag(M) [n] and
    ``source`` is b [n]. ``output_times`` (s, within [0, t_end]) are hit exactly and
    returned with ``t_end``; ``observe(t, T)`` is called after every accepted step (T is a
    view: copy what you keep).
    """
    if not (tolerance > 0 and math.isfinite(tolerance)):
        raise ValueError(f"tolerance must be > 0 K, got {tolerance}")
    if not (t_end > 0 and math.isfinite(t_end)):
        raise ValueError(f"t_end must be > 0 s, got {t_end}")
    wanted = np.unique(np.append(np.asarray(output_times, dtype=float), t_end))
    if wanted[0] < 0 or wanted[-1] > t_end:
        raise ValueError(f"output times must lie in [0, {t_end}] s")
    h0 = first_step or t_end * 1e-4
    max_step = max_step or t_end
    cache: dict[float, Solver] = {}
    result = AdaptiveResult(times=wanted, states=np.zeros((wanted.size, temperature.size)))

    def solver(h: float) -> Solver:
        if h not in cache:
            cache[h] = factor(h)
            result.factorizations += 1
        return cache[h]

    def euler(state: np.ndarray, h: float) -> np.ndarray:
        result.solves += 1
        return solver(h)(capacity * state + h * source)

    t, state = 0.0, np.array(temperature, dtype=float)
    out = 0
    while out < wanted.size and wanted[out] <= 0.0:
        result.states[out] = state
        out += 1
    rung = 0  # h = h0·2^rung
    top = int(math.floor(math.log2(max_step / h0))) if max_step >= h0 else 0
    while out < wanted.size:
        h = min(h0 * 2.0**rung, max_step)
        landing = t + h >= wanted[out] - 1e-12 * max(1.0, wanted[out])
        if landing:
            h = wanted[out] - t
        whole = euler(state, h)
        half = euler(euler(state, 0.5 * h), 0.5 * h)
        error = float(np.max(np.abs(half - whole)))
        if error > tolerance:
            if h < 1e-12 * t_end:
                raise RuntimeError(f"the step fell below {h:.3g} s at t = {t:.6g} s: the "
                                   f"tolerance {tolerance} K cannot be met")
            result.rejected += 1
            shrink = max(0.25, 0.9 * math.sqrt(tolerance / error))
            rung = int(math.floor(math.log2(h * shrink / h0)))
            continue
        new = 2.0 * half - whole
        rate = float(np.max(np.abs(new - state))) / h
        t += h
        state = new
        result.steps += 1
        result.step_times.append(t)
        if observe is not None:
            observe(t, state)
        while out < wanted.size and wanted[out] <= t + 1e-12 * max(1.0, t):
            result.states[out] = state
            out += 1
        if steady_stop and out < wanted.size and rate * (t_end - t) < tolerance:
            result.stopped_at = float(t)
            result.states[out:] = state
            break
        if not landing:
            rung = min(rung + _rungs(error, tolerance), top)
    return result


def _rungs(error: float, tolerance: float) -> int:
    """Ladder rungs to move: log2 of 0.9 (tolerance/error)^½ clipped to [¼, 4], rounded
    down (a step never grows past what the estimate allows)."""
    factor = 4.0 if error == 0 else min(4.0, max(0.25, 0.9 * math.sqrt(tolerance / error)))
    return int(math.floor(math.log2(factor)))
