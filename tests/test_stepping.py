"""Error-controlled stepping (services/stepping.py) against exact answers: a diagonal system
with three time constants (each mode an exponential), the extrapolated step's order, the
output times hit exactly, the steady-state stop, and the frozen network's energy; and the
same for the BDF ladder (integrate_bdf): its error, its order, its refusals, its halving."""
import numpy as np
import pytest

from grainheat.services.stepping import BDF_ALPHA, integrate_adaptive, integrate_bdf

M = np.array([1.0, 2.0, 5.0])  # capacity
A = np.array([0.5, 20.0, 0.004])  # time constants M/A = 2 s, 0.1 s, 1250 s
B = np.array([1.0, 3.0, 0.2])


def _factor(h):
    diagonal = M + h * A
    return lambda rhs: rhs / diagonal


def _exact(t, y0=np.zeros(3)):
    return B / A + (y0 - B / A) * np.exp(-A * t / M)


@pytest.mark.parametrize("tolerance", [1e-2, 1e-3, 1e-4])
def test_the_error_stays_below_the_tolerance(tolerance):
    """Global error ≤ tolerance at every output: the local estimate bounds the unextrapolated
    half steps, so the extrapolated answer is better still; the modes decay, so local
    errors do not pile up."""
    r = integrate_adaptive(_factor, M, B, np.zeros(3), 1000.0, tolerance,
                           output_times=[1.0, 10.0, 100.0, 500.0], steady_stop=False)
    assert r.times.tolist() == [1.0, 10.0, 100.0, 500.0, 1000.0]
    errors = [np.max(np.abs(state - _exact(t))) for t, state in zip(r.times, r.states)]
    assert max(errors) <= tolerance
    assert r.factorizations <= 30  # one per rung of the ladder plus the landings


def test_the_step_count_grows_as_the_inverse_square_root_of_the_tolerance():
    """Second order: 100× tighter tolerance, 10× the steps (within a factor 1.5 for the
    ladder's power-of-two rounding)."""
    counts = [integrate_adaptive(_factor, M, B, np.zeros(3), 1000.0, tol,
                                 steady_stop=False).steps for tol in (1e-2, 1e-4)]
    assert 10 / 1.5 <= counts[1] / counts[0] <= 10 * 1.5


def test_fixed_extrapolated_euler_is_second_order():
    """One mode, fixed steps (the largest allowed step is forced by max_step and the
    tolerance is loose): halving h quarters the error."""
    a, m, b = np.array([1.0]), np.array([1.0]), np.array([1.0])

    def factor(h):
        return lambda rhs: rhs / (m + h * a)

    errors = []
    for h in (0.1, 0.05, 0.025):
        r = integrate_adaptive(factor, m, b, np.zeros(1), 2.0, 1e3, first_step=h,
                               max_step=h, steady_stop=False)
        errors.append(abs(r.states[-1, 0] - (1.0 - np.exp(-2.0))))
    assert errors[0] / errors[1] == pytest.approx(4.0, rel=0.1)
    assert errors[1] / errors[2] == pytest.approx(4.0, rel=0.1)


def test_the_steady_state_stop_keeps_the_output_times():
    """Fast modes only (time constants ≤ 2 s) over 10⁴ s: the run stops early and says
    when; every requested time still gets a state within the tolerance of the exact one."""
    m, a, b = M[:2], A[:2], B[:2]

    def factor(h):
        return lambda rhs: rhs / (m + h * a)

    r = integrate_adaptive(factor, m, b, np.zeros(2), 1e4, 1e-4,
                           output_times=[5.0, 3000.0, 9000.0])
    assert r.stopped_at is not None and r.stopped_at < 3000.0
    assert r.times.tolist() == [5.0, 3000.0, 9000.0, 1e4]
    exact = b / a + (0 - b / a) * np.exp(-a * r.times[:, None] / m)
    assert np.max(np.abs(r.states - exact)) <= 1e-4
    assert r.step_times[-1] == r.stopped_at


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="tolerance"):
        integrate_adaptive(_factor, M, B, np.zeros(3), 10.0, 0.0)
    with pytest.raises(ValueError, match="output times"):
        integrate_adaptive(_factor, M, B, np.zeros(3), 10.0, 1e-3, output_times=[11.0])


def test_the_frozen_network_adaptive_run_matches_its_fine_fixed_run():
    """A chain of 6 disks heated from one wall: the adaptive answer at 50 s against BDF2
    with 0.01 s steps, within the tolerance (1e-2 K on 100 K), in a tenth of the steps."""
    from grainheat.services.dem.thermal import ConductanceGraph, FrozenNetwork

    n = 6
    graph = ConductanceGraph(
        pairs=np.column_stack([np.arange(n - 1), np.arange(1, n)]),
        pair_conductance=np.full(n - 1, 2.0), wall_links=np.array([[0, 2]]),
        wall_conductance=np.array([3.0]), wall_temperature=np.array([0.0, 0.0, 100.0, 0.0]),
        heat_capacity=np.linspace(1.0, 2.0, n))
    net = FrozenNetwork(graph)
    r = net.integrate_adaptive(np.zeros(n), 50.0, 1e-2, output_times=[10.0])
    _, fine = net.integrate(np.zeros(n), 50.0, 0.01, "bdf2", output_times=np.array([10.0,
                                                                                     50.0]))
    assert np.max(np.abs(r.states - fine)) <= 1e-2
    assert r.steps < 500  # against 5000 fixed steps


