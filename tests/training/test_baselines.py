"""The run-time baselines (services/training/baselines.py; issue 27: imported by no test)
against answers known without them: a least-squares quadratic reproduces any quadratic in
(η, f) exactly (every monomial, so a dropped or swapped feature shows), and the Delaunay
interpolant reproduces any linear function inside the hull, the training values at the
points, and the nearest training value outside the hull."""
import numpy as np
import pytest

from grainheat.services.training.baselines import DelaunayLinear, Quadratic


def _points(n=40, seed=0):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(0.1, 0.3, n), rng.uniform(-0.5, 0.5, n)])


def _quadratic(x):
    eta, f = x[:, 0], x[:, 1]
    return np.column_stack([1.0 + 2.0 * eta - 3.0 * f + 5.0 * eta**2 - 7.0 * eta * f
                            + 11.0 * f**2,
                            -0.5 + 0.25 * f**2 + 4.0 * eta * f])


def test_the_quadratic_baseline_reproduces_a_quadratic_exactly():
    x = _points()
    model = Quadratic(x, _quadratic(x))
    assert model.coef[:, 0] == pytest.approx([1.0, 2.0, -3.0, 5.0, -7.0, 11.0], abs=1e-8)
    assert model.coef[:, 1] == pytest.approx([-0.5, 0.0, 0.0, 0.0, 4.0, 0.25], abs=1e-8)
    new = _points(15, seed=1) * 1.5  # also outside the training box: it is a polynomial
    assert model(new) == pytest.approx(_quadratic(new), abs=1e-8)


def test_the_quadratic_baseline_is_the_least_squares_fit_of_noisy_data():
    """Noise orthogonal to the six features leaves the fit unchanged."""
    x = _points(60)
    features = np.column_stack([np.ones(60), x[:, 0], x[:, 1], x[:, 0]**2, x[:, 0] * x[:, 1],
                                x[:, 1]**2])
    noise = np.random.default_rng(3).normal(size=60)
    q, _ = np.linalg.qr(features)
    noise -= q @ (q.T @ noise)  # orthogonal to the features' span
    y = _quadratic(x)
    y[:, 0] += noise
    assert Quadratic(x, y)(x) == pytest.approx(_quadratic(x), abs=1e-8)


def test_delaunay_is_exact_for_a_linear_function_inside_and_at_the_points():
    grid = np.array([[a, b] for a in np.linspace(0.1, 0.3, 5) for b in np.linspace(-0.5, 0.5,
                                                                                     5)])
    linear = np.column_stack([2.0 + 3.0 * grid[:, 0] - grid[:, 1], 0.5 * grid[:, 1]])
    model = DelaunayLinear(grid, linear)
    inside = np.array([[0.17, 0.11], [0.29, -0.49], [0.2, 0.0]])
    expected = np.column_stack([2.0 + 3.0 * inside[:, 0] - inside[:, 1], 0.5 * inside[:, 1]])
    assert model(inside) == pytest.approx(expected, abs=1e-12)
    assert model(grid) == pytest.approx(linear, abs=1e-12)


def test_delaunay_outside_the_hull_answers_the_nearest_training_value():
    x = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    y = np.array([[1.0], [2.0], [3.0], [4.0]])
    model = DelaunayLinear(x, y)
    far = np.array([[-0.5, -0.2], [1.7, 1.2], [0.5, 0.5], [2.0, -1.0]])
    out = model(far)
    assert out[:, 0] == pytest.approx([1.0, 4.0, 2.5, 2.0])  # (0.5, 0.5): inside, linear
    assert not np.isnan(out).any()
