"""The step controller's edges, each against an answer by hand (issue 27, the survivors of
the sampled cosmic-ray run on services/stepping.py): the default first step, a cap below the
first step, a run shorter than a second, a negative end refused for what it is, and the BDF
error constants derived from the BDF coefficients by Taylor expansion."""
import math

import numpy as np
import pytest

from grainheat.services.stepping import BDF_ALPHA, BDF_ERROR, integrate_adaptive, integrate_bdf

M, B = np.array([2.0]), np.array([1.0])


def _no_error(h):  # dT/dt = b/M, A = 0: Euler is exact, the estimate is 0
    return lambda rhs: rhs / M


def test_the_default_first_step_is_a_ten_thousandth_of_the_run():
    r = integrate_adaptive(_no_error, M, B, np.zeros(1), 1000.0, 1e-6, steady_stop=False)
    assert r.step_times[0] == pytest.approx(0.1)
    assert r.step_times[1] == pytest.approx(0.1 + 0.4)  # then ×4, as the ladder test says


def test_a_cap_below_the_first_step_gives_steps_of_the_cap():
    """first_step 1.5 s, max_step 1 s: every step is 1 s (the ladder's top is its start)."""
    r = integrate_adaptive(_no_error, M, B, np.zeros(1), 10.0, 1e-6, first_step=1.5,
                           max_step=1.0, steady_stop=False)
    assert r.step_times == pytest.approx([float(k) for k in range(1, 11)])


def test_a_run_shorter_than_a_second_is_allowed_and_a_negative_one_refused():
    r = integrate_adaptive(_no_error, M, B, np.zeros(1), 0.5, 1e-6, steady_stop=False)
    assert r.states[-1, 0] == pytest.approx(0.25)
    for t_end in (0.0, -0.5, -1.0):
        with pytest.raises(ValueError, match="t_end must be > 0"):
            integrate_adaptive(_no_error, M, B, np.zeros(1), t_end, 1e-6)


@pytest.mark.parametrize("q", sorted(BDF_ALPHA))
def test_the_bdf_error_constants_follow_from_the_coefficients(q):
    """Σⱼ αⱼ T(t + h − jh) − h T'(t + h), Taylor-expanded about t + h, leaves
    h^(q+1) T^(q+1) Σⱼ αⱼ (−j)^(q+1) / (q+1)!; per unit α₀ that is the local error constant
    (−1/2, −2/9, −3/22, −12/125 in the textbooks), of which BDF_ERROR keeps the size."""
    alpha = BDF_ALPHA[q]
    c = sum(a * (-j) ** (q + 1) for j, a in enumerate(alpha)) / math.factorial(q + 1)
    assert BDF_ERROR[q] == pytest.approx(abs(c / alpha[0]), rel=1e-12)


def test_a_negative_output_time_on_the_bdf_ladder_is_refused_and_zero_answered():
    """-0.5 s is a whole multiple of a 0.5 s top step, but before the start; 0 s is the
    start itself: its state is the initial one."""
    with pytest.raises(ValueError, match="multiples of the top step"):
        integrate_bdf(_decay, M, B, np.zeros(1), 10.0, 1e-3, 0.5 / 8, 0.5,
                      output_times=[-0.5])
    r = integrate_bdf(_decay, M, B, np.full(1, 0.3), 10.0, 1e-3, 0.5 / 8, 0.5,
                      output_times=[0.0])
    assert r.times.tolist() == [0.0, 10.0] and r.states[0, 0] == 0.3


def _decay(h):  # dT/dt = (b − T)/M: a mode with error, so the ladder changes its steps
    return lambda rhs: rhs / (M + h)


def test_the_bdf_observer_gets_each_steps_size_and_the_states_it_combined():
    """By hand from the rule: a step of h to t combined the states at t − h, t − 2h, …
    (q of them), each one a state already accepted (observed, or the start), and h is the
    time since the previous step."""
    seen = {0.0: np.zeros(1)}
    calls = []

    def observe(t, state, h, used):
        calls.append((t, h, [(u, s.copy()) for u, s in used]))
        seen[t] = state.copy()

    integrate_bdf(_decay, M, B, np.zeros(1), 100.0, 1e-6, 1e-3, 10.0, 4, observe=observe)
    previous = 0.0
    assert len(calls) > 20
    for t, h, used in calls:
        assert h == pytest.approx(t - previous, rel=1e-9, abs=1e-12)
        assert [u for u, _ in used] == pytest.approx([t - h - j * h for j in range(len(used))],
                                                     rel=1e-9, abs=1e-12)
        assert len(used) == min(4, len([s for s in seen if s < t - 1e-12]))
        for u, state in used:  # a stored state, or (after a halving) the interpolant there
            if u in seen:
                assert state == pytest.approx(seen[u], rel=1e-12)
        previous = t
