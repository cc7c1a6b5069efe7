"""Error-controlled implicit time stepping of a linear system ``M dT/dt = −A T + b`` with a
diagonal capacity M and constant A, b: the frozen-network DEM heat and the FVM both have
this form. A leaf: it imports nothing of grainheat. Two methods:

:func:`integrate_adaptive`, extrapolated implicit Euler (three solves a step, L-stable for
any A); and :func:`integrate_bdf`, BDF up to order 4 on a ladder of steps (one solve a
step, an embedded error estimate, for symmetric A: the frozen-network DEM heat).

Extrapolated implicit Euler. Each step of size h takes one Euler step of h and two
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
    over_tolerance: int = 0  # integrate_bdf: steps accepted at the smallest step over it

    def counts(self) -> dict:
        return {"steps": self.steps, "rejected_steps": self.rejected, "solves": self.solves,
                "factorizations": self.factorizations,
                "steady_state_stop_s": self.stopped_at}


def integrate_adaptive(factor: Callable[[float], Solver], capacity: np.ndarray,
                       source: np.ndarray | Callable[[float], np.ndarray],
                       temperature: np.ndarray, t_end: float,
                       tolerance: float, output_times=(), first_step: float | None = None,
                       max_step: float | None = None, steady_stop: bool = True,
                       observe: Callable[[float, np.ndarray], None] | None = None,
                       landings=(), settled: float = 0.0) -> AdaptiveResult:
    """Integrate from T(0) = ``temperature`` (K, [n]) to ``t_end`` (s).

    ``factor(h)`` returns a solver of (M + hA) x = rhs; ``capacity`` is diag(M) [n] and
    ``source`` is b [n], or b(t) [n] (t in s) evaluated at each Euler solve's own end time
    (the whole step at t + h, the half steps at t + h/2 and t + h: each accepted step takes in
    h·b(t + h/2), exact for a b linear over the step). ``output_times`` (s, within
    [0, t_end]) are hit exactly and returned with ``t_end``; steps also land on
    ``landings`` (s: where b has kinks) without recording them; the steady-state stop waits
    until ``settled`` (s: b changes no more after it). ``observe(t, T)`` is called after
    every accepted step (T is a view: copy what you keep).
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
    b_at = source if callable(source) else (lambda t, b=source: b)

    def solver(h: float) -> Solver:
        if h not in cache:
            cache[h] = factor(h)
            result.factorizations += 1
        return cache[h]

    def euler(state: np.ndarray, t_new: float, h: float) -> np.ndarray:
        result.solves += 1
        return solver(h)(capacity * state + h * b_at(t_new))

    marks = np.unique(np.concatenate([wanted, np.asarray(landings, dtype=float)]))
    t, state = 0.0, np.array(temperature, dtype=float)
    out = mark = 0
    while out < wanted.size and wanted[out] <= 0.0:
        result.states[out] = state
        out += 1
    while marks[mark] <= 0.0:
        mark += 1
    rung = 0  # h = h0·2^rung
    top = int(math.floor(math.log2(max_step / h0))) if max_step >= h0 else 0
    while out < wanted.size:
        h = min(h0 * 2.0**rung, max_step)
        landing = t + h >= marks[mark] - 1e-12 * max(1.0, marks[mark])
        if landing:
            h = marks[mark] - t
        whole = euler(state, t + h, h)
        half = euler(euler(state, t + 0.5 * h, 0.5 * h), t + h, 0.5 * h)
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
        while mark < marks.size - 1 and marks[mark] <= t + 1e-12 * max(1.0, t):
            mark += 1
        if (steady_stop and out < wanted.size and t >= settled
                and rate * (t_end - t) < tolerance):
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



# --------------------------------------------------------------------------------------
# BDF on a step ladder: one solve per step
# --------------------------------------------------------------------------------------

