"""The step controller of services/stepping.py against answers made by hand (issue 27): the
steady-state stop on one slow exponential mode, the ladder's schedule on a problem with no
error at all, the growth rule's rungs at chosen errors, and the count of rejected steps
against the three solves every attempt costs."""
import math

import numpy as np
import pytest

from grainheat.services.stepping import _rungs, integrate_adaptive


def _diagonal(m, a):
    def factor(h):
        return lambda rhs: rhs / (m + h * a)
    return factor


def test_the_steady_stop_on_a_slow_mode_leaves_less_than_the_tolerance_to_come():
    """One mode, τ = 1000 s, from 0 towards 100 K over 10⁵ s at 10⁻³ K. The exact solution is
    100 (1 − e^(−t/τ)); what is still to come after a stop at t is 100 e^(−t/τ) (to t_end), so
    a stop is only allowed once 100 e^(−t/τ) ≤ tolerance, i.e. t ≥ τ ln(10⁵) = 11 513 s; and
    the stop's rule (the rate over the last step × the time left < tolerance) is met by the
    exact rate 0.1 e^(−t/τ) (10⁵ − t) < 10⁻³ near t* (solved below): the run must stop, not
    before t*, and every output (one after the stop) within 2 tolerances of the exponential."""
    tau, tol, t_end = 1000.0, 1e-3, 1e5
    m, a, b = np.array([1.0]), np.array([1.0 / tau]), np.array([100.0 / tau])
    r = integrate_adaptive(_diagonal(m, a), m, b, np.zeros(1), t_end, tol,
                           output_times=[5000.0, 50000.0])
    lo, hi = 0.0, t_end  # t*: 0.1 e^(−t/τ) (t_end − t) = tol, by bisection
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if 0.1 * math.exp(-mid / tau) * (t_end - mid) >= tol else (lo, mid)
    assert r.stopped_at is not None
    assert r.stopped_at >= tau * math.log(100.0 / tol) and r.stopped_at >= lo * (1 - 1e-6)
    assert r.stopped_at < 50000.0  # (t* ≈ 16 000 s; a slow mode must not run to the end)
    exact = 100.0 * (1.0 - np.exp(-r.times / tau))
    assert np.max(np.abs(r.states[:, 0] - exact)) <= 2 * tol


def test_a_problem_without_error_climbs_the_ladder_by_four_to_its_top():
    """dT/dt = b/M with A = 0: every Euler step is exact, so the error estimate is 0 and each
    accepted step grows by the largest factor, 4 (two rungs), until max_step: from 1 s with a
    64 s cap the steps are 1, 4, 16, 64, 64, … and the last lands on t_end = 1000 s. The
    schedule by hand: 1, 5, 21, 85, 149, …, 981, then 1000. No step is rejected; each costs 3
    solves; one factorization per distinct size, h and h/2, of the five step sizes
    (1, 4, 16, 64, 19 s): 10."""
    m, b = np.array([2.0]), np.array([1.0])
    r = integrate_adaptive(_diagonal(m, np.zeros(1)), m, b, np.zeros(1), 1000.0, 1e-6,
                           first_step=1.0, max_step=64.0, steady_stop=False)
    hand = [1.0, 5.0, 21.0]
    while hand[-1] + 64.0 < 1000.0:
        hand.append(hand[-1] + 64.0)
    hand.append(1000.0)
    assert r.step_times == pytest.approx(hand, abs=1e-9)
    assert r.rejected == 0 and r.steps == len(hand) and r.solves == 3 * len(hand)
    assert r.factorizations == 10
    assert r.states[-1, 0] == pytest.approx(500.0)


@pytest.mark.parametrize(("ratio", "rungs"), [
    (0.0, 2),  # no error: the largest growth, ×4
    (0.9**2 / 16 / 2, 2),  # the estimate allows more than ×4: clipped to ×4
    (0.9**2 / 4 * 0.99, 1),  # allows just over ×2: one rung up
    (0.9**2 / 4 * 1.01, 0),  # just under ×2: stays
    (0.9**2 * 0.99, 0),  # just over ×1
    (1.0, -1),  # at the tolerance: 0.9, down one
    (0.9**2 * 16 * 2, -2),  # far over: clipped to ×¼, two down
])
def test_the_growth_rule_moves_the_rungs_the_estimate_allows_rounded_down(ratio, rungs):
    """The factor 0.9 (tolerance / error)^½ clipped to [¼, 4], as whole rungs rounded down:
    error/tolerance chosen so the factor is just either side of 4, 2 and 1."""
    assert _rungs(ratio * 1e-3, 1e-3) == rungs


def test_rejected_steps_are_counted_and_each_attempt_costs_three_solves():
    """A fast mode (τ = 0.1 s) started with a step of the whole run (10 s) at 10⁻⁶ K: the
    first attempts must fail. Every attempt, accepted or not, is one Euler step of h and two
    of h/2, so solves = 3 (steps + rejected) whatever the schedule; and the answer holds."""
    m, a, b = np.array([1.0]), np.array([10.0]), np.array([10.0])
    r = integrate_adaptive(_diagonal(m, a), m, b, np.zeros(1), 10.0, 1e-6, first_step=10.0,
                           steady_stop=False)
    assert r.rejected >= 1
    assert r.solves == 3 * (r.steps + r.rejected)
    assert len(r.step_times) == r.steps
    assert abs(r.states[-1, 0] - (1.0 - math.exp(-100.0))) <= 1e-6