@pytest.mark.parametrize("order", [3, 4])
@pytest.mark.parametrize("tolerance", [1e-3, 1e-5])
def test_bdf_on_the_ladder_stays_within_a_few_tolerances(order, tolerance):
    """The diagonal system from 0 over 1000 s, outputs at 100 and 500 s hit exactly: the
    global error at every output is within 5 × the local tolerance (the tolerance is per
    step: over the slow mode's 1250 s its local errors add up before they decay; measured
    up to 3.3 × for BDF3 and 0.7 × for BDF4, but 25 × for BDF2, whose many more steps add
    up: the reason the default is BDF4), in one solve per step; and no step went over it."""
    r = integrate_bdf(_factor, M, B, np.zeros(3), 1000.0, tolerance, 1e-3, 100.0, order,
                      output_times=[100.0, 500.0])
    assert r.times.tolist() == [100.0, 500.0, 1000.0]
    errors = [np.max(np.abs(state - _exact(t))) for t, state in zip(r.times, r.states)]
    assert max(errors) <= 5 * tolerance
    assert r.solves == r.steps + r.rejected and r.over_tolerance == 0
    assert r.step_times[-1] == 1000.0


@pytest.mark.parametrize("order", [3, 4])
def test_bdf_steps_grow_as_the_tolerance_to_the_minus_one_over_order_plus_one(order):
    """BDF-q's local error ∝ h^(q+1): 100 × tighter, 100^(1/(q+1)) × the steps (3.2 for
    BDF3, 2.5 for BDF4; within 25 % for the ladder's power-of-two rounding; tight
    tolerances, where the start and the few steps per rung no longer count)."""
    counts = [integrate_bdf(_factor, M, B, np.zeros(3), 1000.0, tol, 1e-3, 100.0,
                            order).steps for tol in (1e-6, 1e-8)]
    assert counts[1] / counts[0] == pytest.approx(100 ** (1 / (order + 1)), rel=0.25)


def test_bdf_halves_a_step_that_misses_the_tolerance_and_stays_within_it():
    """With no safety margin the doubled step's error sometimes exceeds the tolerance: the
    step is redone at half from interpolated states, and the answer still holds."""
    r = integrate_bdf(_factor, M, B, np.zeros(3), 1000.0, 1e-4, 1e-3, 100.0, 4, safety=2.0)
    assert r.rejected > 0
    assert np.max(np.abs(r.states[-1] - _exact(1000.0))) <= 3e-4


def test_bdf_refuses_times_off_the_ladder_and_bad_orders():
    with pytest.raises(ValueError, match="multiples of the top step"):
        integrate_bdf(_factor, M, B, np.zeros(3), 1000.0, 1e-3, 1e-3, 100.0,
                      output_times=[150.0])
    with pytest.raises(ValueError, match="order"):
        integrate_bdf(_factor, M, B, np.zeros(3), 1000.0, 1e-3, 1e-3, 100.0, 5)
    with pytest.raises(ValueError, match="first_step"):
        integrate_bdf(_factor, M, B, np.zeros(3), 1000.0, 1e-3, 200.0, 100.0)


def test_bdf_coefficients_are_exact_for_polynomials_of_their_order():
    """Σⱼ αⱼ p(1 − j) = p′(1) (h = 1) for every polynomial p of degree ≤ q: BDF-q is exact
    on them (consistency of order q)."""
    for q, alpha in BDF_ALPHA.items():
        for degree in range(q + 1):
            combined = sum(a * (1 - j) ** degree for j, a in enumerate(alpha))
            assert combined == pytest.approx(degree, abs=1e-12), (q, degree)


def test_the_ldl_factor_solves_the_frozen_network_as_superlu_does():
    """FrozenNetwork.ldl_factor (QDLDL, one symbolic analysis, numbers refactorized in
    place) against SuperLU on the same matrices, and the BDF4 run against fine BDF2."""
    from grainheat.services.dem.thermal import ConductanceGraph, FrozenNetwork

    n = 6
    graph = ConductanceGraph(
        pairs=np.column_stack([np.arange(n - 1), np.arange(1, n)]),
        pair_conductance=np.full(n - 1, 2.0), wall_links=np.array([[0, 2]]),
        wall_conductance=np.array([3.0]), wall_temperature=np.array([0.0, 0.0, 100.0, 0.0]),
        heat_capacity=np.linspace(1.0, 2.0, n))
    net = FrozenNetwork(graph)
    factor = net.ldl_factor()
    rhs = np.arange(1.0, n + 1)
    for a in (0.01, 3.0, 0.5):
        assert factor(a)(rhs) == pytest.approx(net._factor(1.0, a).solve(rhs), rel=1e-12)
    r = integrate_bdf(net.ldl_factor(), net.capacity, net.source, np.zeros(n), 50.0, 1e-4,
                      1e-3, 10.0, 4, output_times=[10.0])
    _, fine = net.integrate(np.zeros(n), 50.0, 0.001, "bdf2", output_times=np.array([10.0,
                                                                                      50.0]))
    assert np.max(np.abs(r.states - fine)) <= 1e-3