# constant-step BDF of order q: Σⱼ αⱼ T(t + h − j h) = h (b − A T(t + h)) / M, α₀ first; and
# the constant C of its local error C h^(q+1) T^(q+1)
BDF_ALPHA = {1: (1.0, -1.0), 2: (1.5, -2.0, 0.5), 3: (11 / 6, -3.0, 1.5, -1 / 3),
             4: (25 / 12, -4.0, 3.0, -4 / 3, 0.25)}
BDF_ERROR = {1: 1 / 2, 2: 2 / 9, 3: 3 / 22, 4: 12 / 125}
Observer = Callable[[float, np.ndarray, float, list[tuple[float, np.ndarray]]], None]


def integrate_bdf(factor: Callable[[float], Solver], capacity: np.ndarray,
                  source: np.ndarray, temperature: np.ndarray, t_end: float,
                  tolerance: float, first_step: float, top_step: float, order: int = 4,
                  output_times=(), safety: float = 0.5,
                  observe: Observer | None = None) -> AdaptiveResult:
    """Error-controlled BDF of ``order`` (1–4) from T(0) = ``temperature`` (K, [n]) to
    ``t_end`` (s), one solve per step.

    Stability: BDF1–4 are stable on the whole negative real axis and damp it at infinity,
    and ``M⁻¹A`` of a conductance network (A symmetric positive semi-definite, M diagonal
    > 0) has real eigenvalues ≥ 0, so every step size is stable (BDF3–4 are not A-stable:
    this is for such systems only).

    Steps: on a ladder ``top_step / 2ᵏ`` (the smallest ≤ ``first_step``), and the time is
    always a whole number of the current step, so every step is a constant-step BDF step
    from stored states, ``(M + h/α₀ A) T⁺ = −M Σⱼ αⱼ/α₀ T(t + h − jh) + h/α₀ b``: one
    factorization per rung (``factor(h/α₀)``; only the latest is used again, so ``factor``
    may refactorize one matrix in place). A step doubles once the time is a multiple of the
    doubled step, the states that one needs are stored, and its estimated error, 2^(q+1) ×
    the present one, stays below ``safety`` · ``tolerance``: changing the step needs no new
    start. The start: implicit Euler, then BDF2 … BDF``order``, one smallest step each.

    Error estimate, embedded (no extra solve): the polynomial through the last q + 1 states
    extrapolated to the new time, ``P``, errs by ``T^(q+1)/(q+1)! Π(t⁺ − tᵢ)`` and the step
    by ``C h^(q+1) T^(q+1)`` (:data:`BDF_ERROR`), so its local error is ``C h^(q+1) /
    (C h^(q+1) + Π/(q+1)!) · max|T⁺ − P|`` (K). A step whose estimate exceeds ``tolerance``
    is redone at half the step, the states it needs between the stored ones from the same
    polynomial (at the smallest step it is kept and counted, ``over_tolerance``). ``t_end``
    and every output time must be whole multiples of ``top_step``, so they are hit exactly.
    ``observe(t, T, h, used)`` is called after every accepted step with the states the step
    combined, ``used`` = [(t − jh, T) for j = 0 … q − 1] (views: copy what you keep); the
    counts are in the result.
    """
    if order not in BDF_ALPHA:
        raise ValueError(f"order must be one of {sorted(BDF_ALPHA)}, got {order}")
    if not (tolerance > 0 and math.isfinite(tolerance)):
        raise ValueError(f"tolerance must be > 0 K, got {tolerance}")
    if not (0 < first_step <= top_step and math.isfinite(top_step)):
        raise ValueError(f"need 0 < first_step <= top_step, got {first_step}, {top_step}")
    levels = max(0, math.ceil(math.log2(top_step / first_step) - 1e-9))
    unit = top_step / 2.0**levels  # the smallest step; times are integers in these units
    top_units = 2**levels
    wanted = np.unique(np.append(np.asarray(output_times, dtype=float), t_end))
    wanted_units = np.rint(wanted / unit).astype(np.int64)
    if (wanted[0] < 0 or wanted[-1] > t_end or np.any(wanted_units % top_units)
            or np.any(np.abs(wanted_units * unit - wanted) > 1e-9 * max(1.0, t_end))):
        raise ValueError(f"t_end and the output times must be whole multiples of the top step "
                         f"{top_step:g} s within [0, {t_end:g}] s, got {wanted.tolist()}")
    result = AdaptiveResult(times=wanted, states=np.zeros((wanted.size, temperature.size)))
    current: list = [None, None]  # (order, units) of the matrix factorized now, its solver

    def step_to(q: int, units: int, states: list[np.ndarray]) -> np.ndarray:
        """BDF-q over ``units`` from ``states`` = [T(t), T(t − h), …]."""
        alpha = BDF_ALPHA[q]
        if current[0] != (q, units):
            current[:] = [(q, units), factor(units * unit / alpha[0])]
            result.factorizations += 1
        rhs = (-alpha[1] / alpha[0]) * states[0]
        for j in range(2, q + 1):
            rhs += (-alpha[j] / alpha[0]) * states[j - 1]
        result.solves += 1
        return current[1](capacity * rhs + (units * unit / alpha[0]) * source)

    history: list[tuple[int, np.ndarray]] = []  # (time in units, T), oldest first
    keep = 2 * order + 2
    out = 0

    def accept(n: int, new: np.ndarray) -> None:
        nonlocal out
        history.append((n, new))
        del history[:-keep]
        while out < wanted.size and wanted_units[out] <= n:
            result.states[out] = new
            out += 1

    accept(0, np.array(temperature, dtype=float))
    step = 1
    while out < wanted.size:
        n = history[-1][0]
        q = min(order, len(history))  # the start: Euler, BDF2, … one step each
        used = [(n - j * step, _state_at(history, n - j * step, q)) for j in range(q)]
        new = step_to(q, step, [state for _, state in used])
        error = _bdf_error(history, n + step, new, step, q)
        if error > tolerance:
            if step > 1:
                result.rejected += 1
                step //= 2
                continue
            if math.isfinite(error):  # (infinite: a start-up step, no estimate yet)
                result.over_tolerance += 1  # at the smallest step: kept, and counted
        accept(n + step, new)
        result.steps += 1
        result.step_times.append((n + step) * unit)
        if observe is not None:
            observe((n + step) * unit, new, step * unit, [(m * unit, s) for m, s in used])
        n += step
        stored = {m for m, _ in history}
        if (q == order and step < top_units and n % (2 * step) == 0
                and error * 2.0 ** (q + 1) <= safety * tolerance
                and all(n - 2 * j * step in stored for j in range(1, order))):
            step *= 2
    return result


def _state_at(history: list[tuple[int, np.ndarray]], n: int, q: int) -> np.ndarray:
    """T at time ``n`` (units): a stored state, else the degree-q polynomial through the last
    q + 1 states (after a halved step: a time between them)."""
    for m, state in reversed(history):
        if m == n:
            return state
    return _lagrange(history[-(q + 1):], n)


def _lagrange(points: list[tuple[int, np.ndarray]], n: int) -> np.ndarray:
    """The polynomial through (time, T) points, at time ``n``."""
    out = np.zeros_like(points[0][1])
    for i, (a, state) in enumerate(points):
        weight = math.prod((n - b) / (a - b) for k, (b, _) in enumerate(points) if k != i)
        out += weight * state
    return out


def _bdf_error(history: list[tuple[int, np.ndarray]], n: int, new: np.ndarray, step: int,
               q: int) -> float:
    """The local error (K) of the BDF-q step to ``n`` (units) from the predictor's
    difference (see :func:`integrate_bdf`); infinite until q + 1 states exist (no step
    grows then)."""
    if len(history) < q + 1:
        return math.inf
    points = history[-(q + 1):]
    spread = math.prod(n - m for m, _ in points) / math.factorial(q + 1)
    own = BDF_ERROR[q] * step ** (q + 1)
    return own / (own + spread) * float(np.max(np.abs(new - _lagrange(points, n))))
